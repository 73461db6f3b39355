"""Where a search puts its next rollouts: plain sampling, Sobol', CMA-ES, the cross-entropy method.

Each sampler proposes a generation of operating conditions (``ask``), then learns from
their safety margins (``tell``, lower is closer to failure). All draw from one generator
the search derives from the campaign's seed tree (``SEARCH_STREAM``), so a search is
reproducible from its master seed; CMA-ES is given that generator too (the ``cma`` package
would otherwise seed NumPy's global one).

- ``thompson`` (the default): Thompson sampling on a Bayesian regression of the margin over
  G's quantile cube — each proposed point minimizes one posterior draw of the fitted margin,
  so it goes where failure is predicted, or where the fit is still unsure;
- ``random``: ζ ~ G, plain sampling (the baseline every other method is measured against);
- ``sobol``: a scrambled Sobol' sequence through G's quantiles (G's support evenly covered);
- ``cma``: CMA-ES (the ``cma`` package) minimizing the margin in G's quantile cube;
- ``cem``: the cross-entropy method on a product of truncated normals inside G's support,
  starting from G itself (``stats.cross_entropy``).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Protocol

import numpy as np

from clearance.conditions import ConditionDistribution, TruncatedNormal
from clearance.search import FALSIFY_METHODS
from clearance.search.space import SearchSpace
from clearance.stats.cross_entropy import cross_entropy_update


class Sampler(Protocol):
    name: str

    def ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``n`` points (n, d) in the searched parameters and log g/q of each (0 when drawn from
        G itself; NaN for a search whose points have no density, Sobol' and CMA-ES)."""
        ...

    def tell(self, x: np.ndarray, margins: np.ndarray) -> None: ...

    def describe(self) -> dict[str, Any]:
        """The law the last ``ask`` drew from (recorded with each rollout it proposed)."""
        ...


class RandomSampler:
    name = "random"

    def __init__(self, space: SearchSpace, rng: np.random.Generator) -> None:
        self.space, self.rng = space, rng

    def ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        return self.space.from_unit(self.rng.uniform(size=(n, self.space.dim))), np.zeros(n)

    def tell(self, x: np.ndarray, margins: np.ndarray) -> None:
        pass

    def describe(self) -> dict[str, Any]:
        return {"law": "G"}


class SobolSampler(RandomSampler):
    name = "sobol"

    def __init__(self, space: SearchSpace, rng: np.random.Generator) -> None:
        from scipy.stats import qmc

        super().__init__(space, rng)
        self.engine = qmc.Sobol(space.dim, scramble=True, rng=rng)

    def ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        with warnings.catch_warnings():  # a generation need not be a power of 2: balance is a nicety
            warnings.simplefilter("ignore", UserWarning)
            u = self.engine.random(n)
        return self.space.from_unit(u), np.full(n, math.nan)

    def describe(self) -> dict[str, Any]:
        return {"law": "scrambled Sobol' sequence through G's quantiles"}


class CmaSampler:
    name = "cma"

    def __init__(self, space: SearchSpace, rng: np.random.Generator, population: int) -> None:
        import cma

        self.space, self.rng = space, rng
        options = {"bounds": [0.0, 1.0], "popsize": population, "seed": math.nan, "verbose": -9,
                   "verb_log": 0, "verb_disp": 0, "randn": lambda *shape: rng.standard_normal(shape),
                   "tolfun": 0.0, "tolx": 1e-9, "tolflatfitness": 10**9}
        self.es = cma.CMAEvolutionStrategy(np.full(space.dim, 0.5), 0.3, options)
        self.pending: list[np.ndarray] = []

    def ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        self.pending = [np.asarray(u, dtype=float) for u in self.es.ask(number=n)]
        return self.space.from_unit(np.array(self.pending)), np.full(n, math.nan)

    def tell(self, x: np.ndarray, margins: np.ndarray) -> None:
        # A short last generation (the budget's remainder) teaches nothing: CMA-ES needs a whole one.
        if len(self.pending) == len(margins) == self.es.popsize:
            self.es.tell(self.pending, [float(m) for m in margins])

    def describe(self) -> dict[str, Any]:
        return {"law": "CMA-ES in G's quantile cube", "generation": int(self.es.countiter),
                "sigma": float(self.es.sigma)}


