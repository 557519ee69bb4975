""":func:`shared.seeding.pcg64_words` compiled (numba): SeedSequence's hash mixing of a
few 32-bit words in some 1 us instead of 20-40 (the planner seeds a generator per cycle).
The same integers: ``tests/test_seeding.py``."""
from __future__ import annotations

import numpy as np
from numba import njit

_M = np.uint64(0xFFFFFFFF)
_S = np.uint64(16)


@njit(cache=True)
def _hash(v, h, mult):
    """One hashmix step: (the value mixed, the next hash constant)."""
    v = v ^ h
    h = (h * mult) & _M
    v = (v * h) & _M
    return v ^ (v >> _S), h


@njit(cache=True)
def _mix(x, y):
    r = (np.uint64(0xCA01F9DD) * x - np.uint64(0x4973F715) * y) & _M
    return r ^ (r >> _S)


@njit(cache=True)
def pcg64_words(words):
    """``SeedSequence(words).generate_state(4, np.uint64)`` for words (n,) uint64, each
    below 2^32."""
    mult_a = np.uint64(0x931E8875)
    h = np.uint64(0x43B0D7E5)
    n = words.shape[0]
    pool = np.zeros(4, np.uint64)
    for i in range(4):
        v = words[i] if i < n else np.uint64(0)
        pool[i], h = _hash(v, h, mult_a)
    for s in range(4):
        for d in range(4):
            if s != d:
                v, h = _hash(pool[s], h, mult_a)
                pool[d] = _mix(pool[d], v)
    for s in range(4, n):
        for d in range(4):
            v, h = _hash(words[s], h, mult_a)
            pool[d] = _mix(pool[d], v)
    hb = np.uint64(0x8B51F9DD)
    out = np.zeros(4, np.uint64)
    for i in range(8):
        v, hb = _hash(pool[i % 4], hb, np.uint64(0x58F38DED))
        if i % 2 == 0:
            out[i // 2] = v
        else:
            out[i // 2] |= v << np.uint64(32)
    return out
