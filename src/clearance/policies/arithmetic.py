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

- A product ``x @ W`` is computed as an **error-free product** (the first step of the Ozaki
  scheme): each row of x and each column of W is rounded to ``b + 1`` significant bits on
  the grid of its own power-of-two scale, with ``2 (b + 1) + ceil(log2 k) ≤ 53`` for an
  inner size k (b = 21 for k ≤ 512, 22 for k ≤ 128, 24 for k ≤ 8). Every term and partial sum of the product
  is then an integer multiple of one unit below 2^53, so BLAS computes it *exactly* whatever
  its kernel, order or FMA use, and a row's result depends only on that row (so not on its
  batch either). The rounding is 2^-(b+1) of a row's or column's largest entry: the accuracy
  of float32, the precision SB3 computes the network in (a [400, 300] layer of random
  weights: 1.1e-6 of its largest output, float32 7.5e-7; [64, 64]: 3.6e-7 vs 2.1e-7). Two slices per side (the full Ozaki scheme) would reach ~1e-13, at
  twice the BLAS work: the [400, 300] arm of ``bench/throughput.py`` could not afford it.
- ``exp``, ``expm1`` and ``tanh`` are built from IEEE basic operations only (+, −, ×, ÷,
  rint, and exact power-of-two scaling), each correctly rounded in any SIMD width, in a
  fixed order (Cody–Waite reduction, then a Taylor polynomial by Horner's rule).

The element-wise steps (each row's grid and rounding, exp, tanh) run in one call each of a C
build of this very code (``_portable.c``, compiled without fused multiply-add or fast-math,
constants from here) where ``pip install`` found a compiler; without it numpy computes them,
with the same bits (``tests/policies/test_portable_kernel.py`` compares the two on every special
value), slower: ~30 small numpy calls a layer cost the [400, 300] arm of ``bench/throughput.py``
0.83× the random controller, one C call a step gives the plain BLAS pass's 0.92×.

``einsum-1`` is the arithmetic of campaigns recorded before it (no ``forward`` in their
controller record): kept so that ``clearance audit`` re-simulates them as they ran.
"""

from __future__ import annotations

import math
from decimal import Decimal, localcontext
from typing import Any

import numpy as np

PORTABLE = "portable-1"
LEGACY = "einsum-1"
FORWARDS = (PORTABLE, LEGACY)

#: 2^(j/64), j = 0 … 63, correctly rounded (decimal's power is): the same table everywhere.
_STEPS = 64
_SHIFT = 6
_HI = float.fromhex("0x1.62e42fef80000p-7")
with localcontext() as _ctx:
    _ctx.prec = 40
    _TABLE = np.array([float(Decimal(2) ** (Decimal(j) / _STEPS)) for j in range(_STEPS)])
    # x = (64 q + j) ln2/64 + r: Cody–Waite split of ln2/64 (the high part's low 19 bits are zero,
    # so n · _HI is exact for |n| < 2^19), |r| ≤ ln2/128.
    _INV = float(Decimal(_STEPS) / Decimal(2).ln())
    _LO = float(Decimal(2).ln() / _STEPS - Decimal(_HI))
#: 1/k! for k = 5 … 0: e^r for |r| ≤ ln2/128 to ~3e-17 relative.
_EXP = [1.0 / math.factorial(k) for k in range(5, -1, -1)]


def _kernel() -> Any:
    """The C build of this module's element-wise work (``_portable.c``: the same operations in
    the same order, so the same bits), configured with these constants; None where no compiler
    built it, and then numpy computes every step."""
    try:
        from clearance.policies import _portable  # type: ignore[attr-defined]
    except ImportError:
        return None
    _portable.set_constants(_TABLE, _INV, _HI, _LO, np.array(_EXP))
    return _portable


#: The C kernel or None (tests set it to None to compare the two, bit for bit).
KERNEL = _kernel()


def _elementwise(kernel_function: Any, x: np.ndarray) -> np.ndarray:
    """One of the kernel's element-wise functions of x into a new float64 array."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    out = np.empty_like(x)
    kernel_function(x, out)
    return out


def _horner(coefficients: list[float], r: np.ndarray) -> np.ndarray:
    p = np.multiply(r, coefficients[0])
    for c in coefficients[1:-1]:
        p += c
        p *= r
    p += coefficients[-1]
    return p


def exp(x: np.ndarray) -> np.ndarray:
    """e^x from basic operations only (bitwise the same in every SIMD width): x = n ln2/64 + r
    (Cody–Waite), e^r by its Taylor polynomial to degree 5, times the table's 2^(j/64) and 2^q
    exactly (``ldexp``; n = 64 q + j). x is clipped to [−708, 709], where e^x is a normal
    number: below, the result is e^−708 ≈ 3e−308 instead of a subnormal or 0."""
    if KERNEL is not None:
        return _elementwise(KERNEL.exp_into, x)
    x = np.maximum(np.asarray(x, dtype=np.float64), -708.0)  # two ufuncs: np.clip's wrapper costs more
    return _exp(np.minimum(x, 709.0, out=x))


def _exp(x: np.ndarray) -> np.ndarray:
    """``exp`` for x already in [−708, 709]."""
    n = np.multiply(x, _INV)
    np.rint(n, out=n)
    r = n * _HI
    np.subtract(x, r, out=r)
    r -= n * _LO
    p = _horner(_EXP, r)
    k = n.astype(np.int32)
    p *= _TABLE[k & (_STEPS - 1)]
    k >>= _SHIFT
    return np.ldexp(p, k, out=p)


def tanh(x: np.ndarray) -> np.ndarray:
    """tanh x = (1 − t) / (1 + t) with t = e^(−2 min(|x|, 20)), the sign restored (tanh 20 is 1
    in float64). Absolute error ≲ 3e-16 (relative to tanh x it grows as |x| → 0: 1e-13 at
    |x| = 1e-3), far inside float32's."""
    if KERNEL is not None:
        return _elementwise(KERNEL.tanh_into, x)
    x = np.asarray(x, dtype=np.float64)
    t = np.abs(x)
    np.minimum(t, 20.0, out=t)  # tanh 20 is 1 in float64
    t *= -2.0
    t = _exp(t)
    out = np.subtract(1.0, t)
    t += 1.0
    out /= t
    return np.copysign(out, x, out=out)


def sigmoid(x: np.ndarray) -> np.ndarray:
    out = exp(-np.asarray(x, dtype=np.float64))
    out += 1.0
    return np.reciprocal(out, out=out)


class Weights:
    """A layer's weights W (in, out) in float64, and W rounded column by column for the exact product."""

    def __init__(self, w_t: np.ndarray) -> None:
        self.w = np.ascontiguousarray(w_t, dtype=np.float64)
        k = max(1, self.w.shape[0])
        #: Significant bits (less one) of a row of x and of a column of W, each on its own
        #: power-of-two grid (round to nearest): every product summed over k terms is then an
        #: integer below 2^53 of one unit, 2·(bits + 1) + ceil(log2 k) ≤ 53.
        self.bits = (51 - math.ceil(math.log2(k))) // 2
        c = _grid(self.w, 0, self.bits)
        self.rounded = np.ascontiguousarray((self.w + c) - c)


def _grid(a: np.ndarray, axis: int, bits: int, nonnegative: bool = False) -> np.ndarray:
    """1.5·2^52·g for the grid g = 2^(e − bits) of ``a``'s power-of-two scale 2^e along ``axis``
    (``nonnegative``: ``a`` ≥ 0, a ReLU's output, so no ``abs`` is needed)."""
    _, e = np.frexp((a if nonnegative else np.abs(a)).max(axis=axis, keepdims=True))  # |a| < 2^e
    return np.ldexp(1.5, np.maximum(e, -960) + (52 - bits))  # (subnormal rows: keep it finite)


def matmul(x: np.ndarray, weights: Weights, forward: str = PORTABLE, nonnegative: bool = False,
           overwrite: bool = False) -> np.ndarray:
    """x (B, in) @ W (in, out), row by row the same in any batch, on any machine.

    Each row of x and each column of W is rounded to ``bits`` + 1 significant bits on its own
    power-of-two grid (21 + 1 for in ≤ 512: 2^-22 of the row's or column's largest entry,
    float32's accuracy, the precision SB3 runs the network in), then multiplied in one
    BLAS call in which every sum is exact, so its kernel, order and FMA use cannot change a bit.
    ``overwrite``: x is the caller's scratch (a hidden layer's output), rounded in place."""
    if forward == LEGACY:
        return np.einsum("bi,io->bo", x, weights.w)
    if KERNEL is not None:
        ours = overwrite and x.dtype == np.float64 and x.flags.c_contiguous
        q = x if ours else np.array(x, dtype=np.float64, order="C")
        KERNEL.round_rows(q, q.shape[0], q.shape[1], weights.bits)
        return q @ weights.rounded
    c = _grid(x, 1, weights.bits, nonnegative)
    q = np.add(x, c, out=x if overwrite else None)
    q -= c
    return q @ weights.rounded


def activation_tanh(forward: str) -> object:
    return np.tanh if forward == LEGACY else tanh
