"""``clearance sensitivity``: which operating conditions drive the margin and the failures.

A Saltelli design over G's quantile cube (``stats.sensitivity``): base rows A_j and B_j from
one scrambled Sobol' sequence in 2d dimensions, and for each parameter i the row AB_j^(i) —
A_j with parameter i from B_j. The nuisance is one more input, handled with common random
numbers: every AB_j^(i) reuses A_j's nuisance streams (``RolloutTask.nuisance``), so two rows
that differ in one parameter differ in nothing else, and one more row per j, A_j's conditions
with B_j's nuisance, gives the nuisance's own indices ("nuisance (seeds, noise)"). Without
that, the nuisance's share would be spread over every parameter's total index.

Rollouts: base_samples × (d + 3). Indices for the margin (continuous: informative from the
first rows) and for the failure indicator (only once enough failures are in the design —
below ``MIN_DESIGN_FAILURES`` the result says so instead of printing noise).
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from clearance.errors import InvalidInputError, expected
from clearance.evidence.records import RolloutResult
from clearance.search.runner import SearchCampaign, SearchProgress, SearchSettings, finished_search, margins_of
from clearance.search.space import SearchSpace
from clearance.stats.sensitivity import SobolIndices, sobol_from_design

NUISANCE = "nuisance (seeds, noise)"
#: How to read the indices (printed with them).
READING = ("first: the share of the variance the parameter explains alone; total: with all its interactions, "
           "the nuisance's included — in a chaotic simulator a change in any parameter redraws the trajectory "
           "the nuisance made, so totals can sum well above 1")
#: Failures in the A and B rows below which the failure indicator's indices are not given.
MIN_DESIGN_FAILURES = 10


@dataclass(frozen=True)
class SobolRow:
    """One parameter's indices for one output, with their bootstrap intervals."""

    parameter: str
    first: float
    first_interval: tuple[float, float]
    total: float
    total_interval: tuple[float, float]


@dataclass
class SensitivityResult:
    names: tuple[str, ...]
    base_samples: int
    margin: SobolIndices
    failure: SobolIndices | None
    failure_note: str | None
    campaign_id: int
    ledger: str | None
    results: list[RolloutResult] = field(repr=False)

    def ranked(self, output: str) -> list[SobolRow]:
        """The indices of ``output`` (``margin`` or ``failure``), largest total first; none for the
        failure indicator when too few failures were seen (``failure_note`` says why)."""
        s = self.margin if output == "margin" else self.failure
        if s is None:
            return []
        rows = [SobolRow(k, float(s.first[i]), _pair(s.first_interval[i]), float(s.total[i]), _pair(s.total_interval[i]))
                for i, k in enumerate(self.names)]
        return sorted(rows, key=lambda r: -r.total)

    def to_json(self) -> dict[str, Any]:
        """What ``--json`` prints and the search's campaign records as its summary."""
        def rows(output: str) -> list[dict[str, Any]]:
            return [{**asdict(r), "first_interval": list(r.first_interval), "total_interval": list(r.total_interval)}
                    for r in self.ranked(output)]

        return {"base_samples": self.base_samples, "rollouts": len(self.results), "confidence": self.margin.confidence,
                "reading": READING,
                "outputs": {"margin": {"indices": rows("margin"), "variance": self.margin.variance, "note": None},
                            "failure": {"indices": rows("failure"),
                                        "variance": self.failure.variance if self.failure else None,
                                        "note": self.failure_note}},
                "campaign_id": self.campaign_id, "ledger": self.ledger}


def _pair(interval: Any) -> tuple[float, float]:
    return float(interval[0]), float(interval[1])


