"""Compiled kernels (numba) of the planning cycle, bit for bit the numpy expressions
(GOA's update: services/planner/goa_kernels.py).

Imported lazily (prepared.kernels), so that a command that does not plan pays nothing;
compiled once (``cache=True``: machine code kept in ``__pycache__``), loaded when the
first GOA planner of a process is made (core.warm_kernels).

- :func:`sdf_rows`: signed distance from points of query columns to the nearest of their
  columns' obstacles, every obstacle written as a box row (``prepared.Pairs``): the
  expression of ``shared.geometry.box_sdf`` element by element, the minimum over rows;
  :func:`straight_below` whether some sample of the straight check comes nearer than a
  level.
- :func:`evaluate`: one swarm evaluation of the GOA planner (``core.GOAPlanner.objective``):
  the query points of the look-ahead, their distances, the geofence, the assessment of
  holding and continuing, and the tiers of eq. (12); :func:`cycle_rows` the cycle's culled
  rows, :func:`square_to_disc` the candidates' map.
- :func:`obstacle_state`: the obstacles at given times (``ObstacleSet._state``).

Exactness: the elementwise expressions are numpy's in the same order (IEEE +, -, *, /,
sqrt are exact; ``math.hypot``, ``math.cos``, ``math.sin`` call the same libm as numpy, and
with ``fast`` (``shared.libm.matches_libm()``) hypot is libm's inlined (shared/libm.py):
checked by tests/planner/test_kernels.py and test_prepared.py), no fastmath, and minima
do not depend on order (no sums here).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.libm import DBL_MAX, EPS54, LARGE, TINY as TINY_H, hypot
from shared.npsum import fmod_np

TIE = 1e-12                                   # relative tolerance of the sqrt form against hypot
TINY = float(np.sqrt(np.finfo(float).tiny))
PENALTY = 1e6                                 # core.PENALTY
SLACK = 1e-8                                  # prepared.SLACK: the culling bounds' rounding
EXACT_ALL = 6                                 # columns of up to this many rows: every exact distance


# --------------------------------------------------------------------------- distances
@njit(cache=True)
def _box_parts(x, y, par, r):
    """shared.geometry.box_sdf's terms of row r of par (7, R): the outside offsets along
    the box's axes (ox, oy >= 0) and the inside depth (<= 0)."""
    dx = x - par[0, r]
    dy = y - par[1, r]
    c, s = par[2, r], par[3, r]
    lx = abs(c * dx + s * dy) - par[4, r]
    ly = abs(-s * dx + c * dy) - par[5, r]
    ox = lx if lx > 0.0 else 0.0
    oy = ly if ly > 0.0 else 0.0
    m = lx if lx > ly else ly
    inside = m if m < 0.0 else 0.0
    return ox, oy, inside


@njit(cache=True)
def _box_exact(x, y, par, r, fast):
    """box_dist(...) - bi of row r of par: shared.geometry.box_sdf's expression."""
    ox, oy, inside = _box_parts(x, y, par, r)
    if ox == 0.0 or oy == 0.0:                        # hypot(x, 0) is |x| (C99 F.9.4.3)
        return ((ox + oy) + inside) - par[6, r]
    return (hypot(ox, oy, fast) + inside) - par[6, r]


@njit(cache=True)
def _box_approx(x, y, par, r):
    """:func:`_box_exact` with sqrt(x^2 + y^2) for hypot (within TIE of it)."""
    ox, oy, inside = _box_parts(x, y, par, r)
    return (math.sqrt(ox * ox + oy * oy) + inside) - par[6, r]


