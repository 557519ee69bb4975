"""What goa-mpc knows between cycles: the static points it has seen (forgotten where a scan
saw through them), the static tracks while no point ever came, what the newest scan saw
(``obstacles.ScanView``, built once per scan) and the moving tracks it coasts when the
tracker drops them (``memory.MoverMemory``). Pure: no I/O, no clock. The points' distances
(``nearest.py``) and the scan's view (``view_kernels.py``) are compiled, with the bits of
the KD-tree and of the numpy class.
"""
from __future__ import annotations

import math

import numpy as np

from shared.messages import ObstacleList
from shared.once import run_once
from shared.units import RobotScale

from ..memory import MoverMemory
from .. import nearest, view_kernels
from ..nearest import GridExactPoints, GridStaticPoints
from ..obstacles import (Movers, ScanView, SeenMap, _pairs, beam_spacing, point_sigmas,
                         segment_points)
from ..view_kernels import CompiledScanView
from .options import GoaMpcOptions


class Knowledge:
    """Per planner: fold in each obstacle list (:meth:`remembered`, :meth:`static`)."""

    def __init__(self, opt: GoaMpcOptions):
        self.opt = opt
        self.points: GridStaticPoints | None = None
        self.tracks: dict[int, tuple] = {}            # remembered static tracks by id
        self.memory: MoverMemory | None = None        # coasted tracks
        self.view_stamp = math.nan                    # stamp of the last scan's evidence
        self.view_cache: tuple = (np.zeros((0, 2)), None)   # its static returns and view
        self.view_cycle = -1                          # the cycle that built it
        self.spacing = math.inf                       # beam spacing estimate, rad
        self.half_fov = 0.0                           # field of view estimate (half), rad
        self.static_view: ScanView | None = None      # the newest scan's view, movers left out
        self.seen = SeenMap()                         # the returns as the command guard knows them
        self.exact = GridExactPoints(np.zeros((0, 2)))
        self._returns_key: tuple | None = None        # the list whose returns are read
        self._returns: tuple = ()
        _warm()

    def static(self, obstacles: ObstacleList, movers: Movers, sc: RobotScale, p: np.ndarray,
               cycle: int) -> tuple[np.ndarray, tuple | None, np.ndarray, tuple | None]:
        """(remembered points, remembered static tracks, points now, static tracks now);
        static tracks only while no static point ever came."""
        o = self.opt
        if self.points is None:
            self.points = GridStaticPoints(o.point_resolution_radii * sc.radius)
        now_pts, view, fresh = self.view(obstacles, sc, cycle)
        if fresh and o.exact_returns:
            now_exact = self.returns(obstacles, 0.1 * sc.radius)
            self.exact = GridExactPoints(self.seen.update(obstacles, now_exact))
        if fresh and view is not None and len(self.points):          # a new scan's evidence
            res = o.point_resolution_radii * sc.radius
            self.points.forget_seen_free(np.array([view.s[0], view.s[1]]),
                                         o.forget_range_frac * obstacles.range_max, view,
                                         tol=2.0 * res + 3.0 * obstacles.static_sigma,
                                         near=sc.radius)
        self.points.add(now_pts, point_sigmas(now_pts, obstacles))
        if len(self.points):
            return self.points.array(), None, now_pts, None
        slow = o.static_speed_frac * sc.max_speed
        now_tr = {t.id: t for t in obstacles.obstacles if t.motion == "static"
                  and math.hypot(t.vx, t.vy) <= slow and (o.use_unconfirmed or t.confirmed)}
        seen = {t.id for t in obstacles.obstacles}
        sp = obstacles.sensor_pose
        rng = o.forget_range_frac * obstacles.range_max if sp is not None else -1.0
        # forget a track reported as moving now, or not reported where it should be seen
        self.tracks = {k: v for k, v in self.tracks.items() if k in now_tr or (
            k not in seen and (rng <= 0.0 or math.hypot(v.x - sp.x, v.y - sp.y) > rng))}
        self.tracks.update(now_tr)
        return np.zeros((0, 2)), shapes(self.tracks.values()), np.zeros((0, 2)), shapes(now_tr.values())

    def view(self, obstacles: ObstacleList, sc: RobotScale, cycle: int
             ) -> tuple[np.ndarray, "ScanView | None", bool]:
        """(static returns now, what this scan saw through (obstacles.ScanView) or None,
        whether the list is a new scan in this cycle). The beam spacing and the field of view are learnt
        from the returns (the list does not carry them), so the view only acts where the
        scan has shown free space. Built once per scan."""
        if obstacles.stamp == self.view_stamp:       # new in this cycle: still fresh
            return self.view_cache[0], self.view_cache[1], self.view_cycle == cycle
        self.view_stamp, self.view_cycle = obstacles.stamp, cycle
        now_pts = self.returns(obstacles, self.opt.point_resolution_radii * sc.radius)
        view = None
        sp = obstacles.sensor_pose
        if sp is not None and obstacles.range_max > 0.0:
            s = np.array([sp.x, sp.y])
            ext = [(t.x, t.y, math.hypot(0.5 * t.length, 0.5 * t.width) if t.shape == "box"
                    else t.radius) for t in obstacles.obstacles]
            seen = now_pts.reshape(-1, 2)             # returns only (tracks outlive the view)
            if len(seen) and np.isfinite(seen).all() and math.isfinite(sp.theta):
                wide, gap = view_kernels.bearings(np.ascontiguousarray(seen, float), float(s[0]),
                                                  float(s[1]), float(sp.theta))   # compiled
                self.half_fov = max(self.half_fov, wide)
                self.spacing = min(self.spacing, gap)
            else:
                if len(seen):
                    a = np.arctan2(seen[:, 1] - s[1], seen[:, 0] - s[0]) - sp.theta
                    wrapped = np.abs((a + math.pi) % (2 * math.pi) - math.pi)
                    self.half_fov = max(self.half_fov, float(wrapped.max()))
                self.spacing = min(self.spacing, beam_spacing(now_pts, s))
            if math.isfinite(self.spacing):                          # compiled (view_kernels)
                self.static_view = CompiledScanView(s, sp.theta, now_pts, np.zeros((0, 3)),
                                                    2.0 * self.spacing, self.half_fov,
                                                    obstacles.range_max)
                view = self.static_view.hiding(np.array(ext, float).reshape(-1, 3))
        self.view_cache = (now_pts, view)
        return now_pts, view, True

    def returns(self, obstacles: ObstacleList, spacing: float) -> np.ndarray:
        """``obstacles.static_returns(obstacles, spacing)``, the list's points and segments
        read once per list (the view and the exact returns take them at two spacings)."""
        key = (id(obstacles), obstacles.stamp, obstacles.seq)
        if self._returns_key != key:
            segs = _pairs(obstacles.static_segments, 4) if obstacles.static_segments else None
            self._returns_key, self._returns = key, (_pairs(obstacles.static_points, 2), segs, {})
        pts, segs, by = self._returns
        if segs is None:
            return pts
        if spacing not in by:
            by[spacing] = np.concatenate([pts, segment_points(segs, spacing)])
        return by[spacing]

    def remembered(self, obstacles: ObstacleList, sc: RobotScale, cycle: int) -> ObstacleList:
        """The list with the coasted tracks (memory.py)."""
        o = self.opt
        if self.memory is None:
            self.memory = MoverMemory(coast=o.coast_steps * sc.dt, blind_keep=o.blind_coast_steps * sc.dt)
        _, view, fresh = self.view(obstacles, sc, cycle)
        return self.memory.update(obstacles, view if fresh else None, near=sc.radius)

    def reset_points(self, pts_now: np.ndarray, obstacles: ObstacleList) -> None:
        """The memory was wrong (the target looked unreachable): keep only what is seen now."""
        self.points.clear()
        self.points.add(pts_now, point_sigmas(pts_now, obstacles))
        self.tracks = {}


@run_once
def _warm() -> None:
    """Load the compiled kernels this module reaches (nearest points, the scan's view,
    points along segments) once per process, so that no cycle pays for it."""
    nearest.warm()
    view_kernels.warm()
    segment_points(np.array([[0.0, 0.0, 1.0, 1.0]]), 0.1)


def shapes(tracks) -> tuple:
    """(cc, cr, bc, bh, bt) arrays of tracked shapes (circles, boxes)."""
    tr = list(tracks)
    c = [t for t in tr if t.shape == "circle"]
    b = [t for t in tr if t.shape == "box"]
    return (np.array([(t.x, t.y) for t in c], float).reshape(-1, 2),
            np.array([t.radius for t in c], float),
            np.array([(t.x, t.y) for t in b], float).reshape(-1, 2),
            0.5 * np.array([(t.length, t.width) for t in b], float).reshape(-1, 2),
            np.array([t.theta for t in b], float))
