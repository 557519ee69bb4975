"""Legs: the two legs of a walking person merged into one detection before association.

At a low scan rate (4 Hz) a walking leg alternates stance (still) and swing (about twice
the walking speed): between two scans it stays put or jumps about 0.6 m, farther than any
leg track can follow, so each leg gets a new track nearly every scan and the pairing of
leg tracks (``people.py``) never forms. Here the pairing is done on the detections: two
leg-size detections (extent <= ``leg_max``) within ``pair_dist`` of each other are one
detection of a person when

- at least one of them *arrived* this scan: ``min_points`` or more of its returns lie in
  an earlier scan's free space (``freespace.py``: the object came there; a static thing,
  a cylinder of clutter, is never hit where an earlier beam went through), and no
  confirmed leg track follows it (it is outside their association gates, ``follow_chi2``:
  at 7.5-15 Hz a leg moves 0.1-0.2 m a scan and its own track holds; people.py pairs
  such tracks), or
- both fall within the predicted gate of a person track (a track fed such a merged
  detection before): within ``pair_dist`` of its predicted centre, x + v dt,

and neither is on an established static track (confirmed, static, ``static_hits`` hits or
more, centre within ``leg_max`` of the detection's: a post beside a walker stays a post).
The merged detection: centre the mean of the two centres, a circle reaching both legs,
covariance the mean's (R_a + R_b) / 4 plus the spread of a point between the legs,
d d^T / 12 (d = c_a - c_b). Pairs are taken nearest first, each detection once.

Only where leg tracks cannot hold: in a scan longer than ``pair_dist / swing`` (a swinging
leg moves farther between two scans than a person's legs are apart: 4 Hz, not 7.5-15 Hz;
``needed``). Lengths in the data's unit (the settings are metres, converted:
``settings.py``); on by default where the people option is on. Pure, with the set of person-track ids as state.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .extent import cluster_rows
from .segmentation import Clusters, Detections


@dataclass(frozen=True)
class LegParams:
    leg_max: float        # largest leg-size detection extent, length unit
    pair_dist: float      # legs of one person within this of each other, length unit
    min_points: int = 2   # returns in earlier free space that make a detection arrived
    static_hits: int = 8  # a confirmed static track with this many hits is not a leg
    follow_chi2: float = 13.82  # an arrived leg within this gate (the association's,
    #                             gate_chi2) of a confirmed leg track is followed: no merge
    swing: float = 0.0    # a leg's speed in its swing, length unit/s: merge only in scans
    #                       longer than pair_dist / swing (0: at any scan period)


def needed(p: LegParams, dt: float) -> bool:
    """Merge legs in a scan ``dt`` s after the last one: when a swinging leg moves farther
    between two scans than two legs of one person are apart (swing * dt > pair_dist),
    a leg's own track can no longer tell its step from the other leg; at a faster scan
    rate leg tracks hold and people.py pairs them. Always with ``swing`` 0."""
    return p.swing <= 0.0 or p.swing * dt > p.pair_dist


def member(ids: np.ndarray, persons: set[int]) -> np.ndarray:
    """(T,) True for the ids in ``persons`` (a few: faster than np.isin)."""
    return np.array([i in persons for i in ids.tolist()], bool) if persons \
        else np.zeros(ids.size, bool)


def arrived(dets: Detections, free_xy: np.ndarray, min_points: int) -> np.ndarray:
    """(K,) True for the detections with at least ``min_points`` of their returns among
    ``free_xy`` (V, 2), the returns of this scan in an earlier scan's free space (rows of
    ``dets.xy``, copied: compared exactly)."""
    k = dets.k
    if k == 0 or free_xy.shape[0] == 0:
        return np.zeros(k, bool)
    # exact matches of the rows: sorted x, then y at the found places
    order = np.argsort(free_xy[:, 0], kind="stable")
    fx, fy = free_xy[order, 0], free_xy[order, 1]
    x, y = dets.xy[:, 0], dets.xy[:, 1]
    lo, hi = np.searchsorted(fx, x, "left"), np.searchsorted(fx, x, "right")
    hit = hi > lo
    for i in np.flatnonzero(hit & (hi - lo > 1)):   # equal x: any y among them
        hit[i] = bool((fy[lo[i]:hi[i]] == y[i]).any())
    one = np.flatnonzero(hit & (hi - lo == 1))
    hit[one] = fy[lo[one]] == y[one]
    cs = np.concatenate([[0], np.cumsum(hit)])
    s, c = dets.clusters.starts, dets.clusters.counts
    return (cs[s + c] - cs[s]) >= min_points


def on_static(centre: np.ndarray, tab: np.ndarray, dist: float, hits: int) -> np.ndarray:
    """(K,) True for the detection ``centre`` (K, 2) within ``dist`` of an established
    static track of ``tab`` (confirmed, not moving, ``hits`` hits or more)."""
    if centre.shape[0] == 0 or tab.size == 0:
        return np.zeros(centre.shape[0], bool)
    st = tab["confirmed"] & ~tab["moving"] & (tab["hits"] >= hits)
    if not st.any():
        return np.zeros(centre.shape[0], bool)
    x = tab["x"][st, :2]
    d = np.hypot(centre[:, None, 0] - x[None, :, 0], centre[:, None, 1] - x[None, :, 1])
    return (d <= dist).any(axis=1)


def followed(dets: Detections, tab: np.ndarray, persons: set[int], dt: float, leg_max: float,
             chi2: float) -> np.ndarray:
    """(K,) True for the detections within the gate of a confirmed leg-size track that is
    no person track: (z - x - v dt)^T (P + R)^-1 (z - x - v dt) <= ``chi2`` (a leg that
    its own track follows, at a high scan rate: people.py pairs such tracks)."""
    k = dets.k
    if k == 0 or tab.size == 0:
        return np.zeros(k, bool)
    ext = np.where(tab["score"] > 0, 2.0 * tab["radius"], tab["size"][:, 0])
    ok = tab["confirmed"] & (ext <= leg_max)
    if persons:
        ok &= ~member(tab["id"], persons)
    if not ok.any():
        return np.zeros(k, bool)
    x = tab["x"][ok]
    e = dets.centre[:, None, :] - (x[None, :, :2] + dt * x[None, :, 2:4])     # (K, T, 2)
    S = tab["P"][ok][None, :, :2, :2] + dets.R[:, None]                      # (K, T, 2, 2)
    det = S[..., 0, 0] * S[..., 1, 1] - S[..., 0, 1] * S[..., 1, 0]
    d2 = (S[..., 1, 1] * e[..., 0] ** 2 - 2.0 * S[..., 0, 1] * e[..., 0] * e[..., 1]
          + S[..., 0, 0] * e[..., 1] ** 2) / np.where(det > 0, det, np.inf)
    return (d2 <= chi2).any(axis=1)


def person_gates(centre: np.ndarray, tab: np.ndarray, persons: set[int], dt: float,
                 dist: float) -> np.ndarray:
    """(K,) index of the person track (``tab`` row) whose predicted centre x + v dt is
    nearest the detection ``centre`` (K, 2) within ``dist``, -1 for none."""
    out = np.full(centre.shape[0], -1, np.intp)
    if centre.shape[0] == 0 or tab.size == 0 or not persons:
        return out
    rows = np.flatnonzero(member(tab["id"], persons))
    if rows.size == 0:
        return out
    xp = tab["x"][rows, :2] + dt * tab["x"][rows, 2:4]
    d = np.hypot(centre[:, None, 0] - xp[None, :, 0], centre[:, None, 1] - xp[None, :, 1])
    best = np.argmin(d, axis=1)
    ok = d[np.arange(centre.shape[0]), best] <= dist
    out[ok] = rows[best[ok]]
    return out


def leg_pairs(dets: Detections, come: np.ndarray, gate: np.ndarray, excluded: np.ndarray,
              p: LegParams) -> list[tuple[int, int]]:
    """Pairs (a, b) of detections that are one person: leg-size, within ``pair_dist``,
    one arrived (``come``) or both in the same person gate (``gate``), neither
    ``excluded``; nearest first, each detection once."""
    ext = np.maximum(dets.length, dets.width)
    leg = np.flatnonzero((ext <= p.leg_max) & ~excluded)
    if leg.size < 2:
        return []
    c = dets.centre[leg]
    d = np.hypot(c[:, None, 0] - c[None, :, 0], c[:, None, 1] - c[None, :, 1])
    iu, ju = np.triu_indices(leg.size, 1)
    a, b = leg[iu], leg[ju]
    ok = (d[iu, ju] <= p.pair_dist) & (come[a] | come[b] | ((gate[a] >= 0) & (gate[a] == gate[b])))
    order = np.flatnonzero(ok)[np.argsort(d[iu, ju][ok], kind="stable")]
    used = np.zeros(dets.k, bool)
    out = []
    for k in order:
        i, j = int(a[k]), int(b[k])
        if not used[i] and not used[j]:
            used[i] = used[j] = True
            out.append((i, j))
    return out


def lone_legs(dets: Detections, gate: np.ndarray, pairs: list[tuple[int, int]],
              tab: np.ndarray, leg_max: float) -> Detections:
    """The detections with the R of each lone leg (leg-size, in a person track's gate,
    in no pair: the other leg hidden or not seen apart) grown by where the person's
    centre can be, on a circle of radius rho = r_person - r_leg about the leg:
    R += (rho^2 / 2) I (a leg is not the person's centre)."""
    lone = (gate >= 0) & (np.maximum(dets.length, dets.width) <= leg_max)
    for a, b in pairs:
        lone[a] = lone[b] = False
    if not lone.any():
        return dets
    rho = np.maximum(tab["radius"][gate[lone]] - dets.radius[lone], 0.0)
    R = dets.R.copy()
    R[lone] += (0.5 * rho ** 2)[:, None, None] * np.eye(2)
    sigma = dets.sigma.copy()
    sigma[lone] = np.sqrt(sigma[lone] ** 2 + 0.5 * rho ** 2)
    return replace(dets, R=R, sigma=sigma)


def merge(dets: Detections, pairs: list[tuple[int, int]]) -> tuple[Detections, np.ndarray]:
    """The detections with each pair (a, b) replaced by one (appended after the others,
    in the order of ``pairs``), and ``src`` (K,): the new index of each old detection."""
    k = dets.k
    if not pairs:
        return dets, np.arange(k)
    pr = np.array(pairs, np.intp)
    a, b = pr[:, 0], pr[:, 1]
    keep = np.ones(k, bool)
    keep[a] = keep[b] = False
    kept = np.flatnonzero(keep)
    n_new = kept.size + pr.shape[0]
    src = np.empty(k, np.intp)
    src[kept] = np.arange(kept.size)
    src[a] = src[b] = kept.size + np.arange(pr.shape[0])
    ca, cb = dets.centre[a], dets.centre[b]
    centre = 0.5 * (ca + cb)
    dd = ca - cb
    reach = np.maximum(np.hypot(*(ca - centre).T) + 0.5 * np.maximum(dets.length[a], dets.width[a]),
                       np.hypot(*(cb - centre).T) + 0.5 * np.maximum(dets.length[b], dets.width[b]))
    R = 0.25 * (dets.R[a] + dets.R[b]) + dd[:, :, None] * dd[:, None, :] / 12.0

    def cat(arr, new):
        return np.concatenate([arr[kept], new])

    # the points: kept clusters, then each pair's two clusters, cluster by cluster
    c = dets.clusters.counts
    seq = np.concatenate([kept, pr.reshape(-1)])          # source clusters in the new order
    rows = cluster_rows(dets, seq)
    counts = np.concatenate([c[kept], c[a] + c[b]]).astype(np.intp)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
    label = np.repeat(np.arange(n_new), counts)
    order = dets.clusters.order[rows] if dets.clusters.order.size == dets.xy.shape[0] else rows
    clusters = Clusters(order=order, starts=starts, counts=counts, label=label)
    out = Detections(
        centre=cat(dets.centre, centre), is_circle=cat(dets.is_circle, np.ones(len(pairs), bool)),
        radius=cat(dets.radius, reach), length=cat(dets.length, 2.0 * reach),
        width=cat(dets.width, 2.0 * reach), theta=cat(dets.theta, np.zeros(len(pairs))),
        rms=cat(dets.rms, np.maximum(dets.rms[a], dets.rms[b])),
        n=cat(dets.n, dets.n[a] + dets.n[b]),
        range=cat(dets.range, 0.5 * (dets.range[a] + dets.range[b])),
        nearest=cat(dets.nearest, np.minimum(dets.nearest[a], dets.nearest[b])),
        R=cat(dets.R, R), clusters=clusters, xy=dets.xy[rows], origin=dets.origin,
        sigma=cat(dets.sigma, np.sqrt(np.maximum(R[:, 0, 0], R[:, 1, 1]))),
        occluded=cat(dets.occluded, dets.occluded[a] | dets.occluded[b]),
        R_occ=cat(dets.R_occ, 0.25 * (dets.R_occ[a] + dets.R_occ[b])))
    return out, src


@dataclass
class Legs:
    """The leg merge of one sensor; ``persons``: ids of the tracks fed a merged detection."""

    p: LegParams
    persons: set[int] = field(default_factory=set)
    _merged: np.ndarray = field(default_factory=lambda: np.zeros(0, np.intp))

    def reset(self) -> None:
        self.persons.clear()
        self._merged = np.zeros(0, np.intp)

    def step(self, dets: Detections, free: tuple | None, tab: np.ndarray, dt: float
             ) -> tuple[Detections, np.ndarray]:
        """This scan's detections with each walking person's two legs merged, and ``src``
        (K,): the new index of each old detection. ``free``: the free-space evidence of
        this scan (``FreeSpace.evidence``; None: no arrivals); ``tab``: the track table
        before this scan's step (its ``last_detection`` the previous scan's)."""
        p = self.p
        self._note_persons(tab)
        self._merged = np.zeros(0, np.intp)
        if not needed(p, dt) or not (np.maximum(dets.length, dets.width) <= p.leg_max).any():
            return dets, np.arange(dets.k)          # leg tracks hold, or no leg-size detection
        come = (arrived(dets, free[0], p.min_points) if free is not None
                else np.zeros(dets.k, bool))
        if p.follow_chi2 > 0 and come.any():
            come &= ~followed(dets, tab, self.persons, dt, p.leg_max, p.follow_chi2)
        gate = person_gates(dets.centre, tab, self.persons, dt, p.pair_dist)
        excluded = on_static(dets.centre, tab[~member(tab["id"], self.persons)]
                             if self.persons else tab, p.leg_max, p.static_hits)
        pairs = leg_pairs(dets, come, gate, excluded, p)
        dets = lone_legs(dets, gate, pairs, tab, p.leg_max)
        out, src = merge(dets, pairs)
        self._merged = np.arange(out.k - len(pairs), out.k)
        return out, src

    def _note_persons(self, tab: np.ndarray) -> None:
        """The tracks fed last scan's merged detections become person tracks; gone
        tracks are forgotten."""
        alive = set(tab["id"].tolist())
        if self._merged.size and tab.size:
            fed = tab["last_detection"] >= int(self._merged[0])   # merged ones come last
            self.persons.update(tab["id"][fed].tolist())
        self.persons &= alive
