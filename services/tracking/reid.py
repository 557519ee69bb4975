"""Re-identification: a track confirmed this scan that is an object the tracker lost a
little earlier takes that object's id. Pure.

An object whose track was deleted (its detection fell outside the gate, it was hidden or
out of range until its misses ran out) comes back as a new tentative track; once that
track is confirmed it is tested against the *lost* tracks: the confirmed tracks deleted
this scan and those deleted in the last ``reid_scans`` scans (``LostTracks``, their state
at deletion). A confirmed track still coasting is not a candidate: it may be the object,
hidden (handing its id over and dropping its row was measured: it moved the free-space
evidence of the demo recording onto a wall, docs/tracking.md).

The test is made where and when the new track was born (its first detection, at its
birth stamp), each lost track last seen before that (two tracks seen at the same time
are two objects): a moving lost track is moved there under constant velocity with the
filter's process noise, a static one stands where it was last seen (static things do
not walk off). A pair is one object within the gates of the association: the
Mahalanobis gate (``gate_chi2``, S = P_lost + R_new), the Euclidean gate
(``gate_distance`` plus half their extents), the reach (``max_obstacle_speed`` times the
time since the lost track was seen), the size gate both ways, neither a wall
(``large_extent``), and the lost track's predicted position std within
``gate_distance`` (beyond it, it could be anything near). Smallest d2 first, each track
at most once. The new track keeps its own state and motion evidence and takes the lost
id at its confirmation, so a published confirmed id never changes.

Every gate is the association's (noise sigmas, the tracks' covariances and extents, the
obstacle speed bound), so the same defaults serve cm and m scenes.
"""
from __future__ import annotations

import numpy as np

from .params import TrackParams
from .tracks import greedy_pairs, size_alike


def lost_dtype() -> np.dtype:
    """One row of the memory of deleted tracks."""
    return np.dtype([
        ("id", np.int64),
        ("x", float, (4,)), ("P", float, (4, 4)),   # state and covariance at ``t``
        ("t", float),            # stamp of that state (the deletion), s
        ("t_seen", float),       # stamp of its last update, s
        ("x_seen", float, (2,)),  # position after its last update
        ("ext", float),          # extent (circle: diameter, box: longer side), length unit
        ("moving", bool),        # its last verdict
        ("R_seen", float, (2, 2)),  # covariance of its last measurement
        ("scans", np.int64),     # scans since the deletion
    ])


def extents(tab: np.ndarray) -> np.ndarray:
    """(T,) largest dimension of each row: a circle's diameter, a box's longer side."""
    return np.where(tab["score"] > 0, 2.0 * tab["radius"], tab["size"].max(axis=1))


class LostTracks:
    """Confirmed tracks deleted in the last ``scans`` scans (a small table)."""

    def __init__(self, scans: int):
        self.scans = int(scans)
        self.tab = np.zeros(0, lost_dtype())

    def reset(self) -> None:
        self.tab = np.zeros(0, lost_dtype())

    def age(self) -> None:
        """One scan more; forget those older than ``scans``."""
        if not self.tab.size:
            return
        self.tab["scans"] += 1
        self.tab = self.tab[self.tab["scans"] <= self.scans]

    def add(self, tab: np.ndarray, rows: np.ndarray, stamp: float) -> None:
        """Remember the (deleted, confirmed) rows ``rows`` of a track table at ``stamp``."""
        if self.scans <= 0 or rows.size == 0:
            return
        new = np.zeros(rows.size, lost_dtype())
        for f in ("id", "x", "P", "t_seen", "x_seen", "moving", "R_seen"):
            new[f] = tab[f][rows]
        new["t"] = stamp
        new["ext"] = extents(tab[rows])
        self.tab = np.concatenate([self.tab, new])

    def drop(self, keep: np.ndarray) -> None:
        self.tab = self.tab[keep]


def at(x: np.ndarray, P: np.ndarray, dt: np.ndarray, accel_std: np.ndarray
       ) -> tuple[np.ndarray, np.ndarray]:
    """States x (L, 4), covariances P (L, 4, 4) moved by dt (N, L) s (either sign) under
    constant velocity: positions (N, L, 2) and their covariance (N, L, 2, 2), the position
    block of F P F^T + Q(|dt|) (white acceleration ``accel_std`` (L,): q dt^4 / 4 per
    axis)."""
    t = dt[..., None]
    xp = x[None, :, :2] + x[None, :, 2:] * t
    Pxv = P[None, :, :2, 2:]
    Pp = (P[None, :, :2, :2] + t[..., None] * (Pxv + np.swapaxes(Pxv, -1, -2))
          + (t * t)[..., None] * P[None, :, 2:, 2:])
    q = 0.25 * np.asarray(accel_std, float) ** 2 * dt ** 4
    return xp, Pp + q[..., None, None] * np.eye(2)