def design_rows(space: SearchSpace, n: int, rng: np.random.Generator) -> tuple[list[np.ndarray], list[int]]:
    """The design's points in the unit cube and each row's nuisance source, row j's block being
    [A_j, B_j, AB_j^(1) … AB_j^(d), A_j with B_j's nuisance]; nuisance sources are indices of
    the block's A or B row."""
    from scipy.stats import qmc

    d = space.dim
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        ab = qmc.Sobol(2 * d, scramble=True, rng=rng).random(n)
    points, nuisance = [], []
    block = d + 3
    for j in range(n):
        a, b = ab[j, :d], ab[j, d:]
        ia, ib = j * block, j * block + 1
        points += [a, b]
        nuisance += [ia, ib]
        for i in range(d):
            mixed = a.copy()
            mixed[i] = b[i]
            points.append(mixed)
            nuisance.append(ia)
        points.append(a)
        nuisance.append(ib)
    return points, nuisance


#: 2^20 base samples are ~10^7 rollouts for a handful of parameters: beyond any budget a Sobol'
#: analysis needs (2^40 was accepted and failed allocating its design).
MAX_BASE_SAMPLES = 1 << 20


def sensitivity(s: SearchSettings, *, base_samples: int = 256, confidence: float = 0.95,
                progress: SearchProgress = None) -> SensitivityResult:
    if isinstance(base_samples, bool) or not isinstance(base_samples, int) or base_samples < 8 or \
            base_samples & (base_samples - 1) or base_samples > MAX_BASE_SAMPLES:
        raise InvalidInputError(expected(f"--base-samples a power of 2 in 8 … {MAX_BASE_SAMPLES}", base_samples))
    space = SearchSpace.of(s.conditions)
    d = space.dim
    total = base_samples * (d + 3)
    units, nuisance = design_rows(space, base_samples, s.search_rng())
    x = space.from_unit(np.array(units))
    with SearchCampaign(s, "sensitivity", _recorded(base_samples, confidence)) as run:
        results: list[RolloutResult] = []
        chunk = 32 * (d + 3)  # whole blocks per generation, so progress lines come often
        for start in range(0, total, chunk):
            stop = min(total, start + chunk)
            extras = [{"design_row": k // (d + 3), "role": _role(k % (d + 3), space), "nuisance_index": nuisance[k]}
                      for k in range(start, stop)]
            results += run.run([space.to_conditions(row) for row in x[start:stop]], extras, nuisance[start:stop])
            if progress:
                progress(len(results), sum(not r.safe for r in results), total)
        rng = s.search_rng()
        margins = margins_of(s.spec, results).reshape(base_samples, d + 3)
        failed = np.array([not r.safe for r in results], dtype=float).reshape(base_samples, d + 3)
        margin = _indices(margins, rng, confidence)
        n_fail = int(failed[:, :2].sum())
        failure, note = None, None
        if n_fail >= MIN_DESIGN_FAILURES:
            failure = _indices(failed, rng, confidence)
        else:
            note = (f"expected at least {MIN_DESIGN_FAILURES} failures among the design's A and B rows for the failure "
                    f"indicator's indices, got {n_fail}: a larger --base-samples, or the margin's indices")
        result = SensitivityResult((*space.names, NUISANCE), base_samples, margin, failure, note, run.id,
                                   run.ledger_path, results)
        run.finish(result.to_json())
    return result


def _recorded(base_samples: int, confidence: float) -> dict[str, Any]:
    return {"base_samples": base_samples, "confidence": confidence}


def sensitivity_summary(s: SearchSettings, *, base_samples: int = 256) -> dict[str, Any]:
    """``sensitivity(...).to_json()``, or the summary of the same design already in the ledger."""
    done = finished_search(s, "sensitivity", _recorded(base_samples, 0.95))
    return done if done is not None else sensitivity(s, base_samples=base_samples).to_json()


def _role(k: int, space: SearchSpace) -> str:
    if k < 2:
        return "AB"[k]
    return f"AB:{space.names[k - 2]}" if k - 2 < space.dim else f"AB:{NUISANCE}"


def _indices(values: np.ndarray, rng: np.random.Generator, confidence: float) -> SobolIndices:
    """values: (n, d + 3) per design block → indices of the d parameters and the nuisance."""
    f_a, f_b, f_ab = values[:, 0], values[:, 1], values[:, 2:].T
    return sobol_from_design(f_a, f_b, f_ab, rng, confidence=confidence)
