"""People: the two legs of a walking person published as one track.

A real laser at knee height sees a person as two small clusters (legs, about 0.05-0.1 m
across) that swing past each other. Tracked alone, each leg is a short-lived track that
stops and starts with the gait, and its speed is half the person's half of the time. So
pairs of leg-size tracks that stay within ``pair_dist`` (0.5 m) of each other and move
alike (velocities within ``speed_tol``) for ``scans`` consecutive scans become one person:
centre and velocity the mean of the two legs, covariance the mean's plus the spread of the
legs, radius reaching both legs. The pair holds while the legs stay within 1.2
``pair_dist`` of each other and move alike (1.35 ``speed_tol``: a swinging leg), and splits again when they
separate or part ways (a leg hidden behind the other coasts: the pair holds to 1.5
``pair_dist``; two people who walked
side by side, one leg tracked on another person). Legs are physical sizes in metres,
converted into the data's unit; the option is on by default where the data is in metres
(``scale.people_default``). Pure, with one dict of pair counters as state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shared.messages import TrackedObstacle


@dataclass
class PeopleParams:
    leg_max: float       # largest leg-size track extent, length unit
    pair_dist: float     # legs of one person within this, length unit
    speed_tol: float     # their velocities differ by less than this, length unit/s
    scans: int = 3       # consecutive scans moving alike before the pair is a person


@dataclass
class People:
    """Pair counters by (id, id): consecutive scans moving alike; active pairs."""

    p: PeopleParams
    count: dict[tuple[int, int], int] = field(default_factory=dict)
    active: set[tuple[int, int]] = field(default_factory=set)

    def reset(self) -> None:
        self.count.clear()
        self.active.clear()

    def step(self, rows: np.ndarray) -> list[tuple[int, int]]:
        """Pairs of row indices of ``rows`` (track-table rows about to be published) that
        are one person this scan; updates the counters."""
        p = self.p
        n = rows.size
        if n < 2:
            self.count.clear()
            self.active.clear()
            return []
        is_c = rows["score"] > 0
        ext = np.where(is_c, 2.0 * rows["radius"], rows["size"][:, 0])
        leg = (ext <= p.leg_max) & (rows["misses"] <= 1)
        idx = np.flatnonzero(leg)
        if idx.size < 2:
            self.count.clear()
            self.active.clear()
            return []
        x = rows["x"][idx]
        d = np.hypot(x[:, None, 0] - x[None, :, 0], x[:, None, 1] - x[None, :, 1])
        dv = np.hypot(x[:, None, 2] - x[None, :, 2], x[:, None, 3] - x[None, :, 3])
        ids = rows["id"][idx]
        hidden = (rows["occluded_scans"][idx] > 0) | (rows["hit_streak"][idx] == 0)
        iu, ju = np.triu_indices(idx.size, 1)
        order = np.argsort(d[iu, ju], kind="stable")
        count: dict[tuple[int, int], int] = {}
        active: set[tuple[int, int]] = set()
        used: set[int] = set()
        out: list[tuple[int, int]] = []
        for k in order:
            a, b = int(iu[k]), int(ju[k])
            key = (int(min(ids[a], ids[b])), int(max(ids[a], ids[b])))
            was = key in self.active
            alike = d[a, b] <= p.pair_dist and dv[a, b] <= p.speed_tol
            if alike:
                count[key] = self.count.get(key, 0) + 1
            holds = was and ((d[a, b] <= 1.2 * p.pair_dist and dv[a, b] <= 1.35 * p.speed_tol)
                             or ((hidden[a] or hidden[b]) and d[a, b] <= 1.5 * p.pair_dist))
            if (holds or count.get(key, 0) >= p.scans) and a not in used and b not in used:
                used.update((a, b))
                active.add(key)
                out.append((int(idx[a]), int(idx[b])))
        self.count, self.active = count, active
        return out


def person_messages(rows: np.ndarray, pairs: list[tuple[int, int]], moving: np.ndarray,
                    moving_chi2: float = math.inf, min_speed: float = 0.0
                    ) -> list[TrackedObstacle]:
    """One TrackedObstacle per pair of leg rows: the mean state, covariance of the mean
    plus the legs' spread, a circle reaching both legs, id the smaller leg id. Moving if a
    leg is moving or the mean velocity rejects v = 0: v^T P_v^-1 v > ``moving_chi2`` and
    |v| > ``min_speed`` (a walker's legs stop in turn, the mean keeps going)."""
    out = []
    for a, b in pairs:
        xa, xb = rows["x"][a], rows["x"][b]
        Pa, Pb = rows["P"][a], rows["P"][b]
        x = 0.5 * (xa + xb)
        P = 0.25 * (Pa + Pb)
        half = 0.5 * (xa[:2] - xb[:2])
        pos_cov = P[:2, :2] + np.outer(half, half)
        v, Pv = x[2:], P[2:, 2:]
        det = Pv[0, 0] * Pv[1, 1] - Pv[0, 1] * Pv[1, 0]
        d2 = (Pv[1, 1] * v[0] ** 2 - 2 * Pv[0, 1] * v[0] * v[1] + Pv[0, 0] * v[1] ** 2) / det \
            if det > 0 else 0.0
        mv = bool(moving[a] or moving[b]
                  or (d2 > moving_chi2 and math.hypot(v[0], v[1]) > min_speed))
        ra = max(float(rows["radius"][a]), float(rows["radius"][b]))
        out.append(TrackedObstacle(
            id=int(min(rows["id"][a], rows["id"][b])), x=float(x[0]), y=float(x[1]),
            vx=float(x[2]) if mv else 0.0, vy=float(x[3]) if mv else 0.0,
            pos_cov=pos_cov.reshape(-1).tolist(), vel_cov=P[2:, 2:].reshape(-1).tolist(),
            shape="circle", radius=float(np.hypot(*half)) + ra, motion="moving" if mv else "static",
            approaching=bool(rows["approaching"][a] or rows["approaching"][b]),
            age=int(max(rows["age"][a], rows["age"][b])),
            hits=int(max(rows["hits"][a], rows["hits"][b])),
            confirmed=bool(rows["confirmed"][a] or rows["confirmed"][b])))
    return out