def candidates(tab: np.ndarray, rows: np.ndarray, stamp: float, mem: np.ndarray,
               accel_std: float) -> tuple[np.ndarray, ...]:
    """The lost side of ``pairs``: the rows ``rows`` of a track table (their state now,
    at ``stamp``) and the memory ``mem``, as (id, x, P, t, accel, ext, t_seen, x_seen).
    A moving one is where its motion took it (its state, the process noise
    ``accel_std``); a static one stands where it was last seen (x_seen, R_seen, no
    motion): static things do not walk off."""
    ids = np.concatenate([tab["id"][rows], mem["id"]])
    x = np.concatenate([tab["x"][rows], mem["x"]])
    P = np.concatenate([tab["P"][rows], mem["P"]])
    t = np.concatenate([np.full(rows.size, stamp), mem["t"]])
    t_seen = np.concatenate([tab["t_seen"][rows], mem["t_seen"]])
    x_seen = np.concatenate([tab["x_seen"][rows], mem["x_seen"]])
    still = ~np.concatenate([tab["moving"][rows], mem["moving"]])
    x[still] = 0.0
    x[still, :2] = x_seen[still]
    P[still] = 0.0
    P[still, :2, :2] = np.concatenate([tab["R_seen"][rows], mem["R_seen"]])[still]
    t[still] = t_seen[still]
    accel = np.where(still, 0.0, accel_std)
    ext = np.concatenate([extents(tab[rows]), mem["ext"]])
    return ids, x, P, t, accel, ext, t_seen, x_seen


def pairs(x_born: np.ndarray, R_born: np.ndarray, born: np.ndarray, ext_new: np.ndarray,
          x: np.ndarray, P: np.ndarray, t: np.ndarray, accel: np.ndarray,
          ext_lost: np.ndarray, t_seen: np.ndarray, x_seen: np.ndarray, p: TrackParams
          ) -> tuple[np.ndarray, np.ndarray]:
    """(new, lost) index pairs that are one object (the module docstring), tested where
    and when the new track was born: N new tracks (first detection (N, 2) and its
    covariance (N, 2, 2), birth stamp (N,) s, extent (N,)) against L lost ones (state
    (L, 4), covariance (L, 4, 4) at stamps t (L,), process noise (L,: acceleration std),
    extent, stamp and place of their last update), each lost state moved to the birth.
    Smallest d2 first, each at most once."""
    N, L = x_born.shape[0], x.shape[0]
    if N == 0 or L == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    xl, Pl = at(x, P, born[:, None] - t[None, :], accel)             # (N, L, 2), (N, L, 2, 2)
    d = x_born[:, None, :] - xl
    S = Pl + R_born[:, None]
    det = S[..., 0, 0] * S[..., 1, 1] - S[..., 0, 1] * S[..., 1, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        # d2 = d^T S^-1 d, S^-1 of the 2x2 in closed form
        d2 = (d[..., 0] ** 2 * S[..., 1, 1] - 2.0 * d[..., 0] * d[..., 1] * S[..., 0, 1]
              + d[..., 1] ** 2 * S[..., 0, 0]) / det
    d2 = np.where(det > 0, d2, np.inf)
    slack = 0.5 * (ext_new[:, None] + ext_lost[None, :])
    dist = np.hypot(d[..., 0], d[..., 1])
    jump = np.hypot(x_born[:, None, 0] - x_seen[None, :, 0],
                    x_born[:, None, 1] - x_seen[None, :, 1])
    since = born[:, None] - t_seen[None, :]
    reach = p.max_obstacle_speed * np.maximum(since, 0.0) + p.gate_distance
    alike = size_alike(ext_new[:, None], ext_lost[None, :], p)
    small = (ext_new[:, None] <= p.large_extent) & (ext_lost[None, :] <= p.large_extent)
    # a lost track is known where it is to within the gate: its predicted position std
    # (largest axis of Pl) no larger than gate_distance
    a, b, c = Pl[..., 0, 0], Pl[..., 0, 1], Pl[..., 1, 1]
    known = 0.5 * (a + c) + np.sqrt(0.25 * (a - c) ** 2 + b * b) <= p.gate_distance ** 2
    ok = ((d2 <= p.gate_chi2) & known & small & (dist <= p.gate_distance + slack)
          & (jump <= reach + slack) & alike & (since > 0))
    return greedy_pairs(ok, d2)