@njit(cache=True)
def _nearest(x, y, par, r0, n, r2, A, fast):
    """Signed distance of (x, y) to the nearest of rows r0 .. r0 + n - 1 (+inf: none):
    every row by the sqrt form, then exactly those within its tolerance of the least
    (A: scratch, >= n). The exact minimum: a row left out is farther than TIE allows."""
    if n == 0:
        return np.inf
    if n == 1:
        return _box_exact(x, y, par, r0, fast)
    m = np.inf
    for k in range(n):
        a = _box_approx(x, y, par, r0 + k)
        A[k] = a
        if a < m:
            m = a
    lim = m + (TIE * (abs(m) + r2) + TINY)
    best = np.inf
    for k in range(n):
        if A[k] <= lim:
            e = _box_exact(x, y, par, r0 + k, fast)
            if e < best:
                best = e
    return best


@njit(cache=True)
def sdf_rows(X, Y, start, count, copy, par, r2, out, fast=False):
    """out[q, i] = min over rows start[q] .. start[q] + count[q] - 1 of par (9, R) of the
    signed distance of point (X[q, i], Y[q, i]) (+inf: no row); copy[q] >= 0: the same
    points and rows as query column copy[q] < q (copied). Finite inputs. par: a box row
    (cx, cy, cos, sin, hx, hy, inflation) and its circumradius and inradius; r2: twice
    the largest obstacle size (the tolerance of the sqrt form, and the culling's scale).

    A column of several rows is culled again for the disc of its points (a swarm
    contracts): a row whose distance lower bound exceeds the column's least upper bound
    (prepared.PreparedSet.pairs) cannot be the nearest of any of them."""
    Q, P = X.shape
    cmax = max(count.max() if Q else 0, 1)
    A = np.empty(cmax)
    sub = np.empty((7, cmax))
    Dk = np.empty(cmax)
    for q in range(Q):
        if copy[q] >= 0:
            e = copy[q]
            for i in range(P):
                out[q, i] = out[e, i]
            continue
        n, r0 = count[q], start[q]
        rows, s0, m = par, r0, n
        if n > 1 and P >= 4:
            x0, x1, y0, y1 = X[q, 0], X[q, 0], Y[q, 0], Y[q, 0]
            for i in range(1, P):
                x0, x1 = min(x0, X[q, i]), max(x1, X[q, i])
                y0, y1 = min(y0, Y[q, i]), max(y1, Y[q, i])
            cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            rho = 0.5 * hypot(x1 - x0, y1 - y0, fast)
            thr = np.inf
            for k in range(n):
                Dk[k] = hypot(cx - par[0, r0 + k], cy - par[1, r0 + k], fast)
                thr = min(thr, (Dk[k] + rho) - par[8, r0 + k])
            thr = thr + SLACK * (max(abs(cx), abs(cy)) + rho + 0.5 * r2 + abs(thr))
            if math.isfinite(thr):
                m = 0
                for k in range(n):
                    if not ((Dk[k] - rho) - par[7, r0 + k] > thr):
                        for j in range(7):
                            sub[j, m] = par[j, r0 + k]
                        m += 1
                rows, s0 = sub, 0
        if m == 0:
            for i in range(P):
                out[q, i] = np.inf
        elif fast and m <= EXACT_ALL:
            _exact_all(X, Y, q, P, rows, s0, m, r2, A, out)
        else:
            for i in range(P):
                out[q, i] = _nearest(X[q, i], Y[q, i], rows, s0, m, r2, A, fast)
    return out


