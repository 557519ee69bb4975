"""Motion models, vectorised: positions and velocities of N bodies as closed-form
functions of time (no integration, so no drift and any time can be evaluated).

Lengths in the scenario's unit, times in s, angles in rad, velocities in length unit/s.

* static: p(t) = p0.
* constant_velocity: a straight line reflected off the bounds (the body's axis-aligned
  half extents included): each coordinate is a triangle wave,
  u = (p0 - lo) + v t, m = u mod 2L, p = lo + (m if m <= L else 2L - m), L = hi - lo.
* orbit: p(t) = c + R (cos(phi0 + w t), sin(phi0 + w t)); v = R w (-sin, cos).
* patrol: arc length s = speed t along the polyline (loop: s mod perimeter;
  back_and_forth: a triangle wave of period 2 L over the open polyline of length L).
* trajectory: linear interpolation of [t, x, y] samples, the first point held before its
  time and the last after (velocity 0 there).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from shared.scenario import (BoundsSpec, ConstantVelocityMotion, OrbitMotion, PatrolMotion,
                             TrajectoryMotion)


def fold(u: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangle wave: (position in [0, L], direction sign +1/-1) of a point that moved
    ``u`` from 0 on a segment [0, L] reflecting at both ends (L > 0)."""
    period = 2.0 * length
    m = np.mod(u, period)                                 # m = u mod 2L
    back = m > length
    return np.where(back, period - m, m), np.where(back, -1.0, 1.0)


