"""``clearance audit``: re-simulate recorded rollouts from their seeds and compare bitwise.

The digest chain shows a ledger was not edited after it was written; it cannot show that
what was written is true — a forger who recomputes the chain passes it. The audit can:
evidence is bitwise reproducible (rollout i is a pure function of the controller, the spec,
the distribution, the master seed and i), so re-running a row with the recorded controller
(after checking its hash) must give the same seed, ζ, record, flags, safe, reward, length
and end reason to the last bit. A forged but self-consistent row cannot survive it.

Rows are drawn with fresh OS entropy unless ``--seed`` is given, so nobody can know in
advance which rows an audit will check. The re-simulation runs in worker processes, like
any campaign: the recorded controller's code never runs in the auditing process.
"""

from __future__ import annotations

import math
import secrets
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clearance.domains import get_domain
from clearance.domains.base import renamed_end_reason
from clearance.domains.nuisance import NUISANCE_KEY
from clearance.errors import InvalidInputError, expected
from clearance.evidence.campaigns import REGIME_KEY, Campaign
from clearance.evidence.ledger import Ledger
from clearance.evidence.records import RolloutResult
from clearance.policies.loader import check_recorded_code, load_recorded_controller
from clearance.rollout.local import LocalBackend
from clearance.rollout.recorded import recorded_conditions, recorded_task, weight_mismatch
from clearance.rollout.seeds import check_seeds

#: The fields of a row an audit compares (wall time is the only one that may differ).
FIELDS = ("seed", "conditions", "record", "flags", "safe", "reward", "length", "end_reason", "error")
DEFAULT_SAMPLE = 20


@dataclass(frozen=True)
class AuditResult:
    campaign_id: int
    checked: list[int]
    mismatches: list[str]

    @property
    def clean(self) -> bool:
        return not self.mismatches


def audit_ledger(path: str | Path, *, campaign_id: int | None = None, sample: int | None = DEFAULT_SAMPLE,
                 seed: int | None = None, workers: int | None = None, trust_model_code: bool = False,
                 named: Sequence[str] = (), trust_ledger_code: bool = False) -> AuditResult:
    """Re-simulate ``sample`` random rows (all with ``sample=None``) and record the audit.

    Code the ledger names (a module domain or controller) is imported only when ``named`` holds
    the same name or ``trust_ledger_code`` (``check_recorded_code``)."""
    with Ledger(path, create=False) as ledger:
        campaign = ledger.campaign(campaign_id)
        recorded = {r.index: r for r in ledger.rollouts(campaign.id)}
        check_seeds(f"{ledger.path}, campaign {campaign.id}", campaign.master_seed, recorded.values(),
                    design=campaign.is_search, conditions=recorded_conditions(campaign))
        indices = sorted(recorded)
        if seed is not None and (isinstance(seed, bool) or not 0 <= int(seed) < 2**63):
            raise InvalidInputError(expected("--seed in [0, 2**63)", seed))
        if sample is not None:
            if sample < 1:
                raise InvalidInputError(expected("--sample ≥ 1", sample))
            rng = np.random.default_rng(secrets.randbits(64) if seed is None else seed)
            indices = sorted(rng.choice(indices, size=min(sample, len(indices)), replace=False).tolist())
        check_recorded_code(campaign.domain, campaign.controller, named, trust_ledger_code, trust_model_code)
        domain = get_domain(campaign.domain)
        controller = load_recorded_controller(campaign.controller, domain, trust_model_code=trust_model_code,
                                              what=f"campaign {campaign.id}")
        task = recorded_task(campaign, domain, controller.controller, [recorded[i] for i in indices])
        replayed = {r.index: r for r in LocalBackend(workers).run(task, indices, lambda: False)}
        mismatches = [m for i in indices for m in compare(recorded[i], replayed.get(i), domain)]
        if campaign.mode == "estimate":  # its weights are the estimate: each recomputed from its own row
            mismatches += [m for i in indices if (m := weight_mismatch(recorded[i], domain, campaign.id)) is not None]
        mismatches += regime_mismatches(campaign, task.conditions, [recorded[i] for i in indices], list(recorded.values()))
        if mismatches:
            mismatches.append(machine_note(campaign.versions, campaign.controller.get("kind")))
        ledger.add_audit(campaign.id, indices, mismatches)
        if not mismatches and len(indices) == len(recorded):  # every row re-simulated: verified
            ledger.adopt(campaign.id)  # and vouched for: an unkeyed campaign is keyed now
            ledger.mark_verified(campaign.id)
    return AuditResult(campaign.id, indices, mismatches)


