"""Tracked obstacles as arrays for a planning cycle (:class:`ObstacleSet`): read from an
ObstacleList, subsets (near a point, along a segment, slower than a speed, still or
moving), and prepared at given times (``prepare``, ``prepare_cycle``: positions x + v t
reflected off the geofence, inflated by uncertainty and manoeuvre allowance) into a
:class:`services.planner.prepared.PreparedSet`, whose signed distances the planners use.
Lengths in the scene's unit, times in s after the reference time t0.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from shared.geometry import box_sdf, circle_sdf, segment_point_distance
from shared.messages import ObstacleList

from .obstacle_table import COLUMNS, CONFIRMED, KIND, STATIC, table
from .prepared import PreparedSet, kernels as _kernels, setup_kernels

__all__ = ["ObstacleSet"]


def _lam_max(cov: np.ndarray) -> np.ndarray:
    """Largest eigenvalue of 2x2 symmetric matrices given row major (M, 4)."""
    a, b, d = cov[:, 0], 0.5 * (cov[:, 1] + cov[:, 2]), cov[:, 3]
    return np.maximum(0.5 * (a + d) + np.sqrt((0.5 * (a - d)) ** 2 + b * b), 0.0)


def with_returns(A: np.ndarray, returns: np.ndarray) -> np.ndarray:
    """A track table A (n, len(COLUMNS)) without its rows called static, followed by one
    confirmed, still circle row per static return (returns (P, 3): x, y, radius; no
    velocity, no covariance: it does not change with time)."""
    R = np.asarray(returns, float).reshape(-1, 3)
    rows = np.zeros((len(R), len(COLUMNS)))
    rows[:, 0] = KIND["circle"]
    rows[:, 1:3], rows[:, 5] = R[:, :2], R[:, 2]
    rows[:, CONFIRMED] = rows[:, STATIC] = 1.0
    return np.ascontiguousarray(np.concatenate([A[A[:, STATIC] == 0.0], rows]))


@dataclass
class ObstacleSet:
    """Tracked obstacles as arrays, positions at the reference time t0 (odometry time).

    circles: centres cc (C, 2), radii cr (C,), velocities cv (C, 2); boxes: centres bc
    (B, 2), half extents bh (B, 2), rotations bt (B,), velocities bv (B, 2); per obstacle
    the largest position / velocity variance (length unit^2, (length unit/s)^2). The arrays
    are not changed once a set is made (its speeds and packed rows are kept; a changed
    set is a new one: ``dataclasses.replace``).
    """

    cc: np.ndarray
    cr: np.ndarray
    cv: np.ndarray
    cvar: np.ndarray     # (C, 2): [pos var, vel var]
    bc: np.ndarray
    bh: np.ndarray
    bt: np.ndarray
    bv: np.ndarray
    bvar: np.ndarray     # (B, 2)
    sigma: float = 0.0
    cap: float = 0.0
    manoeuvre: float = 0.0   # allowance: this fraction of the speed x t (turns, bounces)
    fence: np.ndarray | None = None   # (xmin, ymin, xmax, ymax): predictions bounce off it

    @classmethod
    def empty(cls) -> "ObstacleSet":
        z2, z1 = np.zeros((0, 2)), np.zeros(0)
        return cls(z2, z1, z2, z2, z2, z2, z1, z2, z2)

    @classmethod
    def from_message(cls, msg: ObstacleList | None, t0: float, *, sigma: float = 0.0,
                     cap: float = 0.0, use_unconfirmed: bool = True,
                     manoeuvre: float = 0.0, fence: Any = None,
                     returns: np.ndarray | None = None) -> "ObstacleSet":
        """From an ObstacleList, extrapolated from its stamp to t0 (sim s): x + v (t0 - stamp).
        ``fence``: a Bounds (or None): predictions of moving obstacles are then reflected
        off it (see :meth:`prepare`). ``returns`` (P, 3) [x, y, radius] (or None): the
        static geometry as small still circles in place of the tracks called static
        (:func:`with_returns`)."""
        if msg is None:
            return cls.empty()
        A = table(msg) if returns is None else with_returns(table(msg), returns)
        arrays = setup_kernels().from_table(A, float(t0 - msg.stamp),
                                            bool(use_unconfirmed))      # compiled, one pass
        out = cls(*arrays[:9], sigma=sigma, cap=cap, manoeuvre=manoeuvre,
                  fence=None if fence is None else
                  np.array([fence.xmin, fence.ymin, fence.xmax, fence.ymax], float))
        out._spd = arrays[9:11]                                       # |v| of circles, boxes
        out._packed = (arrays[11], setup_kernels().scalars(
            len(out.cr), out.fence, out.sigma, out.manoeuvre, out.cap, out.inflates))
        return out

    def __len__(self) -> int:
        return len(self.cr) + len(self.bt)

    def subset(self, keep_c: np.ndarray, keep_b: np.ndarray) -> "ObstacleSet":
        out = ObstacleSet(self.cc[keep_c], self.cr[keep_c], self.cv[keep_c], self.cvar[keep_c],
                          self.bc[keep_b], self.bh[keep_b], self.bt[keep_b], self.bv[keep_b],
                          self.bvar[keep_b], self.sigma, self.cap, self.manoeuvre, self.fence)
        if "_spd" in self.__dict__:                                   # the speeds come along
            out._spd = (self._spd[0][keep_c], self._spd[1][keep_b])
        if "_packed" in self.__dict__:                                # and the packed rows
            F, S = self._packed
            C = len(self.cr)
            idx = np.concatenate([np.arange(C)[keep_c], C + np.arange(len(self.bt))[keep_b]])
            S = S.copy()
            S[8] = len(out.cr)
            out._packed = (F[idx], S)
        return out

    def speeds(self) -> tuple[np.ndarray, np.ndarray]:
        """Tracked speeds |v| of the circles (C,) and boxes (B,), length unit/s (made once:
        the arrays of an ObstacleSet are not changed after it is made)."""
        if "_spd" not in self.__dict__:
            self._spd = (np.hypot(*self.cv.T), np.hypot(*self.bv.T))
        return self._spd

    def split_static(self) -> tuple["ObstacleSet", "ObstacleSet"]:
        """(obstacles that do not change with time, the others): zero velocity and no
        growing uncertainty (cov_sigma 0 or no velocity variance)."""
        def fixed(v, var):
            still = ~np.any(v != 0.0, axis=1)
            return still & ((var[:, 1] == 0.0) if self.sigma > 0 else True)
        fc, fb = fixed(self.cv, self.cvar), fixed(self.bv, self.bvar)
        return self.subset(fc, fb), self.subset(~fc, ~fb)

    def slower_than(self, speed: float) -> "ObstacleSet":
        """Only the obstacles whose tracked speed is at most ``speed`` (length unit/s): the
        static geometry as a tracker sees it (its velocities of still objects are noisy)."""
        sc, sb = self.speeds()
        return self.subset(sc <= speed if len(self.cr) else np.zeros(0, bool),
                           sb <= speed if len(self.bt) else np.zeros(0, bool))

    def max_speed(self) -> float:
        """The largest tracked speed, length unit/s (0 without obstacles; made once)."""
        got = self.__dict__.get("_vmax")
        if got is None:
            v = np.concatenate(self.speeds()) if len(self) else np.zeros(1)
            got = self._vmax = float(v.max(initial=0.0))
        return got

    @property
    def inflates(self) -> bool:
        """True when predictions grow with time (uncertainty or manoeuvre allowance)."""
        return self.sigma > 0.0 or self.manoeuvre > 0.0

    def _inflation(self, var: np.ndarray, spd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(T, M) extra radius: sigma sqrt(var_pos + t^2 var_vel) + manoeuvre |v| t, capped
        (spd: |v|)."""
        if not self.inflates or len(var) == 0:
            return np.zeros((len(t), len(var)))
        sd = np.sqrt(var[None, :, 0] + (t[:, None] ** 2) * var[None, :, 1])
        grow = self.manoeuvre * t[:, None] * spd[None]                # a |v| t
        return np.minimum(self.sigma * sd + grow, self.cap)

    def _moved(self, x: np.ndarray, v: np.ndarray, half: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(T, M, 2) positions x + v t, reflected off the fence (mirror bounce, each
        coordinate a triangle wave on [lo + half, hi - half], as the world moves
        constant-velocity bodies) when a fence is known; ``half`` (M, 2): axis-aligned
        half extents."""
        u = x[None] + t[:, None, None] * v[None]                      # x + v t
        if self.fence is None or not len(x):
            return u
        lo = self.fence[None, :2] + half                              # (M, 2)
        L = self.fence[None, 2:] - half - lo
        ok = (L > 0.0) & (v != 0.0)                                   # room to move, moving
        Ls = np.where(ok, L, 1.0)
        x0 = np.clip(x, lo, lo + np.maximum(L, 0.0))                  # a track beyond its lane
        u = x0[None] + t[:, None, None] * v[None]
        m = np.mod(u - lo[None], 2.0 * Ls[None])                      # m = u mod 2L
        folded = lo[None] + np.where(m > Ls[None], 2.0 * Ls[None] - m, m)
        return np.where(ok[None], folded, u)

    def _state(self, t: np.ndarray, extra: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Circles then boxes at times t (T,), one pass over both: centres (T, C, 2),
        radii (T, C), box centres (T, B, 2), box inflations (T, B) (see :meth:`prepare`).
        Compiled (kernels.obstacle_state); :meth:`_state_reference` is the numpy form."""
        C, T = len(self.cr), len(t)
        pos, r = _kernels().obstacle_state(*self._state_args(t, extra))
        return pos[:, :C], r[:, :C], pos[:, C:], r[:, C:]

    def _state_args(self, t: np.ndarray, extra: np.ndarray | None) -> tuple:
        """kernels.obstacle_state's arguments (the obstacles' arrays made once per set)."""
        got = self.__dict__.get("_flat")
        if got is None:
            f = self.fence
            got = self._flat = (
                np.concatenate([self.cc, self.bc]), np.concatenate([self.cv, self.bv]),
                np.ascontiguousarray(self.bh, dtype=float), np.ascontiguousarray(self.bt, dtype=float),
                len(self.cr), np.concatenate([self.cr, np.zeros(len(self.bt))]),
                np.concatenate([self.cvar, self.bvar]), np.concatenate(self.speeds()),
                np.zeros(4) if f is None else np.asarray(f, float), f is not None,
                float(self.sigma), float(self.manoeuvre), float(self.cap), self.inflates)
        t = np.ascontiguousarray(t, dtype=float)
        ex = np.zeros(len(t)) if extra is None else np.ascontiguousarray(extra, dtype=float)
        return (*got[:8], t, ex, *got[8:])

    def _state_reference(self, t: np.ndarray, extra: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """:meth:`_state` in numpy (the reference of its kernel)."""
        C = len(self.cr)
        c, s_ = np.abs(np.cos(self.bt)), np.abs(np.sin(self.bt))
        bhalf = np.stack([c * self.bh[:, 0] + s_ * self.bh[:, 1],     # axis-aligned half extents
                          s_ * self.bh[:, 0] + c * self.bh[:, 1]], axis=1)
        x = np.concatenate([self.cc, self.bc])
        v = np.concatenate([self.cv, self.bv])
        half = np.concatenate([np.repeat(self.cr[:, None], 2, axis=1), bhalf])
        pos = self._moved(x, v, half, t)                              # (T, C + B, 2)
        ex = np.zeros(len(t)) if extra is None else np.asarray(extra, float)
        base = np.concatenate([self.cr, np.zeros(len(self.bt))])      # a box: 0 + its inflation
        spd = np.concatenate(self.speeds())                           # |v|
        infl = self._inflation(np.concatenate([self.cvar, self.bvar]), spd, t)
        r = (base[None] + infl) + ex[:, None] * spd[None]             # + its own motion
        return pos[:, :C], r[:, :C], pos[:, C:], r[:, C:]

    def prepare(self, t: np.ndarray, extra: np.ndarray | None = None) -> "PreparedSet":
        """The obstacles at times t (T,) (s after t0): x + v t (reflected off the fence
        if known), inflated by their uncertainty and by ``extra`` (T,) s of their own
        motion (a time bin's half width). Compiled (setup_kernels.prepared); the numpy
        form is tests/planner/setup_reference.py."""
        t = np.ascontiguousarray(np.atleast_1d(np.asarray(t, float)))
        ex = np.zeros(len(t)) if extra is None else np.ascontiguousarray(extra, dtype=float)
        M = len(self)
        return self.prepare_only(np.arange(M), len(self.cr), t, ex)

    def prepare_only(self, order: np.ndarray, nco: int, t: np.ndarray,
                     ex: np.ndarray) -> "PreparedSet":
        """:meth:`prepare` of the subset ``order`` (indices, circles first, nco of them:
        circles 0 .. C-1, then boxes) at times t (T,) with extra ex (T,) (finite or not:
        float arrays), without making the subset."""
        F, S = self.packed()
        got = setup_kernels().prepared(F, S, t, ex, order, np.zeros(len(order), bool), 0, nco)
        return PreparedSet.from_parts(len(t), nco, *got)

    def prepare_cycle(self, t: np.ndarray) -> tuple["PreparedSet", bool]:
        """A planning cycle's set: the obstacles that do not change with time (see
        :meth:`split_static`) as they are now, in every column, before the others at times
        t (T,); one column (now) when none moves. Returns (set, whether some move): the
        same numbers as ``PreparedSet.stack(fixed.prepare([0]), moving.prepare(t))``.
        Compiled (setup_kernels.prepared_cycle)."""
        t = np.ascontiguousarray(np.atleast_1d(np.asarray(t, float)))
        *got, n_c, n_b, moving = setup_kernels().prepared_cycle(*self.packed(), t)
        out = PreparedSet.from_parts(len(t) if moving else 1, len(self.cr), *got)
        if moving:
            out.still = (int(n_c), int(n_b))                          # the same in every column
        return out, bool(moving)

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """The arrays as the set-up kernels take them (setup_kernels.pack), once per set."""
        got = self.__dict__.get("_packed")
        if got is None:
            got = self._packed = setup_kernels().pack(
                self.cc, self.cr, self.cv, self.cvar, self.bc, self.bh, self.bt, self.bv,
                self.bvar, np.concatenate(self.speeds()), self.fence, self.sigma,
                self.manoeuvre, self.cap, self.inflates)
        return got

    def sdf(self, points: np.ndarray, t: np.ndarray, extra: np.ndarray | None = None) -> np.ndarray:
        """Signed distance (P, T) from each point to the nearest obstacle, each at its
        position at each time t (s after t0); see :meth:`prepare`. +inf: no obstacles."""
        return self.prepare(t, extra).sdf(points)

    def along(self, a: np.ndarray, b: np.ndarray, reach: float) -> "ObstacleSet":
        """Only the obstacles that may come within ``reach`` of the segment a-b (bounding
        circles: circle radius, box half diagonal, plus their uncertainty cap)."""
        if not len(self):
            return self
        return self.subset(*self._along(a, b, reach))

    def _along(self, a: np.ndarray, b: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`along`'s masks of the circles and boxes kept (numpy: the projection on the
        segment is a BLAS product, whose rounding a kernel would not reproduce)."""
        extra = self.cap if self.inflates else 0.0
        keep_c = (segment_point_distance(a, b, self.cc) - self.cr - extra <= reach
                  if len(self.cr) else np.zeros(0, bool))
        keep_b = (segment_point_distance(a, b, self.bc) - np.hypot(*self.bh.T) - extra <= reach
                  if len(self.bt) else np.zeros(0, bool))
        return keep_c, keep_b

    def along_indices(self, a: np.ndarray, b: np.ndarray, reach: float) -> tuple[np.ndarray, int, float]:
        """:meth:`along` as indices for :meth:`prepare_only`: (the obstacles kept, circles
        first; how many circles; the largest speed among them, as ``along(...).max_speed()``)."""
        if not len(self):
            return np.zeros(0, np.int64), 0, 0.0
        keep_c, keep_b = self._along(a, b, reach)
        order = np.flatnonzero(np.concatenate([keep_c, keep_b]))
        spd = np.concatenate(self.speeds())[order] if len(order) else np.zeros(1)
        return order, int(keep_c.sum()), float(spd.max(initial=0.0))

    def surface(self, p: np.ndarray) -> tuple:
        """(key, circles' (C,), boxes' (B,)) signed distances from point p now (circle_sdf,
        box_sdf; compiled: setup_kernels.surface), kept for the last p."""
        p = np.ascontiguousarray(p, dtype=float)
        key = p.tobytes()
        got = self.__dict__.get("_surface")
        if got is None or got[0] != key:                              # distances from p, once
            got = self._surface = (key, *setup_kernels().surface(
                p, self.cc, self.cr, self.bc, self.bh, np.ascontiguousarray(self.bt, dtype=float)))
        return got

    def closing(self, p: np.ndarray, reach: float, v_robot: np.ndarray, speed: float) -> bool:
        """Some obstacle faster than ``speed`` (length unit/s) whose surface is within
        ``reach`` of p closes in on a robot at p moving at v_robot: (x - p) . (v - v_robot)
        < 0 (compiled: setup_kernels.closing)."""
        if not len(self):
            return False
        _, dc, db = self.surface(p)
        return bool(setup_kernels().closing(dc, db, float(reach), self.cc, self.bc, self.cv,
                                            self.bv, np.ascontiguousarray(p, dtype=float),
                                            np.ascontiguousarray(v_robot, dtype=float),
                                            float(speed)))

    def near(self, p: np.ndarray, reach: float) -> "ObstacleSet":
        """Only the obstacles whose surface is within ``reach`` of point p now."""
        if not len(self):
            return self
        got = self.surface(p)
        return self.subset(got[1] <= reach, got[2] <= reach)
