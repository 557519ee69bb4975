"""GOA's update compiled (numba), bit for bit numpy's (services/planner/goa.py calls it).

:func:`goa_update` is one synchronous position update of eq. (7) with the social force of
eq. (3): the distances, their normalisation, the weights s(d^) / (d + eps) on the upper
triangle of the symmetric N x N matrix (its exponentials vectorised in libm's bits:
shared/libm.py), mirrored, and the sums over j, in numpy's order:
a contiguous row sum is numpy's pairwise sum (``shared.npsum.np_sum``), einsum's contraction over D
its two-lane SSE2 loop (:func:`_dot_sse2`), its contraction over agents a sequential sum.
The numpy formulation is tests/planner/goa_reference.py; tests/planner/test_kernels.py
compares them with np.array_equal. Imported lazily (goa._kernels), compiled once
(``cache=True``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import BLOCK, np_sum

from shared.libm import exp_into

EPS = float(np.finfo(float).eps)              # goa.EPS: MATLAB's eps in the unit vector


# --------------------------------------------------------------------------- sums
@njit(cache=True)
def _dot_sse2(u, v, n):
    """sum_k u[k] v[k] as einsum's contiguous loop does it (numpy 1.26, SSE2 baseline:
    two lanes, blocks of 8 taken last pair first, the lanes added at the end)."""
    a0 = 0.0
    a1 = 0.0
    k = 0
    while n - k >= 8:
        for q in (6, 4, 2, 0):
            a0 = u[k + q] * v[k + q] + a0
            a1 = u[k + q + 1] * v[k + q + 1] + a1
        k += 8
    while n - k >= 2:
        a0 = u[k] * v[k] + a0
        a1 = u[k + 1] * v[k + 1] + a1
        k += 2
    if k < n:
        a0 = u[k] * v[k] + a0
    return 0.0 + (a0 + a1)


# --------------------------------------------------------------------------- GOA
@njit(cache=True, error_model="numpy")
def _scale(d, n, norm):
    """(scale, dmin) of goa.normalise_distances for the distances d of the upper triangle
    (row by row, the diagonal included): np.max over all of them and np.min over those
    off the diagonal, NaN winning (``minmax``: 1 + 3 (d - dmin) / (dmax - dmin))."""
    dmax = -np.inf
    dmin = np.inf
    if norm == 0:
        return 0.0, dmin
    nan = False
    for k in range(n * (n + 1) // 2):                   # no branch: LLVM vectorises it
        v = d[k]
        nan |= v != v
        dmax = v if v > dmax else dmax
    if nan:
        dmax = np.nan
    if norm == 2:
        nan = False
        q = 0
        for i in range(n):
            for k in range(q + 1, q + n - i):
                v = d[k]
                nan |= v != v
                dmin = v if v < dmin else dmin
            q += n - i
        if nan:
            dmin = np.nan
    if n < 2:
        dmin = 0.0
    if norm == 1:
        return (3.0 / dmax if dmax > 0.0 else 0.0), dmin
    span = dmax - dmin
    return (3.0 / span if span > 0.0 else 0.0), dmin


@njit(cache=True, error_model="numpy")
def _weights(d, n, norm, f, l, fast, a, e, w):
    """w = s(d^) / (d + eps) of the upper triangle's distances d (m = N (N + 1) / 2, row
    by row; w the same layout), as goa.py normalises them: norm 0 ``mod2``, 1 ``max``, 2
    ``minmax``; s of eq. (3) as goa.social_force, f e^(-r/l) - e^(-r), both exponentials
    of one array (a, e: 2 m scratch) by libm.exp_into (libm's bits; ``fast``:
    libm.matches_libm)."""
    m = n * (n + 1) // 2
    scale, dmin = _scale(d, n, norm)
    for k in range(m):
        x = d[k]
        if norm == 0:
            r = 2.0 + (x - 2.0 * np.floor(x * 0.5))
        elif norm == 1:
            r = 1.0 + x * scale
        else:
            t = x - dmin
            r = 1.0 + (t if t > 0.0 or t != t else 0.0) * scale
        nr = -r
        a[k] = nr / l
        a[m + k] = nr
    exp_into(a, e, 2 * m, fast)
    for k in range(m):
        w[k] = (f * e[k] - e[m + k]) / (d[k] + EPS)
    return w


@njit(cache=True, error_model="numpy")
def _row_sums(w, n, x0, x1, S, k0, W, row0, row1):
    """S[i, k0 + a] = np.sum over j of w_ij (x_a[j] - x_a[i]), a = 0, 1 (numpy's pairwise
    order), w_ij of the upper triangle w (row by row; w_ji = w_ij), through the full
    matrix W (N, N): rows of up to 128 terms summed in numpy's eight lanes as the
    products are made (:func:`_lanes`), longer ones by ``np_sum``."""
    q = 0
    for i in range(n):
        for j in range(i, n):
            v = w[q + j - i]
            W[i, j] = v
            W[j, i] = v
        q += n - i
    for i in range(n):
        y0, y1 = x0[i], x1[i]
        if n <= BLOCK:
            S[i, k0], S[i, k0 + 1] = _lanes(W, i, x0, x1, y0, y1, n)
            continue
        for j in range(n):
            v = W[i, j]
            row0[j] = v * (x0[j] - y0)
            row1[j] = v * (x1[j] - y1)
        S[i, k0] = np_sum(row0, 0, n)
        S[i, k0 + 1] = np_sum(row1, 0, n)


@njit(cache=True, error_model="numpy")
def _lanes(W, i, x0, x1, y0, y1, n):
    """np.sum of the rows W[i, j] (x0[j] - y0) and W[i, j] (x1[j] - y1), n <= 128 terms:
    numpy's pairwise sum (shared.npsum: fewer than 8 in order from -0.0, else 8 lanes
    combined ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)), then the rest in order),
    added to 0.0 as np.sum does."""
    if n < 8:
        s0 = -0.0
        s1 = -0.0
        for j in range(n):
            v = W[i, j]
            s0 += v * (x0[j] - y0)
            s1 += v * (x1[j] - y1)
        return 0.0 + s0, 0.0 + s1
    a = np.empty(8)
    b = np.empty(8)
    for k in range(8):
        v = W[i, k]
        a[k] = v * (x0[k] - y0)
        b[k] = v * (x1[k] - y1)
    m = n - n % 8
    for j0 in range(8, m, 8):
        for k in range(8):                             # eight lanes: LLVM's vectors
            v = W[i, j0 + k]
            a[k] += v * (x0[j0 + k] - y0)
            b[k] += v * (x1[j0 + k] - y1)
    s0 = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
    s1 = ((b[0] + b[1]) + (b[2] + b[3])) + ((b[4] + b[5]) + (b[6] + b[7]))
    for j in range(m, n):
        v = W[i, j]
        s0 += v * (x0[j] - y0)
        s1 += v * (x1[j] - y1)
    return 0.0 + s0, 0.0 + s1


@njit(cache=True, error_model="numpy")
def goa_update(X, T, c, lb, ub, pairs, norm, f, l, fast):
    """goa.goa_update: one synchronous position update (eq. 7) then clamping; pairs:
    per pair of dimensions (D even), else one D-dimensional distance; ``fast``:
    libm.matches_libm()."""
    n, D = X.shape
    m = n * (n + 1) // 2
    S = np.zeros((n, D))
    d = np.empty(m)                                    # the upper triangle, row by row
    a = np.empty(2 * m)
    e = np.empty(2 * m)
    w = np.empty(m)
    cols = np.empty((D, n))                            # X's columns, contiguous
    for i in range(n):
        for k in range(D):
            cols[k, i] = X[i, k]
    if pairs or D == 2:                                # goa.py: D = 2 is one pair
        row0 = np.empty(n)
        row1 = np.empty(n)
        W = np.empty((n, n))
        for k in range(0, D, 2):
            x0, x1 = cols[k], cols[k + 1]
            q = 0
            for i in range(n):
                a0, a1 = x0[i], x1[i]
                for j in range(i, n):
                    dx = x0[j] - a0
                    dy = x1[j] - a1
                    d[q + j - i] = math.sqrt(dx * dx + dy * dy)
                q += n - i
            _weights(d, n, norm, f, l, fast, a, e, w)
            _row_sums(w, n, x0, x1, S, k, W, row0, row1)
    else:
        u = np.empty(D)
        q = 0
        for i in range(n):
            for j in range(i, n):
                for k in range(D):
                    u[k] = X[j, k] - X[i, k]
                d[q + j - i] = math.sqrt(_dot_sse2(u, u, D))
            q += n - i
        _weights(d, n, norm, f, l, fast, a, e, w)
        W = np.empty((n, n))                           # the full symmetric matrix
        q = 0
        for i in range(n):
            for j in range(i, n):
                W[i, j] = W[j, i] = w[q + j - i]
            q += n - i
        if D == 1:                                     # einsum: one contiguous loop over j
            wa = np.empty(n)
            wb = np.empty(n)
            for i in range(n):
                for j in range(n):
                    wa[j] = W[i, j]
                    wb[j] = X[j, 0] - X[i, 0]
                S[i, 0] = _dot_sse2(wa, wb, n)
        else:                                          # einsum: in order over j
            for i in range(n):
                for j in range(n):
                    wij = W[i, j]
                    for k in range(D):
                        S[i, k] += wij * (X[j, k] - X[i, k])
    out = np.empty((n, D))
    for k in range(D):
        ch = c * ((ub[k] - lb[k]) / 2.0)
        for i in range(n):
            x = c * (ch * S[i, k]) + T[k]
            if x == x:                                 # np.clip: NaN stays
                x = x if x > lb[k] else lb[k]
                x = x if x < ub[k] else ub[k]
            out[i, k] = x
    return out