class CrossEntropySampler:
    """The cross-entropy method; with ``defensive`` = λ > 0 it draws from λ·G + (1 − λ)·q, which
    bounds every importance weight by 1/λ (Hesterberg's defensive mixture: a failure region
    the proposal missed costs variance, never a wild weight)."""

    name = "cem"

    def __init__(self, space: SearchSpace, rng: np.random.Generator, *, rarity: float = 0.1,
                 smoothing: float = 0.7, defensive: float = 0.0, weighted: bool = False, shift_z: float = 0.0
                 ) -> None:
        self.space, self.rng = space, rng
        self.rarity, self.smoothing, self.defensive, self.weighted = rarity, smoothing, defensive, weighted
        self.shift_z, self.stages = shift_z, 0
        self.mean, self.std = space.mean_std()
        self.min_std = 0.02 * self.std
        low, high = space.bounds()
        # A normal G is unbounded: truncate the proposal where G has 1e-9 of its mass.
        edge = space.from_unit(np.array([[1e-9] * space.dim, [1 - 1e-9] * space.dim]))
        self.low, self.high = np.where(np.isfinite(low), low, edge[0]), np.where(np.isfinite(high), high, edge[1])
        self.adapted = False  # the first generation is G itself
        #: Parameters the method has moved: the others keep G's own marginal exactly (a truncated
        #: normal "matching" a uniform would put a weight ≠ 1 on every rollout in every dimension).
        self.moved = np.zeros(space.dim, dtype=bool)

    def proposal(self) -> ConditionDistribution:
        """q as a distribution over whole ζ (G's fixed parameters unchanged): what
        ``--emit-conditions`` writes."""
        marginals = dict(self.space.distribution.marginals)
        for j, k in enumerate(self.space.names):
            if self.moved[j]:
                marginals[k] = TruncatedNormal(float(self.mean[j]), float(self.std[j]), float(self.low[j]),
                                               float(self.high[j]))
        return ConditionDistribution(f"{self.space.distribution.name}-stress", marginals)

    def _log_q(self, x: np.ndarray) -> np.ndarray:
        q = self.proposal()
        with np.errstate(divide="ignore"):
            return np.sum([np.log(q.marginals[k].density(x[:, j])) for j, k in enumerate(self.space.names)], axis=0)

    def ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        d = self.space.dim
        if not self.adapted:
            return self.space.from_unit(self.rng.uniform(size=(n, d))), np.zeros(n)
        u = self.rng.uniform(size=(n, d))
        from_g = self.rng.uniform(size=n) < self.defensive
        q = self.proposal()
        x = np.column_stack([q.marginals[k].ppf(u[:, j]) for j, k in enumerate(self.space.names)])
        if from_g.any():
            x[from_g] = self.space.from_unit(u[from_g])
        log_g, log_q = self.space.log_density(x), self._log_q(x)
        if self.defensive > 0:
            log_q = np.logaddexp(math.log(self.defensive) + log_g, math.log1p(-self.defensive) + log_q)
        return x, log_g - log_q

    def tell(self, x: np.ndarray, margins: np.ndarray, log_weights: np.ndarray | None = None) -> None:
        w = np.exp(log_weights) if (self.weighted and log_weights is not None) else None
        self.stages += 1
        # Dynamic smoothing of the spread, β_t = β − β(1 − 1/t)^5 with β = 0.8: large steps
        # first, ever smaller ones after, so early noise cannot shrink q onto a lucky point.
        beta = 0.8 - 0.8 * (1 - 1 / self.stages) ** 5
        stage = cross_entropy_update(x, margins, self.mean, self.std, w, rarity=self.rarity,
                                     smoothing=self.smoothing, std_smoothing=beta, min_std=self.min_std,
                                     shift_z=self.shift_z)
        self.mean = np.clip(stage.mean, self.low, self.high)
        self.std, self.adapted = stage.std, True
        self.moved |= stage.moved
        self.level = stage.level

    def describe(self) -> dict[str, Any]:
        if not self.adapted:
            return {"law": "G"}
        law: dict[str, Any] = {"law": "truncated-normal product", "parameters": self.proposal().describe()["parameters"]}
        return law if self.defensive == 0 else {"law": "defensive mixture", "g_share": self.defensive, "q": law}


