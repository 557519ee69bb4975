"""A way the route grid lets through but the margin does not: when goa-mpc's distance to
go along the route has not fallen by R over the last horizon T, no mover explains it,
and the route-following candidate breaks the static clearance, the cells at its first
breaking sample are banned from the route (route.Route.ban) and the route replanned."""
from __future__ import annotations

from collections import deque

import numpy as np

from ..route import Route
from .problem import Problem


class StallWatch:
    """The distance to go V over the last horizon: :meth:`stalled`."""

    def __init__(self):
        self.progress: deque = deque()                # (stamp, distance to go V0)

    def stalled(self, now: float, V0: float, R: float, T: float) -> bool:
        """True when the distance to go along the route has not fallen by R over the
        last horizon T (s)."""
        self.progress.append((now, V0))
        while len(self.progress) > 1 and now - self.progress[1][0] >= T:
            self.progress.popleft()
        t0, v0 = self.progress[0]
        return now - t0 >= T and v0 - V0 < R

    def check(self, now: float, pb: Problem, route: Route, route_knots: np.ndarray) -> None:
        """Ban the route's closed way when the robot stalled with no mover near
        (``pb.pred`` has no (time, mover) pair within reach) and the route-following
        knots (K, 2) break the static clearance."""
        if not (self.stalled(now, pb.V0, pb.R, pb.T) and not len(pb.pred.pairs[0])):
            return
        Qr = pb.lim.rollout(route_knots[None])[0][0]
        dw = pb.wall_clearance(Qr[None])[0]
        g = pb.fade(Qr[None])[0]
        bad = np.flatnonzero(dw < pb.smargin * g)
        if len(bad):                                           # the route's way is closed
            route.ban(Qr[bad[0]])
            self.progress.clear()