def _polyline_tables(polys: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Padded vertices (K, M, 2), cumulative lengths (K, M) (+inf padding) and the
    number of segments (K,) of K polylines."""
    m = max(len(p) for p in polys)
    verts = np.zeros((len(polys), m, 2))
    cum = np.full((len(polys), m), np.inf)
    nseg = np.zeros(len(polys), int)
    for i, p in enumerate(polys):
        verts[i, :len(p)] = p
        verts[i, len(p):] = p[-1]
        cum[i, :len(p)] = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
        nseg[i] = len(p) - 1
    return verts, cum, nseg


def _along(verts: np.ndarray, cum: np.ndarray, nseg: np.ndarray,
           s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (T, K, 2) at arc length / time ``s`` (T, K) along K polylines, and the unit
    direction (T, K, 2) (or the per-unit-of-s slope) of the segment each is on."""
    seg = (cum[None, :, 1:] <= s[..., None]).sum(-1)                  # segments fully passed
    seg = np.clip(seg, 0, np.maximum(nseg[None, :] - 1, 0))
    nxt = np.minimum(seg + 1, verts.shape[1] - 1)                     # single point: a = b
    k = np.arange(verts.shape[0])[None, :]
    a, b = verts[k, seg], verts[k, nxt]                               # (T, K, 2)
    c0, c1 = cum[k, seg], cum[k, nxt]
    span = np.where(np.isfinite(c1) & (c1 - c0 > 0), c1 - c0, 1.0)
    frac = np.clip((s - c0) / span, 0.0, 1.0)
    return a + frac[..., None] * (b - a), (b - a) / span[..., None]


class MotionSet:
    """N bodies with resolved motions. ``half`` (N, 2): axis-aligned half extents, used
    by the bounce of constant-velocity bodies on ``bounds``."""

    def __init__(self, motions: Sequence[object], starts: np.ndarray, half: np.ndarray,
                 bounds: BoundsSpec):
        starts = np.asarray(starts, float).reshape(-1, 2)
        half = np.asarray(half, float).reshape(-1, 2)
        self.n = len(motions)
        self.p0 = starts
        self._args: tuple | None = None          # the kernel's arrays, made on first use
        kinds = [getattr(m, "kind") for m in motions]
        idx = {k: np.array([i for i, kk in enumerate(kinds) if kk == k], int)
               for k in ("static", "constant_velocity", "orbit", "patrol", "trajectory")}
        self.idx = idx
        self.moving = np.array([k != "static" for k in kinds], bool)
        for m in motions:
            if not getattr(m, "resolved", True):
                raise ValueError(f"motion {m!r} still has random fields: resolve the scenario first")
        lo_b = np.array([bounds.xmin, bounds.ymin])
        hi_b = np.array([bounds.xmax, bounds.ymax])
        # constant velocity
        i = idx["constant_velocity"]
        cv: list[ConstantVelocityMotion] = [motions[j] for j in i]  # type: ignore[misc]
        self.cv_v = np.array([[m.vx, m.vy] for m in cv], float).reshape(-1, 2)
        self.cv_lo = lo_b + half[i]
        self.cv_len = np.maximum(hi_b - half[i] - self.cv_lo, 0.0)
        self.cv_u0 = starts[i] - self.cv_lo
        # orbit
        i = idx["orbit"]
        ob: list[OrbitMotion] = [motions[j] for j in i]  # type: ignore[misc]
        self.orb_c = np.array([m.centre for m in ob], float).reshape(-1, 2)
        self.orb_r = np.array([m.radius for m in ob], float)
        self.orb_w = np.array([m.omega for m in ob], float)
        self.orb_phi = np.radians(np.array([m.phase_deg for m in ob], float))
        # patrol
        i = idx["patrol"]
        pm: list[PatrolMotion] = [motions[j] for j in i]  # type: ignore[misc]
        polys = []
        for m in pm:
            w = np.asarray(m.waypoints, float)
            polys.append(np.vstack([w, w[:1]]) if m.mode == "loop" else w)
        if polys:
            self.pat_verts, self.pat_cum, self.pat_nseg = _polyline_tables(polys)
            self.pat_len = self.pat_cum[np.arange(len(polys)), self.pat_nseg]
        else:                                                # none: empty tables
            self.pat_verts, self.pat_cum = np.zeros((0, 1, 2)), np.zeros((0, 1))
            self.pat_nseg, self.pat_len = np.zeros(0, int), np.zeros(0)
        self.pat_speed = np.array([m.speed for m in pm], float)
        self.pat_back = np.array([m.mode == "back_and_forth" for m in pm], bool)
        # trajectory
        i = idx["trajectory"]
        tm: list[TrajectoryMotion] = [motions[j] for j in i]  # type: ignore[misc]
        if tm:
            pts = [np.asarray(m.points, float) for m in tm]
            mlen = max(len(p) for p in pts)
            self.tr_t = np.full((len(pts), mlen), np.inf)
            self.tr_xy = np.zeros((len(pts), mlen, 2))
            self.tr_n = np.array([len(p) for p in pts], int)
            for k, p in enumerate(pts):
                self.tr_t[k, :len(p)] = p[:, 0]
                self.tr_xy[k, :len(p)] = p[:, 1:]
                self.tr_xy[k, len(p):] = p[-1, 1:]
            self.tr_first = self.tr_t[:, 0]
            self.tr_last = self.tr_t[np.arange(len(pts)), self.tr_n - 1]
        else:                                                # none: empty tables
            self.tr_t, self.tr_xy = np.zeros((0, 1)), np.zeros((0, 1, 2))
            self.tr_n, self.tr_first, self.tr_last = np.zeros(0, int), np.zeros(0), np.zeros(0)

    def positions(self, times: np.ndarray | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities (T, N, 2) at ``times`` (T,), s: compiled
        (``motion_kernel.positions``), the bits of :meth:`positions_numpy`."""
        from . import motion_kernel

        if self._args is None:
            self._args = self._kernel_args()
        t = np.ascontiguousarray(times, dtype=float).reshape(-1)
        return motion_kernel.positions(t, *self._args)

    def _kernel_args(self) -> tuple:
        """The arrays of every motion kind for the kernel (empty ones for absent kinds)."""
        f = lambda a: np.ascontiguousarray(a, dtype=float)            # noqa: E731
        i = lambda k: np.ascontiguousarray(self.idx[k], dtype=np.int64)   # noqa: E731
        return (f(self.p0), i("constant_velocity"), f(self.cv_u0), f(self.cv_v), f(self.cv_lo),
                f(self.cv_len), i("orbit"), f(self.orb_c), f(self.orb_r), f(self.orb_w),
                f(self.orb_phi), i("patrol"), f(self.pat_speed), f(self.pat_len),
                np.ascontiguousarray(self.pat_back, dtype=np.bool_), f(self.pat_verts),
                f(self.pat_cum), np.ascontiguousarray(self.pat_nseg, dtype=np.int64),
                i("trajectory"), f(self.tr_first), f(self.tr_last), f(self.tr_xy), f(self.tr_t),
                np.ascontiguousarray(self.tr_n - 1, dtype=np.int64))

    def positions_numpy(self, times: np.ndarray | Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`positions` vectorised in numpy (the reference of its kernel)."""
        t = np.asarray(times, float).reshape(-1)
        T = len(t)
        pos = np.broadcast_to(self.p0, (T, self.n, 2)).copy()
        vel = np.zeros((T, self.n, 2))
        i = self.idx["constant_velocity"]
        if len(i):
            u = self.cv_u0[None] + self.cv_v[None] * t[:, None, None]        # u = u0 + v t
            safe = np.where(self.cv_len > 0, self.cv_len, 1.0)
            q, sign = fold(u, safe[None])
            q = np.where(self.cv_len[None] > 0, q, 0.0)
            pos[:, i] = self.cv_lo[None] + q
            vel[:, i] = sign * self.cv_v[None]
        i = self.idx["orbit"]
        if len(i):
            a = self.orb_phi[None] + self.orb_w[None] * t[:, None]            # phi = phi0 + w t
            cs, sn = np.cos(a), np.sin(a)
            pos[:, i] = self.orb_c[None] + self.orb_r[None, :, None] * np.stack([cs, sn], -1)
            vel[:, i] = (self.orb_r * self.orb_w)[None, :, None] * np.stack([-sn, cs], -1)
        i = self.idx["patrol"]
        if len(i):
            s_raw = self.pat_speed[None] * t[:, None]                          # s = speed t
            s_loop = np.mod(s_raw, self.pat_len[None])
            s_back, sign = fold(s_raw, self.pat_len[None])
            s = np.where(self.pat_back[None], s_back, s_loop)
            sign = np.where(self.pat_back[None], sign, 1.0)
            p, unit = _along(self.pat_verts, self.pat_cum, self.pat_nseg, s)
            pos[:, i] = p
            vel[:, i] = (sign * self.pat_speed[None])[..., None] * unit
        i = self.idx["trajectory"]
        if len(i):
            tt = np.broadcast_to(t[:, None], (T, len(i)))
            tc = np.clip(tt, self.tr_first[None], self.tr_last[None])
            p, slope = _along(self.tr_xy, self.tr_t, self.tr_n - 1, tc)
            inside = (tt >= self.tr_first[None]) & (tt < self.tr_last[None])
            pos[:, i] = p
            vel[:, i] = np.where(inside[..., None], slope, 0.0)
        return pos, vel

    def max_speeds(self) -> np.ndarray:
        """An upper bound (N,) of each body's speed over all time, length unit/s."""
        out = np.zeros(self.n)
        i = self.idx["constant_velocity"]
        out[i] = np.hypot(self.cv_v[:, 0], self.cv_v[:, 1])
        i = self.idx["orbit"]
        out[i] = np.abs(self.orb_r * self.orb_w)
        i = self.idx["patrol"]
        out[i] = np.abs(self.pat_speed)
        i = self.idx["trajectory"]
        if len(i):
            dxy = np.diff(self.tr_xy, axis=1)
            dt = np.diff(self.tr_t, axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                v = np.where(np.isfinite(dt) & (dt > 0), np.hypot(dxy[..., 0], dxy[..., 1]) / dt, 0.0)
            out[i] = v.max(1) if v.shape[1] else 0.0
        return out

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities (N, 2) at time ``t``, s."""
        p, v = self.positions([t])
        return p[0], v[0]

