"""A search campaign: rollouts at conditions a search chose, committed to the ledger as they arrive.

The campaign row records the domain, the controller's identity, the spec, G (the distribution
searched over) and, in place of a decision rule, the search's own settings; its mode
(``falsify``, ``estimate``, ``sensitivity``) marks it as no approval evidence. Each rollout row
holds its ζ and, in ``extra["search"]``, the generation it belongs to, the law it was drawn from
and (for an estimate) its log importance weight — all inside the digest chain, so a search's
numbers can be recomputed from the ledger and its rows re-simulated by ``clearance audit``.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clearance.campaign.settings import RunSettings
from clearance.domains.nuisance import Steering
from clearance.errors import InvalidInputError, RuntimeFailure, expected
from clearance.evidence.campaigns import SEARCH_MODES
from clearance.evidence.ledger import Ledger
from clearance.evidence.matching import find_search
from clearance.evidence.records import RolloutResult
from clearance.rollout.backend import checked_results
from clearance.rollout.engine import RolloutTask
from clearance.rollout.local import LocalBackend
from clearance.rollout.seeds import MAX_INDEX, SEARCH_STREAM
from clearance.safety import SafetySpec

#: Called after each generation with (rollouts so far, failures so far, budget).
SearchProgress = Callable[[int, int, int], None] | None


@dataclass(kw_only=True)
class SearchSettings(RunSettings):
    """A search campaign: the run (what, where, how: ``campaign.settings.RunSettings``), and its
    own stream of proposals."""

    def search_rng(self) -> np.random.Generator:
        """The search's own draws: a branch of the seed tree no rollout index reaches."""
        return np.random.default_rng(np.random.SeedSequence(self.master_seed, spawn_key=(SEARCH_STREAM,)))


def check_budget(budget: object, least: int = 1) -> int:
    if isinstance(budget, bool) or not isinstance(budget, int) or not least <= budget <= MAX_INDEX:
        raise InvalidInputError(expected(f"a budget of at least {least} rollouts", budget))
    return budget


def search_identity(s: SearchSettings, mode: str, settings: Mapping[str, Any]) -> dict[str, Any]:
    """What makes two searches the same search (the columns ``find_search`` compares)."""
    return s.identity({"rule": "search", "mode": mode, **settings}, mode)


def finished_search(s: SearchSettings, mode: str, settings: Mapping[str, Any]) -> dict[str, Any] | None:
    """The summary of the same search, finished, in ``s.ledger`` (a study reruns nothing)."""
    if s.ledger is None or not Path(s.ledger).is_file():
        return None
    with Ledger(s.ledger, create=False, readonly=True) as ledger:
        found = find_search(ledger, search_identity(s, mode, settings))
        return None if found is None else found.summary


class SearchCampaign:
    """One search's campaign in a ledger (in memory without ``--ledger``)."""

    def __init__(self, s: SearchSettings, mode: str, settings: Mapping[str, Any]) -> None:
        from clearance.campaign import software_versions

        if mode not in SEARCH_MODES:
            raise InvalidInputError(expected(f"a search mode among {list(SEARCH_MODES)}", mode))
        self.s, self.mode = s, mode
        self.ledger = Ledger(str(s.ledger) if s.ledger is not None else ":memory:", create=True)
        try:
            self.id = self.ledger.create_campaign(
                domain=str(s.domain_ref), controller=s.controller.describe(), spec=s.spec.describe(),
                conditions=s.conditions.describe(), rule=search_identity(s, mode, settings)["rule_json"], mode=mode,
                master_seed=s.master_seed, on_error="fail", versions=software_versions())
        except BaseException:
            self.ledger.close()
            raise
        self.batch_size = s.chosen_batch_size()
        self.backend = s.backend or LocalBackend(s.workers, stall_timeout=s.stall_timeout)
        self.rows = 0
        self.t0 = time.perf_counter()

    def run(self, points: Sequence[Mapping[str, Any]], extras: Sequence[Mapping[str, Any]],
            nuisance: Sequence[int] | None = None, steering: Sequence[Steering] | None = None,
            weigh: Callable[[RolloutResult, Mapping[str, Any]], Mapping[str, Any]] | None = None
            ) -> list[RolloutResult]:
        """Run one generation (the next ``len(points)`` indices); its results in index order.

        ``steering`` moves each rollout's per-step nuisance; ``weigh(row, extra)`` adds to a row's
        search record what only its outcome says (a steered row's importance weight), before the
        row is committed."""
        first = self.rows
        indices = list(range(first, first + len(points)))
        task = RolloutTask(domain=self.s.domain, controller=self.s.controller.controller, conditions=self.s.conditions,
                           spec=self.s.spec, master_seed=self.s.master_seed, batch_size=self.batch_size,
                           points=dict(zip(indices, points)),
                           nuisance=None if nuisance is None else dict(zip(indices, nuisance)),
                           steering=None if steering is None else dict(zip(indices, steering)))
        out: dict[int, RolloutResult] = {}

        try:
            for r in checked_results(self.backend.run(task, indices, lambda: False), indices, task.env_seed_of):
                extra = dict(extras[r.index - first])
                if weigh is not None:
                    extra.update(weigh(r, extra))
                r.extra = {**(r.extra or {}), "search": extra}
                self.ledger.add_rollout(self.id, r)
                out[r.index] = r
        except KeyboardInterrupt:
            self.ledger.set_status(self.id, "interrupted")
            raise
        except (RuntimeFailure, sqlite3.OperationalError):
            self.ledger.set_status(self.id, "failed")
            raise
        if len(out) != len(indices):
            self.ledger.set_status(self.id, "failed")
            raise RuntimeFailure(expected(f"results for rollouts {first}…{indices[-1]}", f"{len(out)}"))
        self.rows += len(indices)
        return [out[i] for i in indices]

    def finish(self, summary: Mapping[str, Any]) -> None:
        self.ledger.set_status(self.id, "searched", summary=dict(summary))

    @property
    def ledger_path(self) -> str | None:
        return None if str(self.ledger.path) == ":memory:" else str(self.ledger.path)

    def close(self) -> None:
        self.ledger.close()

    def __enter__(self) -> SearchCampaign:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def margins_of(spec: SafetySpec, results: Sequence[RolloutResult]) -> np.ndarray:
    """Each rollout's safety margin (an errored rollout: the floor, as failed as failing gets)."""
    from clearance.safety.spec import MARGIN_FLOOR

    return np.array([MARGIN_FLOOR if r.errored else spec.margin(r.record) for r in results], dtype=float)
