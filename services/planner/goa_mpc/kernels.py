"""Compiled kernels (numba) of goa-mpc's cost, bit for bit the numpy expressions of
``problem.Problem`` (the numpy version is kept as the reference in
tests/planner/goa_mpc_reference.py and checked against these by
tests/planner/test_goa_mpc_kernels.py).

- :func:`rollout`: the knots decoded from [-1, 1]^2K, interpolated to per-step controls,
  turned into world velocities (unicycle), the acceleration limit, the positions.
- :func:`score`: everything else of one evaluation: the clearance to the predicted movers
  (the kept (time, mover) pairs), to the walls (the static points' distances come from the
  KD-tree, outside) and the geofence, the goal fade, the hard constraint's deficit (with
  the command guard's rule and the blind sector), the route's value at the knots, the time
  to contact, smoothness and the terminal term.

Exactness: the same elementwise expressions in the same order (IEEE +, -, *, /, sqrt are
exact; ``math.hypot``, ``cos``, ``sin``, ``atan2``, ``exp`` call the same libm as numpy),
no fastmath, minima do not depend on order, and every sum (``np.sum`` / ``mean`` of a row)
is numpy's pairwise order (shared/npsum.py). Compiled once (``cache=True``); ``goanav
warm`` reaches them with the services' argument types.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import np_sum

PENALTY = 1e3            # problem.PENALTY
INF = math.inf


@njit(cache=True)
def rollout(U, K, J, uni, vmax, wmax, vmin, Mi, dt, theta, v0, accel, dv, p):
    """Encoded knots U (N, 2K) -> physical knots X (N, K, 2), positions Q and world
    velocities Vw (N, J, 2): ``Limits.decode`` then ``Limits.rollout``."""
    N = U.shape[0]
    X = np.empty((N, K, 2))
    Q = np.empty((N, J, 2))
    Vw = np.empty((N, J, 2))
    S = np.empty((J, 2))
    for n in range(N):
        for k in range(K):
            u0 = U[n, 2 * k]
            u1 = U[n, 2 * k + 1]
            if uni:
                X[n, k, 0] = vmin + (u0 + 1) * 0.5 * (vmax - vmin)
                X[n, k, 1] = u1 * wmax
            else:
                n2 = math.hypot(u0, u1)
                ninf = max(abs(u0), abs(u1))
                f = vmax * ninf / (n2 if n2 > 0 else 1.0)
                X[n, k, 0] = u0 * f
                X[n, k, 1] = u1 * f
        for j in range(J):                                   # einsum("jk,nkc->njc")
            for c in range(2):
                acc = 0.0
                for k in range(K):
                    acc += Mi[j, k] * X[n, k, c]
                S[j, c] = acc
        cs = 0.0
        for j in range(J):
            if uni:
                cs += S[j, 1]
                th = theta + cs * dt - 0.5 * S[j, 1] * dt
                Vw[n, j, 0] = S[j, 0] * math.cos(th)
                Vw[n, j, 1] = S[j, 0] * math.sin(th)
            else:
                Vw[n, j, 0] = S[j, 0]
                Vw[n, j, 1] = S[j, 1]
        if accel:                                            # trajectory.accel_clamp
            px, py = v0[0], v0[1]
            for j in range(J):
                dx = Vw[n, j, 0] - px
                dy = Vw[n, j, 1] - py
                nn = math.hypot(dx, dy)
                s = min(1.0, dv / (nn if nn > 0 else 1.0))
                px = px + dx * s
                py = py + dy * s
                Vw[n, j, 0] = px
                Vw[n, j, 1] = py
        cx = 0.0
        cy = 0.0
        for j in range(J):                                   # p + cumsum(Vw) dt
            cx += Vw[n, j, 0]
            cy += Vw[n, j, 1]
            Q[n, j, 0] = p[0] + cx * dt
            Q[n, j, 1] = p[1] + cy * dt
    return X, Q, Vw


@njit(cache=True)
def _phi(c, soft):
    """problem.phi: clip(1 - c / soft, 0, 1)^2."""
    x = min(max(1.0 - c / soft, 0.0), 1.0)
    return x * x


@njit(cache=True)
def _mover_sdf(qx, qy, j, pj, pc, ph, pr):
    """Prediction.sdf at sample j: the least rounded-box distance over the kept pairs of
    time j (rows pj[j]..pj[j+1] of the pair tables); +inf if none. A pair whose centre is
    farther than pc[q, 4] (squared; its circumradius plus R plus the farthest clearance
    the cost looks at, with room for rounding) is skipped: its distance, minus R, is past
    both the margin and the soft range, where every term of the cost reads the same."""
    best = INF
    for q in range(pj[j], pj[j + 1]):
        dx = qx - pc[q, 0]
        dy = qy - pc[q, 1]
        if dx * dx + dy * dy > pc[q, 4]:
            continue
        c, s = pc[q, 2], pc[q, 3]
        lx = abs(c * dx + s * dy) - ph[q, 0]
        ly = abs(c * dy - s * dx) - ph[q, 1]
        v = (math.hypot(max(lx, 0.0), max(ly, 0.0)) + min(max(lx, ly), 0.0)) - pr[q]
        if v < best:
            best = v
    return best


@njit(cache=True)
def _route_value(qx, qy, ctg, grid, goal):
    """Route.value of one point: the least ctg + distance over the 3 x 3 cells around it,
    the straight distance within a cell of the target. grid = (x0, y0, cell, nx, ny)."""
    x0, y0, cell = grid[0], grid[1], grid[2]
    nx, ny = int(grid[3]), int(grid[4])
    i = int(math.floor((qx - x0) / cell))
    jj = int(math.floor((qy - y0) / cell))
    v = INF
    for oi in range(-1, 2):
        I = min(max(i + oi, 0), nx - 1)
        for oj in range(-1, 2):
            Jc = min(max(jj + oj, 0), ny - 1)
            dx = qx - (x0 + (I + 0.5) * cell)
            dy = qy - (y0 + (Jc + 0.5) * cell)
            w = ctg[I * ny + Jc] + math.sqrt(dx * dx + dy * dy)
            if w < v:
                v = w
    dg = math.hypot(qx - goal[0], qy - goal[1])
    if dg <= cell:
        return min(v, dg)
    return v


@njit(cache=True)
def score(X, Q, Vw, dpts, dex, sc, w, gam, fence, has_fence, pj, pc, ph, pr, cone, has_cone,
          kn, route_kind, ctg, grid, rgoal, CT, mv, r_ttc, first, scale):
    """Scores f (N,) and violations (N,) of rolled-out candidates (``Problem.cost``).

    dpts (N, J): the static points' distances (KD-tree, k-sigma off) or +inf; dex (N,):
    the exact returns' distance of the first sample (or empty). sc: R, soft, margin,
    smargin, gfade, goal x, goal y, svw, floor, blind_tol, L, vcap, T, vmax, p x, p y,
    smooth_goal_fade (> 0: a knot change counts the goal fade g at its knot's sample).
    w: the weights (progress, ttc, clear, smooth, terminal). fence: xmin, xmax, ymin, ymax.
    pj (J+1,): the pair rows of each time; pc (P, 5): centre x, y, cos, sin, cut; ph (P, 2);
    pr (P,). cone: axis, half-angle. route_kind: 0 grid (ctg, grid), 1 straight to rgoal,
    2 none (0). CT, mv (M, 2), r_ttc (M,): the movers at the horizon's end."""
    N, J = Q.shape[0], Q.shape[1]
    K = X.shape[1]
    R, soft, margin, smargin, gfade = sc[0], sc[1], sc[2], sc[3], sc[4]
    gx, gy, svw, floor, blind_tol = sc[5], sc[6], sc[7], sc[8], sc[9]
    L, vcap, T, vmax, px, py = sc[10], sc[11], sc[12], sc[13], sc[14], sc[15]
    sfade = sc[16] > 0.0
    M = CT.shape[0]
    f = np.empty(N)
    viol = np.empty(N)
    dd = np.empty(J)            # deficit x gamma, one row
    cl = np.empty(J)            # g (phi(dm) + phi(dw)), one row
    vq = np.empty(K)
    sm = np.empty(2 * K)
    for n in range(N):
        clr_end = 0.0
        for j in range(J):
            qx, qy = Q[n, j, 0], Q[n, j, 1]
            dm = _mover_sdf(qx, qy, j, pj, pc, ph, pr) - R
            fd = INF
            if has_fence:
                fd = min(min(qx - fence[0], fence[1] - qx), min(qy - fence[2], fence[3] - qy))
            dw = min(dpts[n, j], fd) - R
            g = min(max(math.hypot(qx - gx, qy - gy) / gfade, 0.0), 1.0)
            de = max(margin * g - dm, 0.0) + svw * max(smargin * g - dw, 0.0)
            if j == 0 and dex.shape[0]:
                de += svw * max(floor - (dex[n] - R), 0.0)
            if has_cone:
                ddx, ddy = qx - px, qy - py
                nr = math.hypot(ddx, ddy)
                ang = abs((math.atan2(ddy, ddx) - cone[0] + math.pi) % (2.0 * math.pi) - math.pi)
                b = nr * math.sin(min(cone[1] - ang, 0.5 * math.pi)) if ang < cone[1] else 0.0
                de = de + max(b - blind_tol, 0.0)
            dd[j] = de * gam[j]
            cl[j] = g * (_phi(dm, soft) + _phi(dw, soft))
            if j == J - 1:
                clr_end = min(dm, dw)
        v = np_sum(dd, 0, J) / R
        viol[n] = v
        for k in range(K):
            qx, qy = Q[n, kn[k], 0], Q[n, kn[k], 1]
            if route_kind == 0:
                val = _route_value(qx, qy, ctg, grid, rgoal)
            elif route_kind == 1:
                val = math.hypot(qx - rgoal[0], qy - rgoal[1])
            else:
                val = 0.0
            vq[k] = min(val, vcap)
        prog = 0.5 * (vq[K - 1] + np_sum(vq, 0, K) / K) / L
        clear = np_sum(cl, 0, J) / J
        risk = 0.0
        if M:
            risk = -INF
            for m in range(M):
                ppx = Q[n, J - 1, 0] - CT[m, 0]
                ppy = Q[n, J - 1, 1] - CT[m, 1]
                wx = Vw[n, J - 1, 0] - mv[m, 0]
                wy = Vw[n, J - 1, 1] - mv[m, 1]
                a = wx * wx + wy * wy
                b = 2.0 * (ppx * wx + ppy * wy)
                c = (ppx * ppx + ppy * ppy) - r_ttc[m] * r_ttc[m]
                disc = b * b - 4.0 * a * c
                if c <= 0.0:
                    tau = 0.0
                elif disc >= 0.0 and b < 0.0 and a > 0.0:
                    tau = (-b - math.sqrt(max(disc, 0.0))) / (2.0 * a)
                else:
                    tau = INF
                e = math.exp(-tau / T)
                if e > risk:
                    risk = e
        for k in range(K):
            gk = 1.0
            if sfade:                # a change at the target (stopping there) counts g
                gk = min(max(math.hypot(Q[n, kn[k], 0] - gx, Q[n, kn[k], 1] - gy) / gfade, 0.0), 1.0)
            for c in range(2):
                prev = first[c] if k == 0 else X[n, k - 1, c]
                d = (X[n, k, c] - prev) / scale[c]
                sm[2 * k + c] = gk * (d * d)
        smooth = np_sum(sm, 0, 2 * K) / K
        speed_end = math.hypot(Vw[n, J - 1, 0], Vw[n, J - 1, 1]) / vmax
        term = speed_end * _phi(clr_end, soft)
        Jc = w[0] * prog + w[1] * risk + w[2] * clear + w[3] * smooth + w[4] * term
        f[n] = PENALTY * (1.0 + v) + Jc if v > 0.0 else Jc
    return f, viol
