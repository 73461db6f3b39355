"""``estimate --method sis-ce``: sequential importance sampling over the per-step nuisance.

Every rollout's ζ is drawn from G; what moves is the domain's movable per-step component (the
lander's engine dispersion, two U(−1, 1) draws a step): in each bin of the state the domain
defines (phase, altitude, engines firing), its draws come from an exponentially tilted uniform
q_θ (``stats.tilted_uniform``), the bins' tilts θ learned by the cross-entropy method from the
lowest-margin rollouts of each stage (multilevel, as ``is-ce`` does over ζ).

Why the weights stay usable over ~330 steps: each rollout is drawn from the *defensive mixture of
path laws* λ·P + (1 − λ)·Q — with probability λ its dispersion is left alone, else moved — so its
weight is 1/(λ + (1 − λ)·Q/P(path)) ≤ 1/λ, whatever the path's likelihood ratio (a product over
hundreds of steps, which a per-step mixture would not bound). Q/P(path) is computable for a path
drawn either way from its per-bin counts and sums, which the row records; the estimator is
unbiased for any θ (each stage's θ depends only on earlier stages). Capping each step's weight
would bias it, and moving only a window would need the window's end (touchdown) before it happens;
the tilts are bounded instead (|θ| ≤ ``ESTIMATE_TILT``), which bounds the per-step divergence.

``clearance falsify --move-nuisance`` uses the same sampler as a stress: every rollout moved, the
tilts fitted to each generation's lowest margins without weights (a search for failures need not
stay unbiased), up to ``MAX_TILT``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from clearance.domains.nuisance import (
    ESTIMATE_TILT,
    MAX_TILT,
    NUISANCE_KEY,
    NuisanceBins,
    Steering,
    TiltProposal,
    bin_statistics,
    nuisance_bins_of,
    steered_log_weight,
)
from clearance.errors import DomainError, InvalidInputError, expected
from clearance.evidence.records import RolloutResult
from clearance.search.space import SearchSpace
from clearance.stats.tilted_uniform import cross_entropy_tilts

#: Pseudo-draws of mean 0 each bin's cross-entropy update starts from (a bin the elite paths visit
#: a few times keeps a small tilt), and the share of the new fit in each smoothed update.
PRIOR_DRAWS, SMOOTHING = 20.0, 0.7


def movable_bins(domain: Any, option: str) -> NuisanceBins:
    """The bins of the domain's movable per-step nuisance, or a one-line refusal of ``option``."""
    bins = nuisance_bins_of(domain)
    if bins is None:
        raise InvalidInputError(expected(f"a domain whose per-step nuisance can be moved for {option} (`clearance "
                                         "domains NAME` says which components can; the lander's dispersion can)",
                                         getattr(domain, "name", "?")))
    return bins


class TiltSampler:
    """ζ from G; the movable per-step component from λ·P + (1 − λ)·Q_θ, θ adapted by cross-entropy."""

    name = "sis-ce"

    def __init__(self, space: SearchSpace, rng: np.random.Generator, bins: NuisanceBins, defensive: float,
                 rarity: float = 0.1, limit: float = ESTIMATE_TILT) -> None:
        self.space, self.rng, self.bins = space, rng, bins
        self.defensive, self.rarity, self.limit = defensive, rarity, limit
        self.proposal = TiltProposal.untilted(bins)
        self.level = math.inf
        self.stages = 0

    def ask(self, n: int) -> tuple[np.ndarray, list[Steering], list[dict[str, Any]]]:
        """``n`` points of G, how each rollout's nuisance is drawn, and what each row records of it."""
        x = self.space.from_unit(self.rng.uniform(size=(n, self.space.dim)))
        return x, *self.steer(n)

    def steer(self, n: int) -> tuple[list[Steering], list[dict[str, Any]]]:
        """How each of ``n`` rollouts draws its nuisance (from Q with probability 1 − λ), and its record."""
        moved = self.rng.uniform(size=n) >= self.defensive if self.defensive > 0 else np.ones(n, dtype=bool)
        law = self.proposal.to_json()
        steering = [Steering(self.proposal, bool(m)) for m in moved]
        extras = [{"proposal": law, "drawn_from": "proposal" if m else "G", "defensive": self.defensive}
                  for m in moved]
        return steering, extras

    def weigh(self, row: RolloutResult, extra: Mapping[str, Any]) -> dict[str, Any]:
        """The row's log weight, from its nuisance record (an errored rollout's: its draws until the
        error; one whose simulator itself failed has none and is weighted as drawn from G)."""
        record = (row.extra or {}).get(NUISANCE_KEY)
        if record is None and not row.errored:
            raise DomainError(expected(f"the {self.bins.component} draws of a steered rollout in its outcome's "
                                       f"extra[{NUISANCE_KEY!r}]", f"rollout {row.index} without them"))
        if record is None:
            return {"log_weight": 0.0}
        drawn_by = TiltProposal.from_json(extra["proposal"], self.bins)  # what its row records it came from
        return {"log_weight": steered_log_weight(record, drawn_by, float(extra["defensive"]))}

    def tell(self, batch: list[RolloutResult], margins: np.ndarray, log_weights: np.ndarray | None = None) -> None:
        """One cross-entropy stage: the tilts refitted to the rollouts at or below this stage's level
        (weighted by their importance weights; unweighted without, as a stress search)."""
        self.stages += 1
        self.level = max(float(np.quantile(margins, self.rarity)), 0.0)
        counts, sums = bin_statistics([(r.extra or {}).get(NUISANCE_KEY) for r in batch], self.bins)
        elite = margins <= self.level
        w = elite.astype(float) if log_weights is None else np.where(elite, np.exp(log_weights - log_weights.max()), 0.0)
        previous = np.array(self.proposal.tilts)
        tilts = cross_entropy_tilts(counts, sums, w, prior=PRIOR_DRAWS, limit=min(self.limit, MAX_TILT),
                                    previous=previous, smoothing=SMOOTHING)
        self.proposal = TiltProposal(self.bins.component, self.bins.name,
                                     tuple(tuple(float(v) for v in row) for row in tilts))

    def describe(self) -> dict[str, Any]:
        tilted = sum(1 for row in self.proposal.tilts for v in row if v != 0.0)
        return {"law": f"G × {self.bins.component} from {self.defensive:g}·P + {1 - self.defensive:g}·Q "
                       f"({tilted} of {self.bins.dims * self.bins.count} bins tilted)"}