@njit(cache=True, error_model="numpy")
def _exact_all(X, Y, q, P, rows, s0, m, r2, A, out):
    """out[q, i] = _nearest(...) of every point of column q, by the exact distance to each
    of the m rows (the least, the first of equal ones, in row order: what _nearest's
    candidates give, a row it leaves out being farther), with libm's hypot inline and
    without branches (:func:`_exact_bf`): the first row's distances written, each later
    row's kept where strictly less (a select), the row's parameters read once, so that
    LLVM makes each row's loop over the points one of vectors; a point where some
    distance leaves hypot's main range takes _nearest itself."""
    x, y, o = X[q], Y[q], out[q]
    odd = False
    for k in range(m):
        r = s0 + k
        cx, cy, c, s = rows[0, r], rows[1, r], rows[2, r], rows[3, r]
        hx, hy, bi = rows[4, r], rows[5, r], rows[6, r]
        if k == 0:
            for i in range(P):
                e, b = _exact_bf(x[i], y[i], cx, cy, c, s, hx, hy, bi)
                odd |= b
                o[i] = e
        else:
            for i in range(P):
                e, b = _exact_bf(x[i], y[i], cx, cy, c, s, hx, hy, bi)
                odd |= b
                cur = o[i]
                o[i] = e if e < cur else cur
    if odd:
        for i in range(P):
            bad = False
            for k in range(m):
                r = s0 + k
                bad |= _exact_bf(x[i], y[i], rows[0, r], rows[1, r], rows[2, r], rows[3, r],
                                 rows[4, r], rows[5, r], rows[6, r])[1]
            if bad:
                o[i] = _nearest(x[i], y[i], rows, s0, m, r2, A, True)


@njit(cache=True, error_model="numpy")
def _exact_bf(x, y, cx, cy, c, s, hx, hy, bi):
    """(_box_exact of the box row (cx, cy, c, s, hx, hy, bi) with libm's hypot, whether
    hypot's argument is outside its main range: then the value is not to be used), in
    selects only: :func:`_box_parts`' terms, glibc's hypot of the offsets
    (shared.libm.hypot_fast; one of them 0 gives the other, as _box_exact). numpy's error
    model: the division, taken only where h > 0, has no zero check (a branch, which kept
    LLVM from vectorising the callers' loops); the range test in bitwise operators for the
    same reason (ax > DBL_MAX implies ax > LARGE; NaN kept)."""
    dx = x - cx
    dy = y - cy
    lx = abs(c * dx + s * dy) - hx
    ly = abs(-s * dx + c * dy) - hy
    ox = lx if lx > 0.0 else 0.0
    oy = ly if ly > 0.0 else 0.0
    mm = lx if lx > ly else ly
    inside = mm if mm < 0.0 else 0.0
    ax = ox if ox > oy else oy
    ay = oy if ox > oy else ox
    small = ax * EPS54 >= ay
    h = math.sqrt(ax * ax + ay * ay)
    cc = not (ay + ay < h)
    d = h - ay if cc else h - ax
    t1 = ((d + d) - ax) * ax if cc else (d + d) * (ax - (ay + ay))
    t2 = (d - ((ax - ay) + (ax - ay))) * d if cc else (4.0 * d - ay) * ay + d * d
    hv = ax + ay if small else h - (t1 + t2) / (h + h)
    odd = (ax > LARGE) | (ax != ax) | ((ay < TINY_H) & (ay > 0.0))
    return (hv + inside) - bi, odd


