"""The study's falsification section: where and how often the safe ladder fails (issue 23).

For the tuned heuristic, the strongest checkpoint of each safety-aware run and the strongest
of the reward zoo: ``clearance falsify`` (the default search) against the rate plain sampling
from G found in the controller's reference campaign; the failure modes; the importance
sampling estimate of P(fail) against the reference's; and the approval under the stress
conditions the search emitted (a sequential campaign with the study's rule: the usual
guarantees, under that distribution). Search campaigns go to the study ledger as what they
are (never evidence) on their own master seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from clearance.conditions import parse_distribution
from clearance.policies.base import LoadedController
from clearance.search.estimate import estimate_summary
from clearance.search.falsify import falsify_summary
from clearance.search.runner import SearchSettings

#: Offsets of the search campaigns' master seeds from the study seed.
FALSIFY_SEED_OFFSET = 3_000_003
ESTIMATE_SEED_OFFSET = 4_000_003
SENSITIVITY_SEED_OFFSET = 5_000_003
SEQUENTIAL_SEED_OFFSET = 6_000_003


def targets(evidence: Sequence[Any], safe_runs: int = 2) -> list[Any]:
    """The safe ladder and one reward-zoo checkpoint: the baselines, the strongest checkpoint of
    the ``safe_runs`` safety-aware runs whose strongest is strongest, the strongest of the reward zoo."""
    best: dict[str, Any] = {}
    for ev in evidence:
        key = "baseline:" + ev.entry.name if ev.entry.algo == "baseline" else (
            "reward zoo" if ev.entry.reward_zoo else ev.entry.run)
        if key not in best or ev.reference["posterior_mean"] > best[key].reference["posterior_mean"]:
            best[key] = ev
    safe = sorted((k for k in best if not k.startswith("baseline:") and k != "reward zoo"),
                  key=lambda k: -best[k].reference["posterior_mean"])[:safe_runs]
    keep = [k for k in best if k.startswith("baseline:")] + safe + (["reward zoo"] if "reward zoo" in best else [])
    return [best[k] for k in keep]


def falsification_rows(evidence: Sequence[Any], controllers: dict[str, LoadedController], base: dict[str, Any],
                       rule: Any, ledger: Any, seed: int, budget: int, estimate_budget: int,
                       log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    from clearance.study.reuse import reuse_or_run

    rows = []
    for ev in targets(evidence):
        name = ev.entry.name
        s = dict(base, controller=controllers[name], ledger=ledger)
        found = falsify_summary(SearchSettings(**s, master_seed=seed + FALSIFY_SEED_OFFSET), budget=budget)
        e = estimate_summary(SearchSettings(**s, master_seed=seed + ESTIMATE_SEED_OFFSET), target_rse=0.2,
                             budget=estimate_budget, rerun_failures=RERUNS)
        # The sequential sampler, which moves the per-step dispersion instead of ζ (issue 35).
        sis = estimate_summary(SearchSettings(**s, master_seed=seed + SEQUENTIAL_SEED_OFFSET), method="sis-ce",
                               target_rse=0.2, budget=estimate_budget)
        n_ref, s_ref = ev.reference["trials"], ev.reference["successes"]
        p_ref = (n_ref - s_ref) / n_ref
        plain = 1000 * p_ref
        interval = e["confidence_interval"]
        ref_lo, ref_hi = _exact_interval(n_ref - s_ref, n_ref)
        covers = interval is not None and interval[0] <= ref_hi and ref_lo <= interval[1]
        stress = "—"
        if found["stress_conditions"] is not None:
            g = found["stress_conditions"]
            payload, _ = reuse_or_run(ledger, dict(base, controller=controllers[name],
                                                conditions=parse_distribution(g["name"], g["parameters"])),
                                   rule=rule, master_seed=seed)
            stress = f"{payload['decision']} at {payload['stopping_time']} ({payload['successes']}/{payload['trials']})"
        rate = 1000 * found["failures"] / found["rollouts"]
        rows.append({
            "controller": name,
            "plain failures / 1000 (reference)": plain,
            "falsify failures / 1000": rate,
            "ratio": rate / plain if plain else math.inf,
            "modes": len(found["modes"]),
            "largest modes": ", ".join(f"{m['constraint']} {m['count']}" for m in found["modes"][:3]) or "—",
            "IS estimate of P(fail)": e["estimate"],
            "IS interval": _interval(interval),
            "reference P(fail)": p_ref,
            "reference interval": f"[{ref_lo:.4f}, {ref_hi:.4f}]",
            "overlaps the reference": covers,
            "IS rollouts": e["spent"],
            "IS gain": e["gain"],
            "a proposal over ζ could gain": _possible(e.get("proposal_gain")),
            "IS note": e["note"] or "",
            "SIS estimate of P(fail)": sis["estimate"],
            "SIS interval": _interval(sis["confidence_interval"]),
            "SIS rollouts": sis["spent"],
            "SIS gain": sis["gain"],
            "SIS note": sis["note"] or "",
            "under the stress conditions": stress,
        })
        log(f"{name:8s} falsify {found['failures']}/{found['rollouts']} failing (plain {plain:.1f}/1000); IS "
            f"{e['estimate']} ({e['spent']} rollouts); stress: {stress}")
    return rows


def _interval(interval: Sequence[float] | None) -> str:
    return "—" if interval is None else f"[{interval[0]:.4f}, {interval[1]:.4f}]"


#: Re-runs of each failure the estimate used (fresh nuisance): what any proposal over ζ could gain.
RERUNS = 10


def _possible(gain: dict[str, Any] | None) -> str:
    """"at most ×B, ×M at ML (s = …)" from an estimate's re-runs of its failures."""
    if not gain:
        return "—"
    most = "∞" if gain["upper_bound"] is None else f"×{gain['upper_bound']:.1f}"
    ml = "—" if gain["ml_gain"] is None else f"×{gain['ml_gain']:.1f}"
    return f"at most {most}, {ml} at ML (re-fail {gain['refail_rate']:.0%} of {gain['failures_rerun']}×{gain['reruns_each']})"


