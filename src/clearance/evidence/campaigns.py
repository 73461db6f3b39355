"""A campaign as the ledger holds it: its identity, status and decision, parsed and checked
from its row; and which campaigns are searches (recorded and audited, never approval evidence)."""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from clearance.errors import LedgerError, expected
from clearance.evidence.records import RolloutResult
from clearance.evidence.shapes import CAMPAIGN_FIELDS, check_campaign

if TYPE_CHECKING:
    from clearance.stats.rules import PosteriorRule

#: Modes of search campaigns (``clearance falsify``, ``estimate``, ``sensitivity``): their
#: operating conditions were chosen by a search, not drawn from G, so they are recorded and
#: audited like any campaign but are never approval evidence.
SEARCH_MODES = ("falsify", "estimate", "sensitivity")
#: The key of a row's ``extra`` holding its regime, in a campaign that stops on regimes.
REGIME_KEY = "regime"


def not_evidence(campaign_id: int, mode: str, what: str) -> LedgerError:
    return LedgerError(expected(f"a validation campaign {what}",
                                f"campaign {campaign_id}, a {mode} search: its conditions were chosen by the "
                                "search, not drawn from G, so its rollouts are no approval evidence"))


@dataclass(frozen=True)
class RegimeStopping:
    """A campaign that stops on regimes: the split of G (``PARAM:EDGES`` or ``scenarios``), its
    number of regimes, and the rollouts between two looks."""

    split: str
    count: int
    look_every: int
    #: ``G`` (each row's regime drawn with its ζ) or ``least-settled`` (allocated block by block).
    allocation: str = "G"

    @property
    def allocated(self) -> bool:
        return self.allocation == "least-settled"


@dataclass
class Campaign:
    id: int
    domain: str
    controller: dict[str, Any]
    spec: dict[str, Any]
    conditions: dict[str, Any]
    rule: dict[str, Any]
    mode: str
    master_seed: int
    on_error: str
    versions: dict[str, Any]
    status: str
    decision: str | None
    stopping_time: int | None
    summary: dict[str, Any] | None
    created_at: str
    updated_at: str
    #: How its chain is keyed (``evidence/keys.py``): ``verified`` (this user's key: every row,
    #: the seal and the audits carry tags that verify), ``another key`` (keyed, not checkable
    #: here) or ``unkeyed`` (written before keys: only the SHA-256 chain and audit vouch for it).
    keyed: str = "unkeyed"

    @property
    def controller_name(self) -> str:
        return str(self.controller.get("name", "?"))

    @property
    def is_search(self) -> bool:
        """A search campaign: recorded and auditable, never approval evidence."""
        return self.mode in SEARCH_MODES

    def decision_rule(self) -> PosteriorRule:
        """The rule the campaign was decided by, from its recorded ``rule.describe()``."""
        if self.is_search:
            raise not_evidence(self.id, self.mode, "to apply a decision rule to")
        # Imported here: the statistics core loads scipy, which a CLI start need not pay for.
        from clearance.stats.rules import PosteriorRule, rule_from_description

        rule = rule_from_description({k: v for k, v in self.rule.items() if k != "regimes"})
        if not isinstance(rule, PosteriorRule):
            raise LedgerError(expected(f"campaign {self.id} decided by a bayes rule or a boundary table", self.rule.get("rule")))
        return rule

    @property
    def regime_stopping(self) -> RegimeStopping | None:
        """How the campaign stopped on regimes (``validate --regimes``, sequential), or None: it
        stopped by its pooled rule."""
        recorded = self.rule.get("regimes")
        if recorded is None:
            return None
        try:
            split, count, look_every = recorded["split"], recorded["count"], recorded["look_every"]
            allocation = recorded.get("allocation", "G")
            if not (isinstance(split, str) and all(isinstance(v, int) and not isinstance(v, bool) and v >= 1
                                                   for v in (count, look_every))) or \
                    allocation not in ("G", "least-settled"):
                raise TypeError
        except (TypeError, KeyError):
            raise LedgerError(expected(f"campaign {self.id}'s regimes as {{split, count, look_every}}",
                                       str(recorded)[:80])) from None
        return RegimeStopping(split, count, look_every, allocation)

    def used(self, results: Iterable[RolloutResult]) -> list[RolloutResult]:
        """The rollouts its decision used: indices below the summary's ``trials`` (rollouts past a
        sequential campaign's stopping time are computed, not used); all of them before the
        campaign has a summary."""
        results = list(results)
        n_used = (self.summary or {}).get("trials") or len(results)
        return [r for r in results if r.index < n_used]


def parse_campaign(row: sqlite3.Row) -> Campaign:
    """A campaign row as a :class:`Campaign`, every field checked (``shapes.py``): a malformed one is
    a LedgerError naming it."""
    try:
        return _parse(row)
    except LedgerError:  # a malformed field, named (evidence/shapes.py)
        raise
    except (TypeError, ValueError, RecursionError):
        raise LedgerError(expected(f"an untampered ledger (campaign {row['id']})",
                                   "a campaign row with invalid JSON")) from None


def _parse(row: sqlite3.Row) -> Campaign:
    fields = {name: json.loads(row[f"{name}_json"]) for name in CAMPAIGN_FIELDS}
    summary = json.loads(row["summary_json"]) if row["summary_json"] else None
    check_campaign(row["id"], fields, row["master_seed"], summary)
    return Campaign(
        id=row["id"], domain=row["domain"], mode=row["mode"], master_seed=row["master_seed"],
        on_error=row["on_error"], status=row["status"], decision=row["decision"],
        stopping_time=row["stopping_time"], summary=summary, created_at=row["created_at"],
        updated_at=row["updated_at"], **fields,
    )
