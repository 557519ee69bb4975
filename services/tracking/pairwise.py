"""numpy's summation order, compiled (numba): so that a compiled kernel's sums are the bits
numpy gives.

numpy adds a contiguous run (``np.add.reduce``, ``np.sum``) and each segment of
``np.add.reduceat`` with its pairwise summation (``pairwise_sum`` in numpy's
``loops_utils.h``): fewer than 8 terms in order from -0.0; up to 128 terms in 8
interleaved accumulators, combined as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)),
then the rest in order; longer runs split in two halves (the first a multiple of 8) and
summed recursively. ``np.add.reduceat`` starts each segment from its first element and
adds the pairwise sum of the others; ``np.sum`` adds the pairwise sum of all to 0.0. The
stride does not change the order (a segment along axis 0 of an (M, A) array is summed the
same way as a contiguous one). ``tests/tracking/test_pairwise.py`` checks both against
numpy, bit for bit.
"""
from __future__ import annotations

from numba import njit

BLOCK = 128   # numpy's PW_BLOCKSIZE


@njit(cache=True)
def pairwise_sum(a, s, n, stride):
    """numpy's pairwise sum of the ``n`` terms a[s], a[s + stride], ... (a 1-D array)."""
    if n < 8:
        res = -0.0
        for i in range(n):
            res += a[s + i * stride]
        return res
    if n <= BLOCK:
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
    n2 = n // 2
    n2 -= n2 % 8
    return pairwise_sum(a, s, n2, stride) + pairwise_sum(a, s + n2 * stride, n - n2, stride)


@njit(cache=True)
def segment_sum(a, s, n):
    """One segment of ``np.add.reduceat`` over a 1-D array: a[s] + the pairwise sum of
    a[s + 1 : s + n] (n >= 1)."""
    return a[s] + pairwise_sum(a, s + 1, n - 1, 1)


@njit(cache=True)
def array_sum(a, n):
    """``np.sum`` of the first ``n`` elements of a contiguous 1-D array."""
    return 0.0 + pairwise_sum(a, 0, n, 1)