@njit(cache=True)
def cycle_rows(par, r_out, r_in, cols, ctr, rho, same, still_c, still_b, nc, cull, r_max,
               slack):
    """A cycle's rows for :func:`sdf_rows` (prepared.PreparedSet.pairs, compiled): per
    query column q (column cols[q] of par (7, T, n), r_out / r_in (T, n)) the obstacles
    that may be nearest to some point of the disc (ctr[q], rho[q]) (all when not
    ``cull``); a column with the same points (equal ``same``) and the same obstacles
    (still ones: obstacles 0 .. still_c - 1 and nc .. nc + still_b - 1) as an earlier
    one copies it. Returns (start, count, copy, rows (9, R): params, r_out, r_in; 2 r_max)."""
    Q, n = cols.shape[0], par.shape[2]
    keep = np.ones((Q, n), np.bool_)
    count = np.zeros(Q, np.int64)
    for q in range(Q):
        t = cols[q]
        if cull and n >= 2:
            thr = np.inf
            for j in range(n):
                D = math.hypot(ctr[q, 0] - par[0, t, j], ctr[q, 1] - par[1, t, j])
                hi = (D + rho[q]) - r_in[t, j]
                thr = min(thr, hi)
            size = max(abs(ctr[q, 0]), abs(ctr[q, 1])) + rho[q] + r_max + abs(thr)
            thr = thr + slack * size
            if math.isfinite(thr):
                for j in range(n):
                    D = math.hypot(ctr[q, 0] - par[0, t, j], ctr[q, 1] - par[1, t, j])
                    keep[q, j] = not ((D - rho[q]) - r_out[t, j] > thr)
        for j in range(n):
            count[q] += keep[q, j]
    copy = np.full(Q, -1, np.int64)
    for q in range(Q):
        for e in range(q):
            if copy[e] >= 0 or same[e] != same[q] or count[e] != count[q]:
                continue
            ok = True
            for j in range(n):
                if keep[q, j] != keep[e, j]:
                    ok = False
                    break
                if keep[q, j] and cols[q] != cols[e]:
                    is_still = j < still_c if j < nc else j - nc < still_b
                    if not is_still:
                        ok = False
                        break
            if ok:
                copy[q] = e
                break
    start = np.zeros(Q, np.int64)
    R = 0
    for q in range(Q):
        start[q] = R
        if copy[q] < 0:
            R += count[q]
    rows = np.empty((9, R))
    for q in range(Q):
        if copy[q] >= 0:
            start[q] = start[copy[q]]
            continue
        r = start[q]
        t = cols[q]
        for j in range(n):
            if keep[q, j]:
                for k in range(7):
                    rows[k, r] = par[k, t, j]
                rows[7, r], rows[8, r] = r_out[t, j], r_in[t, j]
                r += 1
    return start, count, copy, rows, 2.0 * r_max


@njit(cache=True)
def straight_below(pts, tau, edges, H, nb, par, n, r2, level, fast=False):
    """The straight check's question (core.GOAPlanner.straight_clear): does some sample
    pts[i] (m, 2), where the robot is at tau[i] s, come nearer than ``level`` to an
    obstacle of each time bin it falls in (bin k: edges[k] <= tau <= edges[k + 1], bin 0
    from 0, bin nb: tau > H; column k of rows par (7, (nb + 1) n)); nb 0: one column,
    every sample. Exact distances (:func:`_nearest`), stops at the first."""
    A = np.empty(max(n, 1))
    for i in range(pts.shape[0]):
        x, y, t = pts[i, 0], pts[i, 1], tau[i]
        if nb == 0:
            if _nearest(x, y, par, 0, n, r2, A, fast) < level:
                return True
            continue
        for k in range(nb + 1):
            if k == nb:
                inside = t > H
            elif k == 0:
                inside = t <= edges[1]
            else:
                inside = t >= edges[k] and t <= edges[k + 1]
            if inside and _nearest(x, y, par, k * n, n, r2, A, fast) < level:
                return True
    return False


