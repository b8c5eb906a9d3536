"""Philox4x64-10, the counter-based generator of the random noise kinds, compiled.

Philox (Salmon, Moraes, Dror and Shaw, "Parallel random numbers: as easy as 1, 2, 3",
SC 2011) maps a 256-bit counter and a 128-bit key to 256 random bits; this is the
algorithm of numpy's ``numpy.random.Philox`` (Random123's philox4x64-10), written as a
numba kernel so that any block is computed directly from its counter, in one compiled
call for a whole cell's samples (and callable from other compiled kernels). It agrees
with numpy's bit for bit (tests/problems/test_noise.py): numpy's ``Philox(key=k,
counter=c)`` increments its counter before each block, so its first block is
``philox(c + 1, k)``.
"""

from __future__ import annotations

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)

# Philox4x64-10's multipliers and Weyl key increments (Random123; numpy's philox.h).
_U64 = np.uint64
_M0, _M1 = _U64(0xD2E7470EE14C6C93), _U64(0xCA5A826395121157)
_W0, _W1 = _U64(0x9E3779B97F4A7C15), _U64(0xBB67AE8584CAA73B)
_LOW, _32, _11, _12, _ONE = _U64(0xFFFFFFFF), _U64(32), _U64(11), _U64(12), _U64(1)
_TWO_53 = 2.0**-53  # a uniform double's spacing


@_jit
def _mulhilo(a, b):
    """(high, low) 64-bit words of the 128-bit product a b of two uint64."""
    a_lo, a_hi, b_lo, b_hi = a & _LOW, a >> _32, b & _LOW, b >> _32
    t = a_hi * b_lo + ((a_lo * b_lo) >> _32)
    w = (t & _LOW) + a_lo * b_hi
    return a_hi * b_hi + (t >> _32) + (w >> _32), a * b


@_jit
def philox(c0, c1, c2, c3, k0, k1, out):
    """Philox4x64-10 of the counter (c0, c1, c2, c3) under the key (k0, k1), all uint64,
    into out (4,) uint64: the block numpy's ``Philox(key=(k0, k1), counter=c)`` gives
    for the counter c + 1 (it increments before it draws)."""
    for r in range(10):
        if r:
            k0 += _W0
            k1 += _W1
        hi0, lo0 = _mulhilo(_M0, c0)
        hi1, lo1 = _mulhilo(_M1, c2)
        c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
    out[0], out[1], out[2], out[3] = c0, c1, c2, c3


@_jit
def uniform_rows(rows, size, k0, k1, open_interval, out):
    """out (K, size): component i of row rows[r] (int64, taken modulo 2^64) is word
    i mod 4 of the block at counter (row, i // 4, 0, 0) as a double in [0, 1), or in
    (0, 1) when ``open_interval`` (for the inverse normal CDF)."""
    block = np.empty(4, dtype=np.uint64)
    zero = _U64(0)
    for r in range(rows.size):
        row = _U64(rows[r])
        for j in range((size + 3) // 4):
            philox(row, _U64(j), zero, zero, k0, k1, block)
            for w in range(min(4, size - 4 * j)):
                if open_interval:  # (2 (x >> 12) + 1) 2^-53: exact, never 0 or 1
                    out[r, 4 * j + w] = float(((block[w] >> _12) << _ONE) | _ONE) * _TWO_53
                else:
                    out[r, 4 * j + w] = float(block[w] >> _11) * _TWO_53
