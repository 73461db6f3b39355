"""Failure modes: which constraints failed, and where in ζ.

The rule, kept simple enough to state in a report: two failures belong to one mode when the
same constraint was violated most (the lowest margin: a hard landing that also bounced off
one leg is a vertical-speed failure) and they lie in one cluster of conditions. Clusters are
cut from an average-linkage tree of the failures' conditions in G's own units (each
parameter centred on its median and divided by half its central 68 % range) at a distance of
1.5·√d — one and a half of G's spreads in every coordinate at once, so only regions that are
apart in most parameters split. The same constraint failing in two separate regions of ζ is
two modes (two causes); one region failing in two ways is two modes too (an engineer fixes a
vertical-speed failure and a tipped-over one differently). Each mode also counts the other
constraints its members failed.

Each mode's representative is its *most likely member under G* — the question adaptive
stress testing asks: of the failures found, which would happen most often? It is the member
of highest G density; under a uniform G, where all members tie, the one nearest G's median
(the least extreme conditions that still fail).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from clearance.evidence.records import RolloutResult
from clearance.safety import SafetySpec
from clearance.search.space import SearchSpace

#: The clustering cut, in G's units per coordinate (see the module docstring).
CUT_PER_COORDINATE = 1.5


@dataclass(frozen=True)
class FailureMode:
    #: The constraint violated most (lowest margin) in every member; "error" for errored rollouts.
    constraint: str
    #: How many members failed each constraint (the primary one included).
    failed: dict[str, int]
    members: tuple[int, ...]
    #: Index of the most likely member under G, its conditions and its log density.
    representative: int
    conditions: dict[str, Any]
    log_density: float
    #: The mode's centre and extent in the searched parameters (min, max of its members).
    extent: dict[str, tuple[float, float]]

    def describe(self) -> dict[str, Any]:
        return {"constraint": self.constraint, "failed_constraints": self.failed, "count": len(self.members),
                "members": list(self.members),
                "most_likely_member": self.representative, "conditions": self.conditions,
                "log_density_under_g": self.log_density,
                "extent": {k: list(v) for k, v in self.extent.items()}}


def primary_constraint(spec: SafetySpec, r: RolloutResult) -> str:
    """The constraint a failed rollout violated most (its lowest margin); "error" if it errored."""
    if r.errored:
        return "error"
    margins = spec.margins(r.record)
    return min(spec.names, key=lambda k: (margins[k], spec.names.index(k)))


def failure_modes(space: SearchSpace, spec: SafetySpec, results: list[RolloutResult]) -> list[FailureMode]:
    """The modes of the failures among ``results``, largest first."""
    failed = [r for r in results if not r.safe]
    if not failed:
        return []
    x = space.values([r.conditions for r in failed])
    centre, spread = space.scale()
    z = (x - centre) / spread
    labels = _clusters(z, CUT_PER_COORDINATE * math.sqrt(space.dim))
    log_g = space.log_density(x)
    groups: dict[tuple[str, int], list[int]] = {}
    for j, r in enumerate(failed):
        groups.setdefault((primary_constraint(spec, r), int(labels[j])), []).append(j)
    modes = []
    for (constraint, _), members in groups.items():
        # Highest density first; then nearest G's median (the tie under a uniform G).
        best = min(members, key=lambda j: (-log_g[j], float(np.sum(z[j] ** 2)), failed[j].index))
        extent = {k: (float(x[members, i].min()), float(x[members, i].max())) for i, k in enumerate(space.names)}
        counts: dict[str, int] = {}
        for j in members:
            for k in (k for k, ok in failed[j].flags.items() if not ok):
                counts[k] = counts.get(k, 0) + 1
        modes.append(FailureMode(constraint, dict(sorted(counts.items(), key=lambda kv: -kv[1])),
                                 tuple(failed[j].index for j in members), failed[best].index,
                                 dict(failed[best].conditions), float(log_g[best]), extent))
    modes.sort(key=lambda m: (-len(m.members), m.constraint, m.representative))
    return modes


def _clusters(z: np.ndarray, cut: float) -> np.ndarray:
    if len(z) == 1:
        return np.zeros(1, dtype=int)
    from scipy.cluster.hierarchy import fcluster, linkage

    return fcluster(linkage(z, method="average"), t=cut, criterion="distance")