# --------------------------------------------------------------------------- obstacles
@njit(cache=True)
def obstacle_state(x, v, bh, bt, nc, base, var, spd, t, ex, fence, has_fence, sigma,
                   manoeuvre, cap, inflates):
    """obstacle_set.ObstacleSet._state compiled: the M = C + B obstacles (circles first;
    centres x (M, 2), velocities v, the boxes' half extents bh (B, 2) and rotations bt
    (B,), base radii (M,), variances var (M, 2), speeds spd (M,)) at times t (T,): centres
    (T, M, 2) x + v t reflected off the fence (xmin, ymin, xmax, ymax) when known, and
    radii (T, M): base + the inflation sigma sqrt(var_pos + t^2 var_vel) + manoeuvre |v| t
    (capped) + ex (T,) |v|."""
    M, T = x.shape[0], t.shape[0]
    half = np.empty((M, 2))
    for j in range(M):
        if j < nc:
            half[j, 0] = half[j, 1] = base[j]
        else:
            c, s = abs(math.cos(bt[j - nc])), abs(math.sin(bt[j - nc]))
            hx, hy = bh[j - nc, 0], bh[j - nc, 1]
            half[j, 0] = c * hx + s * hy                  # axis-aligned half extents
            half[j, 1] = s * hx + c * hy
    pos = np.empty((T, M, 2))
    for j in range(M):
        for a in range(2):
            xa, va = x[j, a], v[j, a]
            if not has_fence:
                for k in range(T):
                    pos[k, j, a] = xa + t[k] * va
                continue
            lo = fence[a] + half[j, a]
            L = (fence[2 + a] - half[j, a]) - lo
            ok = L > 0.0 and va != 0.0                    # room to move, moving
            Ls = L if ok else 1.0
            hi = lo + (L if L > 0.0 or L != L else 0.0)   # np.maximum: NaN stays
            x0 = xa if xa > lo or xa != xa else lo        # np.clip(x, lo, hi)
            x0 = x0 if x0 < hi or x0 != x0 else hi
            for k in range(T):
                u = x0 + t[k] * va
                if ok:
                    m = fmod_np(u - lo, 2.0 * Ls)             # a triangle wave on the lane
                    u = lo + (2.0 * Ls - m if m > Ls else m)
                pos[k, j, a] = u
    r = np.empty((T, M))
    for k in range(T):
        for j in range(M):
            infl = 0.0
            if inflates:
                sd = math.sqrt(var[j, 0] + (t[k] * t[k]) * var[j, 1])
                g = sigma * sd + (manoeuvre * t[k]) * spd[j]
                infl = g if g < cap or g != g else cap
            r[k, j] = (base[j] + infl) + ex[k] * spd[j]
    return pos, r


