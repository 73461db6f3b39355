"""The first uniform of many children of the seed tree at once, bit for bit numpy's own.

``np.random.default_rng(np.random.SeedSequence(master, spawn_key=(i, child))).random()`` costs
~15 µs per i in Python (a SeedSequence and a Generator built for one number). The calibration
domain's outcomes, the calibration study and the benches that repeat thousands of campaigns
draw millions of them, so here the same arithmetic runs on arrays: SeedSequence's entropy
mixing and ``generate_state`` (32-bit multiply-xorshift hashing), PCG64's seeding from four of
its words (two 128-bit LCG steps) and one XSL-RR output, with 128-bit products in 32-bit
limbs. ``tests/test_spawned.py`` pins it to numpy's objects over many seeds, indices and
children; a numpy whose seeding differs would fail there, not silently here.
"""

from __future__ import annotations

import numpy as np

__all__ = ["first_uniforms"]

_M32 = np.uint64(0xFFFFFFFF)
# SeedSequence's hashing constants (numpy.random.bit_generator).
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_MULT_L, _MIX_MULT_R = 0xCA01F9DD, 0x4973F715
_POOL = 4
# PCG64's 128-bit LCG multiplier (pcg64.h, PCG_DEFAULT_MULTIPLIER_128), as two 64-bit halves.
_PCG_MULT = (np.uint64(2549297995355413924), np.uint64(4865540595714422341))


def _words(value: int) -> list[int]:
    """A non-negative integer as SeedSequence reads it: little-endian 32-bit words, at least one."""
    words = []
    while True:
        words.append(value & 0xFFFFFFFF)
        value >>= 32
        if not value:
            return words


def _u32(x: int | np.ndarray, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(x, dtype=np.uint32), (n,)).copy()


