"""Compiled (numba) set-up of a planning cycle, bit for bit the numpy code it replaces
(kept as tests/planner/setup_reference.py, which tests/planner/test_setup_kernels.py
compares with):

- :func:`from_table`: an ObstacleSet's arrays from the flat table of an ObstacleList
  (services/planner/obstacle_table.py): circles and boxes extrapolated to t0, the largest
  eigenvalues of their covariances, their speeds;
- :func:`surface`: the signed distances of one point to every circle and box
  (``ObstacleSet.near``'s culling);
- :func:`closing`: whether an obstacle faster than a speed, within a reach of the robot,
  closes in on it (``GOAPlanner._guarded`` / ``_pressed``);
- :func:`prepared`: a PreparedSet's arrays and rows at given times (``ObstacleSet.prepare``,
  ``prepare_cycle``): the obstacles' states (kernels.obstacle_state) laid out by column,
  still ones first when asked.

Imported on first use (``prepared.setup_kernels``). Exactness as in kernels.py: numpy's
elementwise expressions in the same order, no fastmath, ``np.minimum`` / ``np.maximum``
as numpy defines them (``fmin`` / ``fmax`` with the operands swapped: numpy's array loop
gives the second of two equal ones), no sums beyond two terms.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import fmax, fmin

from .kernels import obstacle_state


@njit(cache=True)
def _lam_max(a, b1, b2, d):
    """obstacle_set._lam_max of one row: np.maximum(0.5 (a + d) + sqrt((0.5 (a - d))^2
    + b^2), 0), b = 0.5 (b1 + b2)."""
    b = 0.5 * (b1 + b2)
    h = 0.5 * (a - d)
    return fmax(0.0, 0.5 * (a + d) + math.sqrt(h * h + b * b))


@njit(cache=True)
def from_table(A, lag, use_unconfirmed):
    """ObstacleSet.from_message's arrays from a track table A (n, 21) (obstacle_table):
    cc (C, 2), cr, cv, cvar (C, 2), bc (B, 2), bh, bt, bv, bvar, the speeds |v| of the
    circles (C,) and boxes (B,), and all of them packed (F of :func:`pack`). Rows of kind 1
    are circles, 2 boxes, others left out; unconfirmed rows only with ``use_unconfirmed``."""
    n = A.shape[0]
    C = B = 0
    for i in range(n):
        if use_unconfirmed or A[i, 17] != 0.0:
            if A[i, 0] == 1.0:
                C += 1
            elif A[i, 0] == 2.0:
                B += 1
    cc, cr, cv, cvar, sc = (np.empty((C, 2)), np.empty(C), np.empty((C, 2)),
                            np.empty((C, 2)), np.empty(C))
    bc, bh, bt, bv, bvar, sb = (np.empty((B, 2)), np.empty((B, 2)), np.empty(B),
                                np.empty((B, 2)), np.empty((B, 2)), np.empty(B))
    F = np.zeros((C + B, 11))
    ic = ib = 0
    for i in range(n):
        if not (use_unconfirmed or A[i, 17] != 0.0):
            continue
        vx, vy = A[i, 3], A[i, 4]
        vp = _lam_max(A[i, 9], A[i, 10], A[i, 11], A[i, 12])
        vv = _lam_max(A[i, 13], A[i, 14], A[i, 15], A[i, 16])
        if A[i, 0] == 1.0:
            cc[ic, 0] = A[i, 1] + vx * lag
            cc[ic, 1] = A[i, 2] + vy * lag
            cr[ic] = A[i, 5]
            cv[ic, 0], cv[ic, 1] = vx, vy
            cvar[ic, 0], cvar[ic, 1] = vp, vv
            sc[ic] = math.hypot(vx, vy)
            F[ic, 0], F[ic, 1], F[ic, 2], F[ic, 3] = cc[ic, 0], cc[ic, 1], vx, vy
            F[ic, 4], F[ic, 5], F[ic, 6], F[ic, 7] = cr[ic], vp, vv, sc[ic]
            ic += 1
        elif A[i, 0] == 2.0:
            bc[ib, 0] = A[i, 1] + vx * lag
            bc[ib, 1] = A[i, 2] + vy * lag
            bh[ib, 0] = 0.5 * A[i, 6]
            bh[ib, 1] = 0.5 * A[i, 7]
            bt[ib] = A[i, 8]
            bv[ib, 0], bv[ib, 1] = vx, vy
            bvar[ib, 0], bvar[ib, 1] = vp, vv
            sb[ib] = math.hypot(vx, vy)
            j = C + ib
            F[j, 0], F[j, 1], F[j, 2], F[j, 3] = bc[ib, 0], bc[ib, 1], vx, vy
            F[j, 5], F[j, 6], F[j, 7] = vp, vv, sb[ib]
            F[j, 8], F[j, 9], F[j, 10] = bh[ib, 0], bh[ib, 1], bt[ib]
            ib += 1
    return cc, cr, cv, cvar, bc, bh, bt, bv, bvar, sc, sb, F


@njit(cache=True)
def _box(x, y, cx, cy, cos, sin, hx, hy):
    """shared.geometry.box_sdf of one point and one box (cos, sin of its rotation)."""
    dx = x - cx
    dy = y - cy
    lx = abs(cos * dx + sin * dy) - hx
    ly = abs(-sin * dx + cos * dy) - hy
    return math.hypot(fmax(0.0, lx), fmax(0.0, ly)) + fmin(0.0, fmax(ly, lx))


@njit(cache=True)
def surface(p, cc, cr, bc, bh, bt):
    """Signed distances from point p (2,) to every circle (C,) and box (B,) (circle_sdf,
    box_sdf)."""
    dc = np.empty(cr.shape[0])
    for j in range(cr.shape[0]):
        dc[j] = math.hypot(p[0] - cc[j, 0], p[1] - cc[j, 1]) - cr[j]
    db = np.empty(bt.shape[0])
    for j in range(bt.shape[0]):
        db[j] = _box(p[0], p[1], bc[j, 0], bc[j, 1], math.cos(bt[j]), math.sin(bt[j]),
                     bh[j, 0], bh[j, 1])
    return dc, db


@njit(cache=True)
def closing(dc, db, reach, cc, bc, cv, bv, p, vr, vmin):
    """Some obstacle whose surface distance (dc (C,), db (B,)) is within ``reach``, with a
    speed above ``vmin``, closes in on the robot at p moving at vr: (x - p) . (v - vr) < 0
    (a sum of two terms: the same in any order, and its sign the same from 0.0 or not)."""
    for j in range(dc.shape[0] + db.shape[0]):
        if j < dc.shape[0]:
            if not dc[j] <= reach:
                continue
            x, v = cc[j], cv[j]
        else:
            if not db[j - dc.shape[0]] <= reach:
                continue
            x, v = bc[j - dc.shape[0]], bv[j - dc.shape[0]]
        if math.hypot(v[0], v[1]) > vmin:
            if (x[0] - p[0]) * (v[0] - vr[0]) + (x[1] - p[1]) * (v[1] - vr[1]) < 0.0:
                return True
    return False


@njit(cache=True)
def _state(F, S, t, ex):
    """kernels.obstacle_state of the packed arrays (:func:`pack`)."""
    nc = int(S[8])
    return obstacle_state(F[:, 0:2], F[:, 2:4], F[nc:, 8:10], F[nc:, 10], nc, F[:, 4],
                          F[:, 5:7], F[:, 7], t, ex, S[4:8], S[3] != 0.0, S[0], S[1], S[2],
                          S[9] != 0.0)


@njit(cache=True)
def prepared(F, S, t, ex, order, still, lead, nco):
    """A PreparedSet's arrays: the M obstacles packed in F (M, 11) and S (:func:`pack`) at
    times t (T,), laid out as len(t) - lead columns; slot s of a column holds obstacle
    order[s] (the first nco slots circles), at t[0] when still[s], else at t[k + lead] in
    column k. Returns cc (T C, 2), cr (T C,), bc (T B, 2), bh, bt, bi (T B,), cos, sin (T
    B,), the rows (7, T, n) with their circumradii and inradii (T, n) (PreparedSet._rows),
    whether all are finite, and the largest obstacle size r_max."""
    pos, r = _state(F, S, t, ex)
    nc = int(S[8])
    M, T = order.shape[0], t.shape[0] - lead
    B = M - nco
    cc, cr = np.empty((T * nco, 2)), np.empty(T * nco)
    bco, bho, bto, bi = np.empty((T * B, 2)), np.empty((T * B, 2)), np.empty(T * B), np.empty(T * B)
    cos, sin = np.empty(T * B), np.empty(T * B)
    par, r_out, r_in = np.empty((7, T, M)), np.empty((T, M)), np.empty((T, M))
    finite = True
    a_c = 0.0                                         # np.abs(cr).max(initial=0.0)
    a_b = 0.0                                         # np.abs(r_out of the boxes).max(...)
    for k in range(T):
        for s in range(M):
            j = order[s]
            row = 0 if still[s] else k + lead
            px, py, rr = pos[row, j, 0], pos[row, j, 1], r[row, j]
            par[0, k, s], par[1, k, s] = px, py
            finite = finite and math.isfinite(px) and math.isfinite(py) and math.isfinite(rr)
            if s < nco:
                i = k * nco + s
                cc[i, 0], cc[i, 1], cr[i] = px, py, rr
                par[2, k, s], par[3, k, s], par[4, k, s], par[5, k, s] = 1.0, 0.0, 0.0, 0.0
                par[6, k, s] = rr
                r_out[k, s] = r_in[k, s] = rr
                a_c = fmax(abs(rr), a_c)
            else:
                i = k * B + s - nco
                hx, hy, th = F[j, 8], F[j, 9], F[j, 10]
                co, si = math.cos(th), math.sin(th)
                bco[i, 0], bco[i, 1], bho[i, 0], bho[i, 1] = px, py, hx, hy
                bto[i], bi[i], cos[i], sin[i] = th, rr, co, si
                par[2, k, s], par[3, k, s], par[4, k, s], par[5, k, s] = co, si, hx, hy
                par[6, k, s] = rr
                ro = math.hypot(hx, hy) + rr
                r_out[k, s] = ro
                r_in[k, s] = fmin(hy, hx) + rr
                a_b = fmax(abs(ro), a_b)
                finite = finite and math.isfinite(hx) and math.isfinite(hy) and math.isfinite(th)
    r_max = a_b if a_b > a_c else a_c                 # Python's max(a_c, a_b)
    return cc, cr, bco, bho, bto, bi, cos, sin, par, r_out, r_in, finite, r_max


@njit(cache=True)
def prepared_cycle(F, S, t):
    """ObstacleSet.prepare_cycle's set: the obstacles that do not change with time (zero
    velocity and, with sigma > 0, no velocity variance) at time 0 before the others at
    times t (T,) in every column; one column at time 0 when none moves. Returns
    :func:`prepared`'s arrays, the numbers of still circles and boxes, whether some move."""
    M, nc = F.shape[0], int(S[8])
    fixed = np.empty(M, np.bool_)
    for j in range(M):
        fixed[j] = not (F[j, 2] != 0.0 or F[j, 3] != 0.0) and (F[j, 6] == 0.0 if S[0] > 0 else True)
    n_c = n_b = 0
    for j in range(M):
        if fixed[j]:
            if j < nc:
                n_c += 1
            else:
                n_b += 1
    if n_c + n_b == M:
        return prepared(F, S, np.zeros(1), np.zeros(1), np.arange(M), np.zeros(M, np.bool_),
                        0, nc) + (0, 0, False)
    order, still = np.empty(M, np.int64), np.empty(M, np.bool_)
    s = 0
    for lo, hi in ((0, nc), (nc, M)):
        for want in (True, False):
            for j in range(lo, hi):
                if fixed[j] == want:
                    order[s], still[s] = j, want
                    s += 1
    tt = np.empty(t.shape[0] + 1)
    tt[0] = 0.0
    tt[1:] = t
    return prepared(F, S, tt, np.zeros(tt.shape[0]), order, still, 1, nc) + (n_c, n_b, True)