# --------------------------------------------------------------------------- eq. (12)
@njit(cache=True)
def evaluate(C, p, goal, Kh, K, cont, start, count, copy, par, r2, fence, fence_cont,
             fence_check, fence_here, R, sm, eps_step, lam1, lg, lambda1, lambda2, arrive,
             has_arrive, flee, m_obj, box_region, step, fast=False):
    """GOAPlanner.objective of next positions C (N, 2), compiled; returns (f, clr_step,
    clr_all, survive, clr_obj) (N,) each. Query columns: 0 the mid-step point, 1 .. Kh C
    held, then (``cont``) p + k (C - p), k = 1 .. K; rows of each as in :func:`sdf_rows`.
    fence (xmin, xmax, ymin, ymax); arrive (x, y, tolerance)."""
    N = C.shape[0]
    Q = 1 + Kh + (K if cont else 0)
    X = np.empty((Q, N))
    Y = np.empty((Q, N))
    for i in range(N):
        cx, cy = C[i, 0], C[i, 1]
        X[0, i] = 0.5 * (p[0] + cx)
        Y[0, i] = 0.5 * (p[1] + cy)
        for k in range(Kh):
            X[1 + k, i] = cx
            Y[1 + k, i] = cy
        if cont:
            sx, sy = cx - p[0], cy - p[1]
            for k in range(K):
                X[1 + Kh + k, i] = (k + 1.0) * sx + p[0]
                Y[1 + Kh + k, i] = (k + 1.0) * sy + p[1]
    d = np.empty((Q, N))
    sdf_rows(X, Y, start, count, copy, par, r2, d, fast)
    xmin, xmax, ymin, ymax = fence[0], fence[1], fence[2], fence[3]
    if fence_cont:
        for k in range(1 + Kh, Q):
            for i in range(N):
                x, y = X[k, i], Y[k, i]
                a = min(x - xmin, xmax - x)
                b = min(y - ymin, ymax - y)
                g = min(a, b)
                if g < d[k, i]:
                    d[k, i] = g
    f = np.empty(N)
    clr_step = np.empty(N)
    clr_all = np.empty(N)
    survive = np.empty(N, np.int64)
    clr_obj = np.empty(N)
    lo_all = np.inf
    for i in range(N):
        mid = d[0, i] - R
        s_h = K
        h_min = np.inf
        for k in range(Kh):                                   # held: C at dt .. Kh dt
            v = d[1 + k, i] - R
            if v < 0.0 and s_h == K:
                s_h = 0 if Kh == 1 else k
            if v < h_min:
                h_min = v
        use_c = False
        if cont:
            s_c = K
            c_min = np.inf
            for k in range(K):
                v = d[1 + Kh + k, i] - R
                if v < 0.0 and s_c == K:
                    s_c = k
                if v < c_min:
                    c_min = v
            use_c = s_c > s_h or (s_c == s_h and c_min > h_min)
        if use_c:
            row, n_seq, s, smin = 1 + Kh, K, s_c, c_min
        else:
            row, n_seq, s, smin = 1, Kh, s_h, h_min
        first = d[row, i] - R
        mo = min(m_obj, K if cont else Kh, n_seq)
        o = np.inf
        for k in range(mo):
            v = d[row + k, i] - R
            if v < o:
                o = v
        clr_obj[i] = min(mid, o)
        clr_step[i] = min(mid, first)
        clr_all[i] = min(mid, smin)
        survive[i] = s
        if clr_all[i] < lo_all:
            lo_all = clr_all[i]
    margin = max(sm, eps_step)
    Rd = max(R, 1e-9)
    for i in range(N):
        co = clr_obj[i] if clr_obj[i] > 0.0 else clr_step[i]
        dg = hypot(C[i, 0] - goal[0], C[i, 1] - goal[1], fast)
        g = lam1 / (co if co > eps_step else eps_step) + lg * dg
        if has_arrive:
            if hypot(C[i, 0] - arrive[0], C[i, 1] - arrive[1], fast) <= 0.95 * arrive[2]:
                g = lambda2 * dg
        fi = g
        if not lo_all >= sm:
            ca, cs = clr_all[i], clr_step[i]
            intr = _clip01((sm - cs) / margin)
            if flee:
                g_bad = lambda1 / (cs if cs > eps_step else eps_step) - lambda2 * ca
            else:
                g_bad = g
            if not ca >= sm:
                fi = PENALTY * (1.0 + _clip01((sm - ca) / margin)) + g_bad
            if survive[i] < K:
                depth = _clip01(-ca / Rd)
                fi = PENALTY * (((3.0 + 2.0 * (K - survive[i])) + depth) + intr) + g_bad
        bad = clr_step[i] < 0.0
        if fence_check:
            x, y = C[i, 0], C[i, 1]
            b = min(min(x - xmin, xmax - x), min(y - ymin, ymax - y)) - R
            if b < min(0.0, fence_here):
                bad = True
        if box_region:
            if hypot(C[i, 0] - p[0], C[i, 1] - p[1], fast) > step * (1.0 + 1e-9):
                bad = True
        f[i] = np.inf if bad else fi
    return f, clr_step, clr_all, survive, clr_obj


@njit(cache=True)
def _clip01(x):
    """np.clip(x, 0.0, 1.0) of a finite x."""
    v = x if x > 0.0 else 0.0
    return v if v < 1.0 else 1.0


@njit(cache=True)
def max_step(C, p):
    """max_i |C_i - p| (0 for none; NaN or inf when some C_i is not finite): whether a
    swarm lies in the step disc."""
    m = 0.0
    for i in range(C.shape[0]):
        v = math.sqrt((C[i, 0] - p[0]) ** 2 + (C[i, 1] - p[1]) ** 2)
        m = v if v > m or v != v else m
    return m


@njit(cache=True)
def square_to_disc(U, p, step):
    """p + step * core.square_to_disc(U): GOA coordinates (N, 2) -> next positions."""
    N = U.shape[0]
    out = np.empty((N, 2))
    for i in range(N):
        u, v = U[i, 0], U[i, 1]
        n2 = math.hypot(u, v)
        au, av = abs(u), abs(v)
        ninf = au if au > av or au != au else av
        scale = ninf / n2 if n2 > 0.0 else 0.0
        out[i, 0] = p[0] + step * (u * scale)
        out[i, 1] = p[1] + step * (v * scale)
    return out


