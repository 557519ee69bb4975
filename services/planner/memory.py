"""What a trajectory planner remembers of the movers between obstacle lists.

Two things a single list does not tell:

- **Coasting.** A moving track the tracker drops (merged, occluded, out of the field of
  view) is still avoided for ``coast`` s, predicted from where it was last seen
  (x + v lag) with its position variance grown by (|v| lag)^2.
- **Velocity history.** A track's velocity now is one sample of a motion that may not be
  constant: a person's leg stands, then swings at twice the walking speed; a tracked
  velocity is noisy in direction. Per track id, an exponential mean of the velocity over
  a window ``tau`` (s) and the mean squared deviation from it (the spread s^2) are kept:

      m <- m + a (v - m),   s2 <- (1 - a) (s2 + a |v - m_old|^2),   a = 1 - exp(-dt / tau)

  (West's incremental weighted variance). Every moving track then carries the spread in
  its velocity variance (``vel_cov += s2 I``: its extrapolation is that uncertain), and a
  track whose velocity now differs from its mean by more than ``split`` gets a twin
  predicted at the mean velocity: the robot keeps clear of both futures (the leg that
  stands now will walk on; the one that swings now will stop). A constant-velocity
  mover has s2 = 0 and no twin: its prediction is unchanged.

Pure: no I/O, no clock (times are the lists' stamps). Lengths in the list's unit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from shared.messages import ObstacleList


@dataclass
class VelocityStats:
    """Exponential mean (mx, my) and spread s2 of one track's velocity, at ``stamp``."""

    stamp: float
    mx: float
    my: float
    s2: float = 0.0
    n: int = 1

    def update(self, stamp: float, vx: float, vy: float, tau: float) -> None:
        dt = stamp - self.stamp
        if dt <= 0.0:
            return
        a = 1.0 - math.exp(-dt / max(tau, 1e-12))
        dx, dy = vx - self.mx, vy - self.my
        self.mx += a * dx
        self.my += a * dy
        self.s2 = (1.0 - a) * (self.s2 + a * (dx * dx + dy * dy))
        self.stamp, self.n = stamp, self.n + 1


@dataclass
class MoverMemory:
    """Per planner: :meth:`update` folds in one obstacle list and returns it with the
    coasted tracks and the velocity history applied (see the module doc).

    ``coast``: how long a vanished moving track is still avoided, s; ``tau``: the
    velocity window, s (0: no history); ``split``: the least |v - mean| that gets a twin,
    length unit/s."""

    coast: float
    tau: float
    split: float
    seen: dict[int, tuple] = field(default_factory=dict)          # id -> (stamp, track)
    stats: dict[int, VelocityStats] = field(default_factory=dict)  # id -> velocity history

    def update(self, obstacles: ObstacleList) -> ObstacleList:
        now = obstacles.stamp
        tracks = list(obstacles.obstacles)
        ids = {t.id for t in tracks}
        out, twins = [], []
        for t in tracks:
            if t.motion != "moving":
                out.append(t)
                continue
            self.seen[t.id] = (now, t)
            st = self.stats.get(t.id)
            if st is None or self.tau <= 0.0:
                st = self.stats[t.id] = VelocityStats(now, t.vx, t.vy)
            else:
                st.update(now, t.vx, t.vy, self.tau)
            out.append(_with_spread(t, st.s2) if st.s2 > 0.0 else t)
            if self.tau > 0.0 and math.hypot(t.vx - st.mx, t.vy - st.my) > self.split:
                twins.append(_with_spread(t, st.s2).model_copy(update={"vx": st.mx, "vy": st.my}))
        self.seen = {k: v for k, v in self.seen.items() if now - v[0] <= self.coast}
        self.stats = {k: v for k, v in self.stats.items() if k in self.seen}
        lost = []
        for k, (t0, t) in self.seen.items():
            if k in ids or now <= t0:
                continue
            lag = now - t0
            st = self.stats.get(k)
            vx, vy = (st.mx, st.my) if st is not None and self.tau > 0.0 else (t.vx, t.vy)
            grow = (math.hypot(vx, vy) * lag) ** 2
            lost.append(t.model_copy(update={
                "x": t.x + vx * lag, "y": t.y + vy * lag, "vx": vx, "vy": vy,
                "pos_cov": [t.pos_cov[0] + grow, t.pos_cov[1], t.pos_cov[2], t.pos_cov[3] + grow]}))
        if not (lost or twins or len(out) != len(tracks) or any(a is not b for a, b in zip(out, tracks))):
            return obstacles
        return obstacles.model_copy(update={"obstacles": out + twins + lost})


def _with_spread(t, s2: float):
    """The track with ``s2`` (length unit/s)^2 added to its velocity variance."""
    c = t.vel_cov
    return t.model_copy(update={"vel_cov": [c[0] + s2, c[1], c[2], c[3] + s2]})
