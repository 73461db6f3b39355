"""What a budget can show: the smallest p1 that any test of at most N rollouts separates from p0.

A sequential test that stops by N is a test on N Bernoulli observations (it may ignore
some), so by the Neyman–Pearson lemma its power at p1 > p0 is at most that of the most
powerful level-α test on N observations: approve when F ≤ k, and with probability γ when
F = k + 1, where k and γ make P(approve | p0) = α exactly (F is binomial and the
likelihood ratio is monotone in F, so one test is most powerful at every p1 > p0). Its
power rises with p1, so the smallest p1 it reaches ``power`` at is the limit of the
budget: no test with N rollouts, sequential, randomized or not, does better. The
deterministic fixed-N test (γ = 0) reaches it at a somewhat larger p1, in closed form:
P(F ≤ k | p1) = I_{p1}(N − k, k + 1) ≥ power  ⇔  p1 ≥ I⁻¹(power; N − k, k + 1).
"""

from __future__ import annotations

from dataclasses import dataclass

from scipy import special

from clearance.errors import InvalidInputError, expected
from clearance.stats._checks import check_count, check_open_unit
from clearance.stats.rules import MAX_HORIZON, success_run_length


@dataclass(frozen=True)
class Separation:
    """The limit of a budget at (p0, α, power).

    ``p1_any_test``: the smallest p1 any test of ≤ ``rollouts`` rollouts separates (None: none,
    at any p1 < 1). ``p1_fixed_n``: the same for "approve iff F ≤ ``max_failures``" (None when
    that test cannot approve at α). ``rollouts_to_approve``: the fewest rollouts that can
    approve at all at level α with no failure (the success run).
    """

    p0: float
    alpha: float
    power: float
    rollouts: int
    p1_any_test: float | None
    p1_fixed_n: float | None
    max_failures: int
    rollouts_to_approve: int


def separation(p0: float, alpha: float, power: float, rollouts: int) -> Separation:
    """The smallest p1 that a test with at most ``rollouts`` rollouts separates from p0.

    Args:
        p0: the capability a false approval is judged against.
        alpha: the largest P(approve | p0).
        power: the P(approve | p1) asked for.
        rollouts: the budget N.

    Returns:
        ``Separation``; its p1 fields are None when no p1 < 1 can be separated.

    Raises:
        InvalidInputError: a probability outside (0, 1) or a budget outside 1 … 100,000.

    >>> s = separation(0.95, 0.05, 0.8, 124)
    >>> s.max_failures, round(s.p1_fixed_n, 4) <= 0.99
    (2, True)
    """
    from scipy import optimize, stats  # here, not at import: they cost every CLI call ~0.6 s

    p0, alpha, power = (check_open_unit(k, v) for k, v in (("p0", p0), ("alpha", alpha), ("power", power)))
    n = check_count("rollouts", rollouts, minimum=1)
    if n > MAX_HORIZON:
        raise InvalidInputError(expected(f"rollouts ≤ {MAX_HORIZON}", n))
    k = int(stats.binom.ppf(alpha, n, 1.0 - p0))
    while k >= 0 and stats.binom.cdf(k, n, 1.0 - p0) > alpha:
        k -= 1  # the largest k with P(F ≤ k | p0) ≤ α
    size = float(stats.binom.cdf(k, n, 1.0 - p0)) if k >= 0 else 0.0
    gamma = (alpha - size) / float(stats.binom.pmf(k + 1, n, 1.0 - p0))

    def most_powerful(p1: float) -> float:
        at_k = float(stats.binom.cdf(k, n, 1.0 - p1)) if k >= 0 else 0.0
        return at_k + gamma * float(stats.binom.pmf(k + 1, n, 1.0 - p1))

    # As p1 → 1 the power tends to 1 (k ≥ 0) or γ (k = −1, F = 0 approved with probability γ).
    reachable = power < (1.0 if k >= 0 else min(gamma, 1.0))
    any_test = None
    if power <= alpha:  # a power the level itself gives: any p1 above p0
        any_test = p0
    elif reachable:
        any_test = float(optimize.brentq(lambda q: most_powerful(q) - power, p0, 1.0, xtol=1e-15))
    fixed = float(special.betaincinv(n - k, k + 1, power)) if k >= 0 else None
    return Separation(p0, alpha, power, n, any_test, fixed, k, success_run_length(p0, 1.0 - alpha))
