"""Where and why a controller fails: rows for the report's failure analysis.

Everything here reads recorded rollouts only (their operating condition ζ, outcome record
and constraint flags) and returns plain rows; ``report/`` renders them.

- :func:`safe_rate_by_parameter`: the posterior safe rate per equal-width bin of every
  parameter that varies in the campaign (eq:beta_posterior within each bin), with failures;
- :func:`failure_concentration`: per constraint, the parameter whose values differ most
  between the rollouts that violated it and the safe ones (standardized mean shift);
- :func:`failure_map`: the failure rate over a grid of the two most influential parameters;
- :func:`failed_rollout_rows`: each failed rollout's ζ, its violated constraints with the
  measured value and the limit, and the exact replay command.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from clearance.evidence.records import RolloutResult
from clearance.safety import parse_spec
from clearance.stats import BetaPrior
from clearance.stats.conditional import binned_capability


def varying_parameters(results: Sequence[RolloutResult]) -> list[str]:
    """Numeric operating parameters that take more than one value in ``results``."""
    if not results:
        return []
    keys = [k for k, v in results[0].conditions.items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
    return [k for k in sorted(keys) if len({float(r.conditions[k]) for r in results}) > 1]


def _values(results: Sequence[RolloutResult], key: str) -> np.ndarray:
    return np.array([float(r.conditions[key]) for r in results])


def safe_rate_by_parameter(results: Sequence[RolloutResult], p0: float, bins: int = 5,
                           prior: BetaPrior | None = None) -> dict[str, list[dict[str, Any]]]:
    """For each varying parameter, rows of (lo, hi, n, successes, failures, mean, ci_lo, ci_hi)."""
    safe = np.array([r.safe for r in results], dtype=bool)
    out = {}
    for key in varying_parameters(results):
        rows = binned_capability(_values(results, key), safe, bins, p0, prior or BetaPrior())
        for row in rows:
            row["failures"] = row["n"] - row["successes"]
        out[key] = rows
    return out


def _shift(values: np.ndarray, failed: np.ndarray) -> float:
    """(mean among failed − mean among the others) / standard deviation over all rollouts."""
    sd = float(np.std(values))
    if sd == 0 or failed.all() or not failed.any():
        return 0.0
    return float((values[failed].mean() - values[~failed].mean()) / sd)


def failure_concentration(results: Sequence[RolloutResult]) -> list[dict[str, Any]]:
    """Per constraint with failures: the parameter of largest |shift| between its failures and the rest."""
    if not results:
        return []
    columns = {k: _values(results, k) for k in varying_parameters(results)}
    rows = []
    for name in results[0].flags:
        failed = np.array([not r.flags.get(name, False) for r in results])
        if not failed.any() or not columns:
            continue
        shifts = {k: _shift(v, failed) for k, v in columns.items()}
        key = max(shifts, key=lambda k: abs(shifts[k]))
        v = columns[key]
        rows.append({"constraint": name, "failures": int(failed.sum()), "parameter": key,
                     "mean when violated": float(v[failed].mean()),
                     "mean otherwise": float(v[~failed].mean()) if (~failed).any() else None,
                     "shift (sd)": shifts[key]})
    return rows


def most_influential(results: Sequence[RolloutResult], k: int = 2) -> list[str]:
    """The ``k`` parameters whose values shift most between unsafe and safe rollouts."""
    failed = np.array([not r.safe for r in results])
    shifts = {p: abs(_shift(_values(results, p), failed)) for p in varying_parameters(results)}
    return sorted(shifts, key=lambda p: -shifts[p])[:k]


def failure_map(results: Sequence[RolloutResult], x: str, y: str, bins: int = 4) -> dict[str, Any]:
    """Failure rate and count on a bins × bins grid of parameters ``x`` and ``y`` (equal-width)."""
    vx, vy = _values(results, x), _values(results, y)
    failed = np.array([not r.safe for r in results])
    ex = np.linspace(vx.min(), vx.max(), bins + 1)
    ey = np.linspace(vy.min(), vy.max(), bins + 1)
    ix = np.clip(np.searchsorted(ex, vx, side="right") - 1, 0, bins - 1)
    iy = np.clip(np.searchsorted(ey, vy, side="right") - 1, 0, bins - 1)
    n = np.zeros((bins, bins), dtype=int)
    f = np.zeros((bins, bins), dtype=int)
    np.add.at(n, (iy, ix), 1)
    np.add.at(f, (iy, ix), failed.astype(int))
    with np.errstate(invalid="ignore", divide="ignore"):
        rate = np.where(n > 0, f / np.maximum(n, 1), np.nan)
    return {"x": x, "y": y, "x_edges": ex.tolist(), "y_edges": ey.tolist(), "n": n.tolist(), "failures": f.tolist(),
            "rate": rate.tolist()}


def failed_rollout_rows(results: Sequence[RolloutResult], spec: dict[str, Any], ledger: str, campaign_id: int,
                        limit: int) -> list[dict[str, Any]]:
    """Each failed rollout (up to ``limit``): ζ, what failed with value and limit, the replay command."""
    constraints = {c.name: c for c in parse_spec(spec.get("name", "recorded spec"), spec["constraints"]).constraints}
    params = varying_parameters(results)
    rows = []
    for r in [r for r in results if not r.safe][:limit]:
        violated = []
        for name, ok in r.flags.items():
            if ok:
                continue
            c = constraints[name]
            value = r.record.get(c.quantity)
            shown = "no value (no touchdown)" if value is None else f"{value:.4g}"
            violated.append(f"{name}: {c.quantity} = {shown}, needs {c.text()}")
        if violated and all(v is None for v in r.record.values()):
            violated = [f"no touchdown before the episode ended: all {len(violated)} constraints unmet"]
        rows.append({"index": r.index, "seed": r.seed, "end reason": r.end_reason,
                     "conditions ζ": ", ".join(f"{k} {float(r.conditions[k]):.3g}" for k in params),
                     "failed constraints": "; ".join(violated) or (r.error or ""),
                     "replay": f"clearance replay {ledger} --campaign {campaign_id} --index {r.index} "
                               f"--out rollout-{r.index}.gif"})
    return rows


def distribution_rows(conditions: dict[str, Any]) -> list[dict[str, Any]]:
    """The campaign's operating-condition distribution as (parameter, law, range) rows; of a
    mixture (scenarios, regimes), each component's, its name and share of G before its parameters."""
    from clearance.conditions.mixture import MIXTURE_KEY

    parts = conditions.get("parameters", {}).get(MIXTURE_KEY)
    if isinstance(parts, list):
        return [row for part in parts for row in
                [{"parameter": f"{part.get('label')} ({float(part.get('weight', 0)):.0%} of G)", "law": "", "range": ""},
                 *distribution_rows(part)]]
    rows = []
    for name, spec in sorted(conditions.get("parameters", {}).items()):
        if isinstance(spec, dict) and len(spec) == 1:
            (law, args), = spec.items()
            rng = f"[{args[0]:g}, {args[1]:g}]" if law in ("uniform", "loguniform") else \
                f"mean {args[0]:g}, sd {args[1]:g}" if law == "normal" else str(args)
            rows.append({"parameter": name, "law": law, "range": rng})
        else:
            rows.append({"parameter": name, "law": "fixed", "range": str(spec).lower() if isinstance(spec, bool) else f"{spec:g}"})
    return rows
