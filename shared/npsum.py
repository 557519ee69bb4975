"""numpy's summation order, and its minimum / maximum / mod of two floats, compiled
(numba): so that a compiled kernel's sums and extremes are the bits numpy gives. One port, used by
the kernels of the tracker, the planners, the world and the laser.

numpy adds a contiguous run (``np.add.reduce``, ``np.sum``) and each segment of
``np.add.reduceat`` with its pairwise summation (``pairwise_sum`` in numpy's
``loops_utils.h``): fewer than 8 terms in order from -0.0; up to 128 terms in 8
interleaved accumulators, combined as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)),
then the rest in order; longer runs split in two halves (the first a multiple of 8) and
summed recursively. ``np.add.reduceat`` starts each segment from its first element and
adds the pairwise sum of the others; ``np.sum`` adds the pairwise sum of all to 0.0. The
stride does not change the order (a segment along axis 0 of an (M, A) array is summed the
same way as a contiguous one). ``np.sum`` of a longer row hands its loop chunks of at
most 8192 terms (the ufunc buffer size), each summed pairwise onto the running total
(:func:`np_sum`). ``tests/tracking/test_kernels.py`` and ``tests/planner/test_kernels.py``
check them against numpy, bit for bit.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

BLOCK = 128   # numpy's PW_BLOCKSIZE
BUFSIZE = 8192   # numpy's ufunc buffer size (np.getbufsize())


@njit(cache=True, error_model="numpy")
def fmax(a, b):
    """``np.maximum`` of two floats, NaN propagated; of two equal ones the first (numpy's
    array loop gives the second: it differs for 0.0 and -0.0 only)."""
    return a if (a >= b or a != a) else b


@njit(cache=True, error_model="numpy")
def fmin(a, b):
    """``np.minimum`` of two floats, NaN propagated; of two equal ones the first (numpy's
    array loop gives the second: it differs for 0.0 and -0.0 only)."""
    return a if (a <= b or a != a) else b


@njit(cache=True, error_model="numpy")
def fmod_np(a, b):
    """``np.mod`` of two floats (numpy's npy_remainder): fmod moved to the sign of b; NaN
    for b = 0."""
    if b == 0.0:
        return np.nan
    m = np.fmod(a, b)
    if m != 0.0:                                    # NaN too
        if (b < 0.0) != (m < 0.0):
            m += b
    else:
        m = math.copysign(0.0, b)
    return m


@njit(cache=True, error_model="numpy")
def _block(a, s, n, stride):
    """numpy's pairwise sum of at most ``BLOCK`` terms a[s], a[s + stride], ..."""
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[s + i * stride]
        return res
    r0 = a[s]
    r1 = a[s + stride]
    r2 = a[s + 2 * stride]
    r3 = a[s + 3 * stride]
    r4 = a[s + 4 * stride]
    r5 = a[s + 5 * stride]
    r6 = a[s + 6 * stride]
    r7 = a[s + 7 * stride]
    m = n - n % 8
    i = 8
    while i < m:
        b = s + i * stride
        r0 += a[b]
        r1 += a[b + stride]
        r2 += a[b + 2 * stride]
        r3 += a[b + 3 * stride]
        r4 += a[b + 4 * stride]
        r5 += a[b + 5 * stride]
        r6 += a[b + 6 * stride]
        r7 += a[b + 7 * stride]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[s + i * stride]
        i += 1
    return res


@njit(cache=True, error_model="numpy")
def _half(n):
    """Where numpy splits a run of n > BLOCK terms: n // 2 less its remainder modulo 8."""
    n2 = n // 2
    return n2 - n2 % 8


@njit(cache=True, error_model="numpy")
def pairwise_sum(a, s, n, stride):
    """numpy's pairwise sum of the ``n`` terms a[s], a[s + stride], ... (a 1-D array).
    Runs longer than ``BLOCK`` are split as numpy's recursion splits them, the halves
    summed depth first from an explicit stack (a recursive compiled function does not
    survive numba's cache)."""
    if n <= BLOCK:
        return _block(a, s, n, stride)
    fs = np.empty(64, np.int64)      # frame: first index, terms, left half's sum, phase
    fn = np.empty(64, np.int64)
    lv = np.empty(64)
    ph = np.zeros(64, np.int64)
    depth = 0
    fs[0], fn[0], ph[0] = s, n, 0
    while True:
        cs, cn = fs[depth], fn[depth]
        if cn > BLOCK:
            # descend into the left half
            depth += 1
            fs[depth], fn[depth], ph[depth] = cs, _half(cn), 0
            continue
        ret = _block(a, cs, cn, stride)
        depth -= 1
        while depth >= 0:
            if ph[depth] == 0:
                # the left half is done: keep its sum, descend into the right half
                lv[depth], ph[depth] = ret, 1
                n2 = _half(fn[depth])
                fs[depth + 1] = fs[depth] + n2 * stride
                fn[depth + 1], ph[depth + 1] = fn[depth] - n2, 0
                depth += 1
                break
            ret = lv[depth] + ret
            depth -= 1
        if depth < 0:
            return ret


@njit(cache=True, error_model="numpy")
def segment_sum(a, s, n):
    """One segment of ``np.add.reduceat`` over a 1-D array: a[s] + the pairwise sum of
    a[s + 1 : s + n] (n >= 1)."""
    return a[s] + pairwise_sum(a, s + 1, n - 1, 1)


@njit(cache=True, error_model="numpy")
def array_sum(a, n):
    """``np.sum`` of the first ``n`` elements of a contiguous 1-D array."""
    return 0.0 + pairwise_sum(a, 0, n, 1)


@njit(cache=True, error_model="numpy")
def np_sum(a, lo, n):
    """``np.sum`` of the contiguous a[lo:lo+n] (a row): numpy's reduction hands its loop
    chunks of at most ``BUFSIZE`` elements, each summed pairwise onto the running total,
    which starts at 0.0."""
    res = 0.0
    i = 0
    while i < n:
        k = min(BUFSIZE, n - i)
        res += pairwise_sum(a, lo + i, k, 1)
        i += k
    return res
