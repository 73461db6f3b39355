"""The nuisance as explicit inputs: the random draws of a rollout that are not its ζ, named by role.

A domain may declare its nuisance (``Domain.nuisance_components``): each component's name, law,
when it is drawn and from which of the rollout's seed streams. Every component stays a
deterministic function of the rollout's seeds, in the simulator's own draw order, so a row whose
nuisance nobody moved is bit for bit what it was before components were named.

A domain whose per-step components can be *moved* also declares how it bins the steps
(``Domain.nuisance_bins``): a rollout steered by a :class:`TiltProposal` draws each step's value of
the component from the exponentially tilted uniform of its bin (``stats.tilted_uniform``) instead of
U(−1, 1), and reports, per bin, how many draws fell there and their sum (:class:`PathStatistics`).
Those two numbers per bin give the path's likelihood ratio under any tilt, so a recorded row's
importance weight is recomputed from the row itself, and a re-simulation that hands out other
values (an edited proposal, an edited draw) shows in the statistics and the draws' digest.
"""

from __future__ import annotations

import hashlib
import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from clearance.errors import DomainError, InvalidInputError, expected
from clearance.stats import tilted_uniform

#: The largest tilt a proposal may put on a bin: a falsification's stress (θ = ±3 puts the mean
#: draw at ±0.67). An estimate's proposals stay within ``ESTIMATE_TILT``: there a draw's weight
#: stays within e^{±2.1} (the per-step Kullback–Leibler divergence of the tilted law is 0.12 at |θ| = 1).
MAX_TILT, ESTIMATE_TILT = 3.0, 1.0
#: Where a rollout's nuisance record lives in its outcome's (and row's) ``extra``.
NUISANCE_KEY = "nuisance"


@dataclass(frozen=True)
class NuisanceComponent:
    """One named part of a rollout's nuisance."""

    name: str
    #: Its law, in words ("U(−1, 1), two per step").
    law: str
    #: When it is drawn: "reset", "step" or "observation".
    drawn: str
    #: The rollout seed stream it comes from ("env_seed": the environment's own generator,
    #: "noise_rng": the sensor-noise stream).
    stream: str
    #: Whether a proposal may move it (``TiltProposal.component``).
    movable: bool = False

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "law": self.law, "drawn": self.drawn, "stream": self.stream,
                "movable": self.movable}

    @staticmethod
    def from_json(data: Any) -> NuisanceComponent:
        if not isinstance(data, Mapping) or not all(isinstance(data.get(k), str) for k in ("name", "law", "drawn",
                                                                                            "stream")):
            raise DomainError(expected("a nuisance component as {name, law, drawn, stream, movable}", repr(data)[:80]))
        return NuisanceComponent(data["name"], data["law"], data["drawn"], data["stream"], bool(data.get("movable")))


@dataclass(frozen=True)
class NuisanceBins:
    """How a domain bins the steps of its movable component: ``dims`` draws per step, each step in
    one of ``labels`` (or in none, where the step can no longer change the outcome)."""

    name: str
    component: str
    dims: int
    labels: tuple[str, ...]

    @property
    def count(self) -> int:
        return len(self.labels)

    def as_json(self) -> dict[str, Any]:
        return {"name": self.name, "component": self.component, "dims": self.dims, "labels": list(self.labels)}

    @staticmethod
    def from_json(data: Any) -> NuisanceBins:
        """Bins a plug-in domain described in its probe (checked: a name, a component, sizes ≥ 1)."""
        if not isinstance(data, Mapping) or not all(isinstance(data.get(k), str) for k in ("name", "component")) \
                or isinstance(data.get("dims"), bool) or not isinstance(data.get("dims"), int) or data["dims"] < 1 \
                or not isinstance(data.get("labels"), list) or not data["labels"]:
            raise DomainError(expected("nuisance bins as {name, component, dims ≥ 1, labels}", repr(data)[:80]))
        return NuisanceBins(data["name"], data["component"], data["dims"], tuple(str(x) for x in data["labels"]))


@dataclass(frozen=True)
class TiltProposal:
    """Per-bin tilts θ[d][b] of a movable per-step component (0 everywhere: the component's own law)."""

    component: str
    bins: str
    tilts: tuple[tuple[float, ...], ...]

    @staticmethod
    def untilted(bins: NuisanceBins) -> TiltProposal:
        return TiltProposal(bins.component, bins.name, tuple((0.0,) * bins.count for _ in range(bins.dims)))

    def to_json(self) -> dict[str, Any]:
        return {"component": self.component, "bins": self.bins, "family": "tilted-uniform",
                "tilts": [list(row) for row in self.tilts]}

    @staticmethod
    def from_json(data: object, bins: NuisanceBins) -> TiltProposal:
        """The proposal a row recorded, checked against the domain's bins (a forged one is refused)."""
        if not isinstance(data, Mapping) or data.get("component") != bins.component or data.get("bins") != bins.name:
            raise InvalidInputError(expected(f"a tilt proposal of {bins.component} over the bins {bins.name}",
                                             repr(data)[:80]))
        rows = data.get("tilts")
        if not isinstance(rows, list) or len(rows) != bins.dims or any(
                not isinstance(r, list) or len(r) != bins.count for r in rows):
            raise InvalidInputError(expected(f"{bins.dims} rows of {bins.count} tilts", repr(rows)[:80]))
        tilts = tuple(tuple(_tilt(v) for v in r) for r in rows)
        return TiltProposal(bins.component, bins.name, tilts)

    def draw(self, dim: int, bin_index: int, value: float) -> float:
        """The moved value of a draw whose own value (from U(−1, 1)) is ``value``: the tilted law's
        quantile at the same probability (inverse transform), so a moved path is a monotone coupling
        of the unmoved one, and an untilted bin keeps its values exactly."""
        theta = self.tilts[dim][bin_index]
        return value if theta == 0.0 else tilted_uniform.sample(theta, 0.5 * (value + 1.0))