def sensitivity_rows(ev: Any, controller: LoadedController, base: dict[str, Any], ledger: Any, seed: int,
                     base_samples: int) -> list[dict[str, Any]]:
    """Sobol' indices of one controller's margin and failure indicator (``clearance sensitivity``)."""
    from clearance.search.sensitivity import sensitivity_summary

    out = sensitivity_summary(SearchSettings(**dict(base, controller=controller, ledger=ledger),
                                             master_seed=seed + SENSITIVITY_SEED_OFFSET), base_samples=base_samples)
    failure = {r["parameter"]: r for r in out["outputs"]["failure"]["indices"]}
    rows = []
    for r in out["outputs"]["margin"]["indices"]:
        f = failure.get(r["parameter"])
        rows.append({"controller": ev.entry.name, "parameter": r["parameter"],
                     "margin: first": r["first"],
                     "margin: first interval": f"[{r['first_interval'][0]:.3f}, {r['first_interval'][1]:.3f}]",
                     "margin: total": r["total"],
                     "margin: total interval": f"[{r['total_interval'][0]:.3f}, {r['total_interval'][1]:.3f}]",
                     "failure: first": f["first"] if f else None, "failure: total": f["total"] if f else None,
                     "failure: total interval": (f"[{f['total_interval'][0]:.3f}, {f['total_interval'][1]:.3f}]"
                                                 if f else out["outputs"]["failure"]["note"])})
    return rows


def _exact_interval(failures: int, n: int) -> tuple[float, float]:
    """The reference's exact 95 % (Clopper–Pearson) interval: a reference of 1,000 rollouts sees a
    handful of failures, where a normal interval would be wrong."""
    from scipy.stats import beta

    lo = float(beta.ppf(0.025, failures, n - failures + 1)) if failures > 0 else 0.0
    hi = float(beta.ppf(0.975, failures + 1, n - failures)) if failures < n else 1.0
    return lo, hi