def _pool(entropy: list[np.ndarray]) -> list[np.ndarray]:
    """SeedSequence.mix_entropy over words that are arrays (one element per spawn key)."""
    hash_const = np.uint32(_INIT_A)

    def hashmix(value: np.ndarray) -> np.ndarray:
        nonlocal hash_const
        value = value ^ hash_const
        hash_const = np.uint32((int(hash_const) * _MULT_A) & 0xFFFFFFFF)
        value = value * hash_const
        return value ^ (value >> np.uint32(16))

    def mix(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        result = np.subtract(x * np.uint32(_MIX_MULT_L), y * np.uint32(_MIX_MULT_R), dtype=np.uint32)
        return np.bitwise_xor(result, result >> np.uint32(16))

    n = entropy[0].size
    mixer = [hashmix(entropy[i] if i < len(entropy) else _u32(0, n)) for i in range(_POOL)]
    for src in range(_POOL):
        for dst in range(_POOL):
            if src != dst:
                mixer[dst] = mix(mixer[dst], hashmix(mixer[src]))
    for src in range(_POOL, len(entropy)):
        for dst in range(_POOL):
            mixer[dst] = mix(mixer[dst], hashmix(entropy[src]))
    return mixer


def _state64(pool: list[np.ndarray]) -> list[np.ndarray]:
    """SeedSequence.generate_state(4, np.uint64): eight hashed 32-bit words, paired little-endian."""
    hash_const = _INIT_B
    words = []
    for i in range(8):
        value = pool[i % _POOL] ^ np.uint32(hash_const)
        hash_const = (hash_const * _MULT_B) & 0xFFFFFFFF
        value = value * np.uint32(hash_const)
        words.append(value ^ (value >> np.uint32(16)))
    return [words[2 * k].astype(np.uint64) | (words[2 * k + 1].astype(np.uint64) << np.uint64(32)) for k in range(4)]


def _mulhi(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The high 64 bits of the 128-bit product of two uint64 arrays."""
    a0, a1, b0, b1 = a & _M32, a >> np.uint64(32), b & _M32, b >> np.uint64(32)
    p01, p10 = a0 * b1, a1 * b0
    mid = ((a0 * b0) >> np.uint64(32)) + (p01 & _M32) + (p10 & _M32)
    return a1 * b1 + (p01 >> np.uint64(32)) + (p10 >> np.uint64(32)) + (mid >> np.uint64(32))


def _step(hi: np.ndarray, lo: np.ndarray, inc_hi: np.ndarray, inc_lo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """state ← state · MULT + inc (mod 2¹²⁸)."""
    m_hi, m_lo = _PCG_MULT
    prod_lo = lo * m_lo
    prod_hi = hi * m_lo + lo * m_hi + _mulhi(lo, np.broadcast_to(m_lo, lo.shape))
    new_lo = prod_lo + inc_lo
    carry = (new_lo < prod_lo).astype(np.uint64)
    return prod_hi + inc_hi + carry, new_lo


def first_uniforms(master_seed: int | np.ndarray, indices: np.ndarray, child: int) -> np.ndarray:
    """``default_rng(SeedSequence(m, spawn_key=(i, child))).random()`` for each master seed m
    and index i, broadcast together (an array of master seeds: each below 2³²).

    >>> float(first_uniforms(7, np.array([3]), 2)[0]) == float(
    ...     np.random.default_rng(np.random.SeedSequence(7, spawn_key=(3, 2))).random())
    True
    """
    idx = np.asarray(indices, dtype=np.int64)
    seeds = np.asarray(master_seed, dtype=object if isinstance(master_seed, int) else np.int64)
    shape = np.broadcast_shapes(seeds.shape, idx.shape)
    many = seeds.ndim > 0
    if child < 0 or child >= 2**32 or (idx.size and (idx.min() < 0 or idx.max() >= 2**32)) \
            or (seeds.size and (seeds.min() < 0 or (many and seeds.max() >= 2**32))):
        # Outside the words this arithmetic assumes (never in a campaign's index range): numpy's own.
        pairs = np.broadcast_arrays(seeds, idx)
        return np.array([np.random.default_rng(np.random.SeedSequence(int(m), spawn_key=(int(i), child))).random()
                         for m, i in zip(pairs[0].ravel(), pairs[1].ravel())], dtype=float).reshape(shape)
    n = int(np.prod(shape))
    if n == 0:
        return np.zeros(shape)
    # The assembled entropy: the seed's words padded to the pool size (a spawn key is present),
    # then the spawn key's words (each index and the child fit in one).
    if many:
        seed_words = [np.broadcast_to(seeds, shape).ravel().astype(np.uint32)] + [_u32(0, n)] * (_POOL - 1)
    else:
        words = _words(int(master_seed))
        seed_words = [_u32(w, n) for w in words + [0] * max(0, _POOL - len(words))]
    entropy = seed_words + [np.broadcast_to(idx, shape).ravel().astype(np.uint32), _u32(child, n)]
    s_hi, s_lo, q_hi, q_lo = _state64(_pool(entropy))
    # PCG64 seeded with initstate (s_hi, s_lo) and initseq (q_hi, q_lo): inc = 2·initseq + 1,
    # state = 0 → step → + initstate → step; then one step and the XSL-RR output.
    inc_hi = (q_hi << np.uint64(1)) | (q_lo >> np.uint64(63))
    inc_lo = (q_lo << np.uint64(1)) | np.uint64(1)
    zero = np.zeros(n, dtype=np.uint64)
    hi, lo = _step(zero, zero, inc_hi, inc_lo)
    lo2 = lo + s_lo
    hi = hi + s_hi + (lo2 < lo).astype(np.uint64)
    hi, lo = _step(*_step(hi, lo2, inc_hi, inc_lo), inc_hi, inc_lo)
    xored, rot = hi ^ lo, hi >> np.uint64(58)
    out = (xored >> rot) | (xored << ((np.uint64(64) - rot) & np.uint64(63)))
    return ((out >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)).reshape(shape)