def _tilt(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or abs(value) > MAX_TILT:
        raise InvalidInputError(expected(f"a tilt in [−{MAX_TILT:g}, {MAX_TILT:g}]", value))
    return float(value)


@dataclass(frozen=True)
class Steering:
    """How one rollout's movable component is drawn: from ``proposal`` (``moved``), or from its own
    law while the path's statistics under ``proposal`` are kept (the defensive share of a mixture)."""

    proposal: TiltProposal
    moved: bool


@dataclass
class PathStatistics:
    """Per (draw, bin): how many of a path's draws fell there and their sum; and a digest of every
    value handed out (moved or not), in order."""

    dims: int
    count: int
    counts: list[list[int]] = field(default_factory=list)
    sums: list[list[float]] = field(default_factory=list)
    draws: int = 0
    _hash: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.counts = [[0] * self.count for _ in range(self.dims)]
        self.sums = [[0.0] * self.count for _ in range(self.dims)]
        self._hash = hashlib.sha256()

    def add(self, dim: int, bin_index: int | None, value: float) -> None:
        self.draws += 1
        self._hash.update(struct.pack("<d", value))
        if bin_index is not None:
            self.counts[dim][bin_index] += 1
            self.sums[dim][bin_index] += value

    def to_json(self, component: str, moved: bool) -> dict[str, Any]:
        """The row's record: non-empty bins as [draw, bin, count, sum], the digest, whether moved."""
        cells = [[d, b, self.counts[d][b], self.sums[d][b]] for d in range(self.dims) for b in range(self.count)
                 if self.counts[d][b]]
        return {"component": component, "moved": moved, "draws": self.draws, "bins": cells,
                "digest": self._hash.hexdigest()[:32]}


def recorded_cells(record: object, dims: int, count: int) -> list[tuple[int, int, int, float]]:
    """A row's nuisance record's non-empty bins as (draw, bin, draws there, their sum), checked:
    the one reader of what :meth:`PathStatistics.to_json` writes."""
    if not isinstance(record, Mapping) or not isinstance(record.get("bins"), list):
        raise DomainError(expected("a row's nuisance record with its bins", repr(record)[:80]))
    cells = []
    for cell in record["bins"]:
        if not (isinstance(cell, list) and len(cell) == 4 and all(isinstance(c, int) and not isinstance(c, bool)
                                                                   for c in cell[:3])
                and isinstance(cell[3], (int, float)) and 0 <= cell[0] < dims and 0 <= cell[1] < count):
            raise DomainError(expected("nuisance bins as [draw, bin, count, sum]", repr(cell)[:80]))
        cells.append((cell[0], cell[1], cell[2], float(cell[3])))
    return cells


def bin_statistics(records: Sequence[object], bins: NuisanceBins) -> tuple[np.ndarray, np.ndarray]:
    """Per path, draw and bin: the counts and sums of ``records`` (None: a path with no draws), as
    arrays of shape (paths, draws per step, bins) — what a cross-entropy update fits."""
    counts = np.zeros((len(records), bins.dims, bins.count))
    sums = np.zeros_like(counts)
    for i, record in enumerate(records):
        for d, b, n, total in (() if record is None else recorded_cells(record, bins.dims, bins.count)):
            counts[i, d, b], sums[i, d, b] = n, total
    return counts, sums


def recorded_log_ratio(record: object, proposal: TiltProposal) -> float:
    """log Q/P of a recorded row's path under ``proposal``, from its nuisance record alone."""
    total = 0.0
    for d, b, n, s in recorded_cells(record, len(proposal.tilts), len(proposal.tilts[0])):
        total += tilted_uniform.path_log_ratio([n], [s], [proposal.tilts[d][b]])
    return total


def nuisance_bins_of(domain: Any) -> NuisanceBins | None:
    """The bins of the domain's movable per-step component (None: it has none)."""
    bins = getattr(domain, "nuisance_bins", None)
    return bins if isinstance(bins, NuisanceBins) else None


def nuisance_components_of(domain: Any) -> Sequence[NuisanceComponent]:
    return tuple(getattr(domain, "nuisance_components", ()) or ())


def steered_log_weight(record: object, proposal: TiltProposal, share: float) -> float:
    """The log importance weight of a row drawn from share·P + (1 − share)·Q (Q: ``proposal``), from
    its nuisance record: what the sampler records and what an audit recomputes."""
    return tilted_uniform.defensive_log_weight(recorded_log_ratio(record, proposal), share)
