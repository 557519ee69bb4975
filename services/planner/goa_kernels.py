"""GOA's update compiled (numba), bit for bit numpy's (services/planner/goa.py calls it).

:func:`goa_update` is one synchronous position update of eq. (7) with the social force of
eq. (3): the distances, their normalisation, the weights s(d^) / (d + eps) on the upper
triangle of the symmetric N x N matrix, mirrored, and the sums over j, in numpy's order:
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

from shared.npsum import np_sum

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
@njit(cache=True)
def _force(r, f, l):
    """s(r) of eq. (3), as goa.social_force: f e^(-r/l) - e^(-r)."""
    nr = -r
    return f * math.exp(nr / l) - math.exp(nr)


@njit(cache=True)
def _nanmax(a, b):
    """np.max's rule: NaN wins."""
    if a != a or b != b:
        return np.nan
    return a if a > b else b


@njit(cache=True)
def _nanmin(a, b):
    """np.min's rule: NaN wins."""
    if a != a or b != b:
        return np.nan
    return a if a < b else b


@njit(cache=True)
def _weights(d, norm, f, l, w):
    """w = s(d^) / (d + eps) (N, N) of symmetric distances d (N, N), as goa.py
    normalises them: norm 0 ``mod2``, 1 ``max``, 2 ``minmax``."""
    n = d.shape[0]
    dmax = -np.inf
    dmin = np.inf
    if norm != 0:
        for i in range(n):
            for j in range(i, n):
                dmax = _nanmax(dmax, d[i, j])
                if norm == 2 and j > i:
                    dmin = _nanmin(dmin, d[i, j])
    if n < 2:
        dmin = 0.0
    if norm == 1:
        scale = 3.0 / dmax if dmax > 0.0 else 0.0
    elif norm == 2:
        span = dmax - dmin
        scale = 3.0 / span if span > 0.0 else 0.0
    else:
        scale = 0.0
    for i in range(n):
        for j in range(i, n):
            x = d[i, j]
            if norm == 0:
                r = 2.0 + (x - 2.0 * np.floor(x * 0.5))
            elif norm == 1:
                r = 1.0 + x * scale
            else:
                t = x - dmin
                r = 1.0 + (t if t > 0.0 or t != t else 0.0) * scale
            v = _force(r, f, l) / (x + EPS)
            w[i, j] = v
            w[j, i] = v
    return w


@njit(cache=True)
def goa_update(X, T, c, lb, ub, pairs, norm, f, l):
    """goa.goa_update: one synchronous position update (eq. 7) then clamping; pairs:
    per pair of dimensions (D even), else one D-dimensional distance."""
    n, D = X.shape
    S = np.zeros((n, D))
    d = np.empty((n, n))
    w = np.empty((n, n))
    if pairs or D == 2:                                # goa.py: D = 2 is one pair
        row = np.empty(n)
        for k in range(0, D, 2):
            for i in range(n):
                for j in range(i, n):
                    dx = X[j, k] - X[i, k]
                    dy = X[j, k + 1] - X[i, k + 1]
                    v = math.sqrt(dx * dx + dy * dy)
                    d[i, j] = v
                    d[j, i] = v
            _weights(d, norm, f, l, w)
            for i in range(n):
                for kk in (k, k + 1):
                    for j in range(n):
                        row[j] = w[i, j] * (X[j, kk] - X[i, kk])
                    S[i, kk] = np_sum(row, 0, n)
    else:
        u = np.empty(D)
        for i in range(n):
            for j in range(i, n):
                for k in range(D):
                    u[k] = X[j, k] - X[i, k]
                v = math.sqrt(_dot_sse2(u, u, D))
                d[i, j] = v
                d[j, i] = v
        _weights(d, norm, f, l, w)
        if D == 1:                                     # einsum: one contiguous loop over j
            a = np.empty(n)
            b = np.empty(n)
            for i in range(n):
                for j in range(n):
                    a[j] = w[i, j]
                    b[j] = X[j, 0] - X[i, 0]
                S[i, 0] = _dot_sse2(a, b, n)
        else:                                          # einsum: in order over j
            for i in range(n):
                for j in range(n):
                    wij = w[i, j]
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
