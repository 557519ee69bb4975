"""The visibility graph's candidate edges compiled (numba), the bits of the numpy
expressions they replace (services/evaluation/shortest.py; IEEE products and
differences, element by element, no sums): a pair of nodes i < j is kept when the
segment between them supports both ends, i.e. each end's two polygon neighbours lie on
one side of the segment's line (cross products agree, within ``tol``)."""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _supports(dx, dy, px, py, ax, ay, bx, by, tol):
    """cross(d, a - p) * cross(d, b - p) >= tol, as shortest.py's numpy lines."""
    ux, uy = ax - px, ay - py
    wx, wy = bx - px, by - py
    return (dx * uy - dy * ux) * (dx * wy - dy * wx) >= tol


@njit(cache=True)
def tangent_pairs(P, A, B, tol):
    """(i, j) of the pairs i < j of nodes P (n, 2) (in np.triu_indices order) whose
    segment supports both ends (A, B: each node's previous and next polygon vertex)."""
    n = P.shape[0]
    cap = n * (n - 1) // 2
    I = np.empty(cap, np.int64)
    J = np.empty(cap, np.int64)
    m = 0
    for i in range(n):
        px, py = P[i, 0], P[i, 1]
        for j in range(i + 1, n):
            qx, qy = P[j, 0], P[j, 1]
            dx, dy = qx - px, qy - py
            if not _supports(dx, dy, px, py, A[i, 0], A[i, 1], B[i, 0], B[i, 1], tol):
                continue
            if not _supports(dx, dy, qx, qy, A[j, 0], A[j, 1], B[j, 0], B[j, 1], tol):
                continue
            I[m] = i
            J[m] = j
            m += 1
    return I[:m], J[:m]
