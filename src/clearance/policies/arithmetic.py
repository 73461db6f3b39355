"""The forward pass's arithmetic: results that depend on neither the batch nor the machine.

Evidence must be bitwise reproducible on any x86-64 or ARM host (DESIGN, Trust), but two
things in a plain numpy forward pass are not:

- **matrix products**: BLAS picks its kernel (blocking, summation order, FMA or not) by the
  CPU and by the batch shape, and ``np.einsum`` reduces with SIMD accumulators whose count
  depends on the vector width;
- **transcendental functions**: numpy's float64 ``tanh`` and ``exp`` have SIMD
  implementations that differ in the last bit from the scalar ones (28 % of ``tanh``
  values between AVX2 and the x86-64 baseline) — and the action cast to float32 sometimes
  crosses a rounding boundary, so the rollouts diverge.

``portable-1`` (what every new campaign computes) removes both:

- A product ``x @ W`` is computed as a sum of **error-free products** (the Ozaki scheme): each
  row of x and each column of W is split into two slices of ``s`` significant bits on the
  grid of its own power-of-two scale, with ``2 s + ceil(log2 k) ≤ 53`` for an inner size k.
  Every entry of a slice product is then an integer multiple of one unit below 2^53, so BLAS
  computes it *exactly* whatever its kernel, order or FMA use; the three products that
  matter (hi·hi, hi·lo, lo·hi; lo·lo is below 2^-2s) are added in a fixed order. A row's
  result depends only on that row: exact, so independent of the batch too. The error is
  about 2^-2s of the row's and column's largest magnitudes (s = 22 for k ≤ 512: ~6e-14),
  far below float32's. One BLAS call does hi·hi and lo·hi together (the x slices stacked).
- ``exp``, ``expm1`` and ``tanh`` are built from IEEE basic operations only (+, −, ×, ÷,
  rint, and exact power-of-two scaling), each correctly rounded in any SIMD width, in a
  fixed order (Cody–Waite reduction, then a Taylor polynomial by Horner's rule).

``einsum-1`` is the arithmetic of campaigns recorded before it (no ``forward`` in their
controller record): kept so that ``clearance audit`` re-simulates them as they ran.
"""

from __future__ import annotations

import math

import numpy as np

PORTABLE = "portable-1"
LEGACY = "einsum-1"
FORWARDS = (PORTABLE, LEGACY)

# Cody–Waite split of ln 2: LN2_HI has its low 11 bits zero, so n * LN2_HI is exact for |n| < 2^11.
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
#: 1/k! for k = 13 … 0: exp(r) for |r| ≤ ln2/2 to below 1e-17 relative.
_EXP = [1.0 / math.factorial(k) for k in range(13, -1, -1)]
#: 1/k! for k = 14 … 2: expm1(r) = r + r²(1/2! + r/3! + …) for |r| ≤ ln2/2.
_EXPM1 = [1.0 / math.factorial(k) for k in range(14, 1, -1)]


def _horner(coefficients: list[float], r: np.ndarray) -> np.ndarray:
    p = np.multiply(r, coefficients[0])
    for c in coefficients[1:-1]:
        p += c
        p *= r
    p += coefficients[-1]
    return p


def exp(x: np.ndarray) -> np.ndarray:
    """e^x from basic operations only (bitwise the same in every SIMD width): x = n ln2 + r
    (Cody–Waite, |r| ≲ ln2/2), e^r by its Taylor polynomial to degree 13, times 2^n exactly."""
    x = np.clip(x, -746.0, 710.0, dtype=np.float64)
    n = np.multiply(x, _INV_LN2)
    np.rint(n, out=n)
    r = n * _LN2_HI
    np.subtract(x, r, out=r)
    r -= n * _LN2_LO
    with np.errstate(over="ignore"):  # e^710 is inf, as numpy's exp says
        return np.ldexp(_horner(_EXP, r), n.astype(np.int32), out=r)


def tanh(x: np.ndarray) -> np.ndarray:
    """tanh x = (1 − t) / (1 + t) with t = e^(−2|x|), the sign restored. Absolute error ≲ 2e-16
    (relative to tanh x it grows as |x| → 0: 1e-13 at |x| = 1e-3), far inside float32's."""
    x = np.asarray(x, dtype=np.float64)
    t = np.abs(x)
    t *= -2.0
    t = exp(t)
    out = np.subtract(1.0, t)
    t += 1.0
    out /= t
    return np.copysign(out, x, out=out)


def sigmoid(x: np.ndarray) -> np.ndarray:
    out = exp(-np.asarray(x, dtype=np.float64))
    out += 1.0
    return np.reciprocal(out, out=out)


class Weights:
    """A layer's weights W (in, out) in float64, with the column slices of the exact product."""

    def __init__(self, w_t: np.ndarray) -> None:
        self.w = np.ascontiguousarray(w_t, dtype=np.float64)
        k = max(1, self.w.shape[0])
        #: Bits per slice: two slices' product summed over k terms stays below 2^53.
        # Slices of bits + 1 significant bits (round to nearest): 2·(bits + 1) + log2 k ≤ 53.
        self.bits = (51 - math.ceil(math.log2(k))) // 2
        self.hi, self.lo = split(self.w, axis=0, bits=self.bits)


def split(a: np.ndarray, axis: int, bits: int) -> tuple[np.ndarray, np.ndarray]:
    """(hi, lo): ``a`` rounded to the grid g = 2^(e − bits) of its power-of-two scale 2^e along
    ``axis`` (per row for axis=1, per column for axis=0), and the rest rounded to g·2^−bits.
    Each rounding is the exact "add and subtract 1.5·2^52·g" (IEEE round to nearest), so every
    step is exact and ``hi``, ``lo`` hold at most ``bits`` + 1 significant bits on their grids."""
    m = np.max(np.abs(a), axis=axis, keepdims=True)
    _, e = np.frexp(m)  # |a| < 2^e along the axis
    e = np.maximum(e, -960)  # (a row of subnormals: keep the constants finite)
    c = np.ldexp(1.5, e + (52 - bits))
    hi = a + c
    hi -= c
    lo = a - hi  # exact: hi is a rounded to a grid no finer than a's own
    c2 = np.ldexp(1.5, e + (52 - 2 * bits))
    lo += c2
    lo -= c2
    return hi, lo


def matmul(x: np.ndarray, weights: Weights, forward: str = PORTABLE) -> np.ndarray:
    """x (B, in) @ W (in, out), row by row the same in any batch, on any machine."""
    if forward == LEGACY:
        return np.einsum("bi,io->bo", x, weights.w)
    hi, lo = split(x, axis=1, bits=weights.bits)
    n = len(x)
    both = np.concatenate([hi, lo]) @ weights.hi  # hi·Whi and lo·Whi, each exact
    return both[:n] + (hi @ weights.lo + both[n:])


def activation_tanh(forward: str) -> object:
    return np.tanh if forward == LEGACY else tanh