class ThompsonSampler:
    """Thompson sampling on a Bayesian linear regression of the margin (beyond the paper).

    The margin of one rollout is noisy — the nuisance (wind phase, sensor noise, the reset
    seed) moves it as much as ζ does — so a search that ranks single rollouts (CMA-ES, the
    cross-entropy method) follows the noise for many generations. A regression over *all*
    rollouts so far averages the noise away. The model is additive in each parameter's G
    quantile u_i with a linear and a quadratic term, m ≈ β₀ + Σ a_i(u_i − ½) + b_i(u_i − ½)²,
    with a ridge prior (λ = 1) and the residual variance as noise; each new point minimizes
    one draw of β from its posterior, coordinate by coordinate (additive: closed form on
    [0, 1]), plus a small jitter. Where the fit is sure, the draws agree and the points
    concentrate on the predicted failure region; where it is not, they spread. The first
    points are a scrambled Sobol' design, 4·(2d + 1) of them (at least 50, at most a
    quarter of the budget): enough rows for the 2d + 1 coefficients.
    """

    name = "thompson"
    JITTER = 0.02
    RIDGE = 1.0

    def __init__(self, space: SearchSpace, rng: np.random.Generator, budget: int) -> None:
        from scipy.stats import qmc

        self.space, self.rng = space, rng
        self.design = qmc.Sobol(space.dim, scramble=True, rng=rng)
        self.initial = int(min(max(50, 4 * (2 * space.dim + 1)), max(budget // 4, 2)))
        self.u = np.zeros((0, space.dim))
        self.margins = np.zeros(0)
        self.pending = np.zeros((0, space.dim))

    def _features(self, u: np.ndarray) -> np.ndarray:
        return np.column_stack([np.ones(len(u)), u - 0.5, (u - 0.5) ** 2])

    def posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and covariance of β given every rollout so far (conjugate, noise from residuals)."""
        phi = self._features(self.u)
        a = phi.T @ phi + self.RIDGE * np.eye(phi.shape[1])
        mean = np.linalg.solve(a, phi.T @ self.margins)
        resid = self.margins - phi @ mean
        noise = float(resid @ resid) / max(1, len(resid) - phi.shape[1])
        return mean, noise * np.linalg.inv(a)

    def ask(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        d = self.space.dim
        if len(self.margins) < self.initial:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                u = self.design.random(n)
        else:
            mean, cov = self.posterior()
            beta = self.rng.multivariate_normal(mean, cov, size=n, method="cholesky")
            u = np.clip(_minimize_additive(beta[:, 1:1 + d], beta[:, 1 + d:]) + 0.5
                        + self.JITTER * self.rng.standard_normal((n, d)), 0.0, 1.0)
        self.pending = u
        return self.space.from_unit(u), np.full(n, math.nan)

    def tell(self, x: np.ndarray, margins: np.ndarray) -> None:
        self.u = np.vstack([self.u, self.pending])
        self.margins = np.concatenate([self.margins, np.asarray(margins, dtype=float)])

    def describe(self) -> dict[str, Any]:
        if len(self.margins) < self.initial:
            return {"law": "scrambled Sobol' design (Thompson sampling's first points)"}
        return {"law": "Thompson sampling on an additive quadratic fit of the margin", "rollouts_fitted":
                int(len(self.margins))}


def _minimize_additive(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """argmin over t ∈ [−½, ½] of a·t + b·t², elementwise: an end, or the vertex of a convex term."""
    vertex = np.where(b > 0, np.clip(-a / (2 * np.where(b > 0, b, 1.0)), -0.5, 0.5), -0.5)
    candidates = np.stack([np.full_like(a, -0.5), np.full_like(a, 0.5), vertex])
    values = a * candidates + b * candidates**2
    return np.take_along_axis(candidates, values.argmin(axis=0)[None], axis=0)[0]


def cma_population(dim: int, budget: int) -> int:
    """CMA-ES's population: twice its default 4 + ⌊3 ln d⌋ (the margin is noisy: a larger
    population averages the noise), or a 40th of the budget if larger, at most 64."""
    return int(min(64, max(2 * (4 + int(3 * math.log(dim))), budget // 40)))


def make_sampler(method: str, space: SearchSpace, rng: np.random.Generator, population: int, budget: int
                 ) -> Sampler:
    if method == "thompson":
        return ThompsonSampler(space, rng, budget)
    if method == "random":
        return RandomSampler(space, rng)
    if method == "sobol":
        return SobolSampler(space, rng)
    if method == "cma":
        return CmaSampler(space, rng, population)
    return CrossEntropySampler(space, rng)


METHODS = FALSIFY_METHODS
