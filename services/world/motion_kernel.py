"""The world's motion models, compiled (numba): ``MotionSet.positions`` in one pass, bit for
bit the numpy expressions it replaces (kept as ``MotionSet.positions_numpy``).

Imported on the first evaluation (``import services.world.motion`` loads no numba).

Exactness: each elementwise expression is numpy's in the same order (no fastmath);
``np.mod`` is numpy's ``npy_remainder`` (``np.fmod``, then the divisor added when the signs
differ, a zero remainder taking the divisor's sign; ``fmod`` is exact); ``np.clip`` as
numpy's clip loop; ``math.cos`` / ``math.sin`` call the libm numpy 1.26 calls for float64
here (tests/world/test_motion_kernel.py checks the bits).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import fmod_np


@njit(cache=True)
def _clip(x, lo, hi):
    """np.clip(x, lo, hi) of floats."""
    if x != x:
        return x
    x = x if x > lo else lo
    return x if x < hi else hi


@njit(cache=True)
def _along(verts, cum, nseg, k, s):
    """``motion._along`` of polyline k at arc length s: (x, y, ux, uy)."""
    M = verts.shape[1]
    seg = 0
    for i in range(1, M):                           # segments fully passed
        if cum[k, i] <= s:
            seg += 1
    top = nseg[k] - 1 if nseg[k] - 1 > 0 else 0
    seg = min(max(seg, 0), top)
    nxt = min(seg + 1, M - 1)
    ax, ay = verts[k, seg, 0], verts[k, seg, 1]
    bx, by = verts[k, nxt, 0], verts[k, nxt, 1]
    c0, c1 = cum[k, seg], cum[k, nxt]
    span = c1 - c0 if (math.isfinite(c1) and c1 - c0 > 0) else 1.0
    frac = _clip((s - c0) / span, 0.0, 1.0)
    return (ax + frac * (bx - ax), ay + frac * (by - ay), (bx - ax) / span, (by - ay) / span)


@njit(cache=True)
def positions(t, p0, cv_i, cv_u0, cv_v, cv_lo, cv_len, orb_i, orb_c, orb_r, orb_w, orb_phi,
              pat_i, pat_speed, pat_len, pat_back, pat_verts, pat_cum, pat_nseg,
              tr_i, tr_first, tr_last, tr_xy, tr_t, tr_nseg):
    """Positions and velocities (T, N, 2) at times t (T,) of ``MotionSet``'s bodies."""
    T, N = t.shape[0], p0.shape[0]
    pos = np.empty((T, N, 2))
    vel = np.zeros((T, N, 2))
    for j in range(T):
        tj = t[j]
        for i in range(N):
            pos[j, i, 0] = p0[i, 0]
            pos[j, i, 1] = p0[i, 1]
        for k in range(cv_i.shape[0]):              # constant velocity, folded
            i = cv_i[k]
            for d in range(2):
                L = cv_len[k, d]
                safe = L if L > 0 else 1.0
                u = cv_u0[k, d] + cv_v[k, d] * tj
                period = 2.0 * safe
                m = fmod_np(u, period)
                back = m > safe
                q = period - m if back else m
                pos[j, i, d] = cv_lo[k, d] + (q if L > 0 else 0.0)
                vel[j, i, d] = (-1.0 if back else 1.0) * cv_v[k, d]
        for k in range(orb_i.shape[0]):             # orbit
            i = orb_i[k]
            a = orb_phi[k] + orb_w[k] * tj
            cs, sn = math.cos(a), math.sin(a)
            pos[j, i, 0] = orb_c[k, 0] + orb_r[k] * cs
            pos[j, i, 1] = orb_c[k, 1] + orb_r[k] * sn
            rw = orb_r[k] * orb_w[k]
            vel[j, i, 0] = rw * -sn
            vel[j, i, 1] = rw * cs
        for k in range(pat_i.shape[0]):             # patrol
            i = pat_i[k]
            L = pat_len[k]
            s_raw = pat_speed[k] * tj
            sign = 1.0
            if pat_back[k]:
                period = 2.0 * L
                m = fmod_np(s_raw, period)
                if m > L:
                    s, sign = period - m, -1.0
                else:
                    s = m
            else:
                s = fmod_np(s_raw, L)
            x, y, ux, uy = _along(pat_verts, pat_cum, pat_nseg, k, s)
            pos[j, i, 0], pos[j, i, 1] = x, y
            sp = sign * pat_speed[k]
            vel[j, i, 0], vel[j, i, 1] = sp * ux, sp * uy
        for k in range(tr_i.shape[0]):              # trajectory
            i = tr_i[k]
            tc = _clip(tj, tr_first[k], tr_last[k])
            x, y, ux, uy = _along(tr_xy, tr_t, tr_nseg, k, tc)
            pos[j, i, 0], pos[j, i, 1] = x, y
            if tj >= tr_first[k] and tj < tr_last[k]:
                vel[j, i, 0], vel[j, i, 1] = ux, uy
    return pos, vel