def regime_mismatches(campaign: Campaign, conditions: Any, rows: Sequence[RolloutResult],
                      every_row: Sequence[RolloutResult] | None = None) -> list[str]:
    """A campaign that stopped on regimes decided on each row's recorded regime: it must be the
    one the row's ζ (bins) or seed tree (a mixture's components) gives — or, for rows allocated
    to the least settled regimes, the one its block was allocated from the rows before it
    (``every_row``: the campaign's rows, which the allocation is recomputed from)."""
    stopping = campaign.regime_stopping
    if stopping is None:
        return []
    if stopping.allocated:
        return _allocation_mismatches(campaign, stopping, rows, every_row if every_row is not None else rows)
    from clearance.rollout.regimes import parse_regimes

    split = parse_regimes(stopping.split).bound(conditions, campaign.master_seed)
    out = []
    for r in rows:
        derived = split.index_of(r)
        if r.extra.get(REGIME_KEY) != derived:
            out.append(f"row {r.index} regime: recorded {_short(r.extra.get(REGIME_KEY))}, re-derived {derived} "
                       f"({split.labels[derived]})")
    return out


def _allocation_mismatches(campaign: Campaign, stopping: Any, rows: Sequence[RolloutResult],
                           every_row: Sequence[RolloutResult]) -> list[str]:
    from clearance.stats.regime_sequential import allocated_regimes, regime_stopping_rule

    by_index = {r.index: r for r in every_row}
    prefix: list[RolloutResult] = []
    while len(prefix) in by_index:
        prefix.append(by_index[len(prefix)])
    recorded: list[int] = []
    for r in prefix:
        k = r.extra.get(REGIME_KEY)
        if not isinstance(k, int) or isinstance(k, bool) or not 0 <= k < stopping.count:
            return [f"row {r.index} regime: recorded {_short(k)}, not one of the {stopping.count} regimes"]
        recorded.append(k)
    rule = regime_stopping_rule(campaign.decision_rule(), stopping.look_every)
    expected_regimes = allocated_regimes(rule, stopping.count, recorded, [int(r.safe) for r in prefix])
    out = []
    for r in rows:
        want = expected_regimes[r.index] if r.index < len(expected_regimes) else None
        if r.extra.get(REGIME_KEY) != want:
            out.append(f"row {r.index} regime: recorded {_short(r.extra.get(REGIME_KEY))}, allocated "
                       f"{'no row here' if want is None else want} from the rows before its block")
    return out


def machine_note(versions: dict[str, str], controller_kind: str | None = None) -> str:
    """Whether the audit ran where the campaign did: a difference on another machine or with
    other library versions may be a portability gap; on the same one, it is not — though user
    code that computes a batch's rows together (torch on the whole batch) makes each row depend
    on which rollouts shared its batch, which no audit layout reproduces."""
    from clearance._machine import library_versions, machine_record

    here = library_versions()
    keys = [k for k in ("machine", "numpy", "scipy", "gymnasium", "box2d", "python") if versions.get(k) != here.get(k)]
    if not keys:
        batch = ("; a module:callable controller whose rows depend on their batch (torch on the whole batch) "
                 "also does this: such a controller must compute each row alone") if controller_kind == "module" else ""
        return "same machine and library versions as the campaign: these differences are not a portability gap" + batch
    if "machine" not in versions:
        return f"the campaign recorded no machine (recorded before clearance did); here: {machine_record()}"
    return "; ".join(f"{k}: recorded {versions.get(k)!r}, here {here.get(k)!r}" for k in keys)


def compare(recorded: RolloutResult, replayed: RolloutResult | None, domain: object = None) -> list[str]:
    """Every field that differs, exactly (floats compared bitwise); an end reason the domain has
    renamed since the row was recorded is read by its name now."""
    if replayed is None:
        return [f"row {recorded.index}: not re-simulated"]
    out = []
    for field in FIELDS:
        a, b = getattr(recorded, field), getattr(replayed, field)
        if field == "end_reason":
            a = renamed_end_reason(domain, a)
        if field == "record" and isinstance(a, dict) and isinstance(b, dict) and a.keys() < b.keys():
            # Quantities a later version adds to a domain's record (gym's last_reward, obs.i.tail_*)
            # are not in rows recorded before it: what was recorded must re-simulate, bit for bit.
            b = {k: b[k] for k in a}
        if not same_bits(a, b):
            out.append(f"row {recorded.index} {field}: recorded {_short(a)}, re-simulated {_short(b)}")
    moved = (recorded.extra or {}).get(NUISANCE_KEY), (replayed.extra or {}).get(NUISANCE_KEY)
    if (moved[0] is not None or moved[1] is not None) and not same_bits(*moved):
        # A steered row's per-bin draws and their digest: an edited proposal or draw re-simulates
        # other values even where the outcome happens to agree.
        out.append(f"row {recorded.index} nuisance: recorded {_short(moved[0])}, re-simulated {_short(moved[1])}")
    return out


def same_bits(a: object, b: object) -> bool:
    """Equality with floats compared by their bits (0.0 and −0.0 differ, as a bitwise audit
    should say) except that any NaN equals any NaN: an honest record may hold one, and JSON
    keeps no NaN's sign or payload (under ==, NaN ≠ NaN would read as forgery)."""
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) and math.isnan(b):
            return True
        return struct.pack("<d", a) == struct.pack("<d", b)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_bits(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(same_bits(x, y) for x, y in zip(a, b))
    return a == b


def _short(value: object, n: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= n else text[: n - 1] + "…"