def pack(cc, cr, cv, cvar, bc, bh, bt, bv, bvar, spd, fence, sigma, manoeuvre, cap, inflates):
    """An ObstacleSet's arrays as :func:`prepared` takes them: F (M, 11) per obstacle
    (circles first) x, y, vx, vy, base radius (a box: 0), position and velocity variance,
    speed, half extents and rotation (a circle: 0); S (10,) sigma, manoeuvre, cap, has a
    fence, the fence (xmin, ymin, xmax, ymax), the number of circles, inflates."""
    C, M = len(cr), len(cr) + len(bt)
    F = np.zeros((M, 11))
    F[:C, 0:2], F[C:, 0:2] = cc, bc
    F[:C, 2:4], F[C:, 2:4] = cv, bv
    F[:C, 4] = cr
    F[:C, 5:7], F[C:, 5:7] = cvar, bvar
    F[:, 7] = spd
    F[C:, 8:10], F[C:, 10] = bh, bt
    return F, scalars(C, fence, sigma, manoeuvre, cap, inflates)


def scalars(C, fence, sigma, manoeuvre, cap, inflates):
    """S of :func:`pack`."""
    S = np.zeros(10)
    S[0:3] = sigma, manoeuvre, cap
    if fence is not None:
        S[3], S[4:8] = 1.0, fence
    S[8], S[9] = C, float(inflates)
    return S
