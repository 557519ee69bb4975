"""Multi-target tracking of the fitted detections: one scan at a time, predict (the filter
bank, ``filters.py``), associate (``association.py``), measure each pair (the extent,
``extent.py``), update, then track life (births, confirmation, deletion, the divergence
guard) and classification (``tracks.py``). Pure: time comes in as arguments.

A missed detection is a predict without update. Tracks are born tentative, confirmed once
``confirm_hits`` of the last ``confirm_window`` scans were hits (M of N: a leg hidden behind
the other for a scan does not restart the count) and deleted after ``delete_misses``
consecutive misses (``tentative_delete_misses`` for tentative ones). A confirmed track hidden behind something
nearer coasts up to ``occluded_max_scans``. A detection much larger than its track that
another confirmed track (left without a detection) also gates, or whose returns cover such
a track's outline, is obstacles merged into one cluster (``merge_ratio``): none is updated
with its centre, all coast. A track whose numbers are not finite or whose position std
exceeds ``max_pos_std`` is deleted before it is published (``stats["diverged"]``). A track
born where a confirmed one just lost its detection continues it with ``continue_tracks``
(off by default; ``tracks.continuations``: same id, confirmed; ``stats["continued"]``).
Free-space evidence (``freespace.py``, given per scan by the core) goes to the track whose
outline its returns are nearest to (``fs_age``: scans since the last).
"""
from __future__ import annotations

from typing import Iterable

import numpy as np

from .association import (AssignResult, absorbed, associate,  # noqa: F401
                          find_merges, merges_of, on_walls)
from .extent import (Measurement, centre_known_radius,  # noqa: F401
                     centres_known_radius, gather_points, measure, measure_boxes, wrap_pi)
from .freespace import MIN_POINTS, attribute
from .arrays import LazyModule
from .filters import FilterBank, H, inv_2x2, make_F, make_Q, model_matrices  # noqa: F401
from .params import TrackParams
from .reid import LostTracks, candidates as reid_candidates, extents, pairs as reid_pairs
from .segmentation import Detections, ScanView
from .tracks import (FS_NEVER, RING_CODES, RING_NAMES, Track, approach,  # noqa: F401
                     births, classify, continuations, diverged, track_dtype)

_tk = LazyModule(f"{__package__}.track_kernel")   # compiled stages (numba), on first use
# the missed tracks' occlusion test without a view (or of an empty one): nothing hidden
_NO_VIEW = ScanView(np.zeros(2), 0.0, 1.0, np.full(1, np.inf), 0.0, False)


class MultiTracker:
    """All tracks of one sensor. ``step(dets, stamp, dt, ...)`` runs one scan."""

    def __init__(self, params: TrackParams):
        self.p = params
        self.bank = FilterBank(params)
        self.M = self.bank.M
        self.dtype = track_dtype(self.M)
        self.tab = np.zeros(0, self.dtype)
        self.tracks: list[Track] = []
        self.next_id = 0
        self.stats = {"born": 0, "deleted": 0, "confirmed": 0, "absorbed": 0, "merged": 0,
                      "diverged": 0, "continued": 0, "reidentified": 0}
        self.lost = LostTracks(params.reid_scans)
        self._stamp = 0.0
        self.moving_merged = np.zeros(0, np.intp)

    def reset(self) -> None:
        self.tab = np.zeros(0, self.dtype)
        self.tracks = []
        self.lost.reset()

    def _relayout(self, keep: np.ndarray | None = None, new: np.ndarray | None = None) -> None:
        """Drop the rows not in ``keep`` (bool mask), append the rows ``new``; rebind the
        Track views."""
        tracks = self.tracks
        if keep is not None:
            self.tab = self.tab[keep]
            tracks = [t for t, k in zip(tracks, keep) if k]
        if new is not None and new.size:
            # one copy into a new table (np.concatenate of structured arrays resolves
            # their dtypes in Python first: about as long as the copy of 30 rows)
            tab = np.empty(self.tab.size + new.size, self.dtype)
            tab[:self.tab.size] = self.tab
            tab[self.tab.size:] = new
            self.tab = tab
        n_old = len(tracks)
        for i, t in enumerate(tracks):
            t.row = i
            t.bind()
        tracks.extend(Track(self, i) for i in range(n_old, self.tab.size))
        self.tracks = tracks

    def predict(self, dt: float) -> None:
        """Mix (imm) and predict every track's models by ``dt`` s."""
        self.bank.predict(self.tab, dt)

    def classify(self) -> None:
        classify(self.tab, self.p)

    def approach(self, robot_pos: np.ndarray, robot_vel: np.ndarray) -> None:
        approach(self.tab, robot_pos, robot_vel, self.p.approach_deadband)

    def confirmed(self) -> Iterable[Track]:
        return (t for t in self.tracks if t.confirmed)

    # ------------------------------------------------------------------ step
    def step(self, dets: Detections, stamp: float, dt: float, robot_pos: np.ndarray,
             robot_vel: np.ndarray, view: "ScanView | None" = None,
             free: "tuple[np.ndarray, np.ndarray, np.ndarray] | None" = None) -> AssignResult:
        """Predict by ``dt`` s, associate, update, manage tracks, classify. ``view`` (the
        scan's ranges): a missed track hidden behind something nearer is occluded, not
        missed (up to ``occluded_max_scans``). ``free``: the free-space evidence of this
        scan (``FreeSpace.evidence``: returns in earlier free space and their tolerance,
        ids of the tracks whose earlier returns are in this scan's free space)."""
        p = self.p
        self._stamp = stamp
        self.predict(dt)
        self.lost.age()
        tab = self.tab
        T = tab.size
        was_confirmed = tab["confirmed"].copy() if p.reid_scans > 0 else None  # reid only
        # the tracks' extent, predicted position, covariance of the unseen extent and how
        # far each can have gone since it was last seen: v_max * time + noise
        ext_t, x_pred, C_t, reach = _tk.gate_inputs(
            tab["score"], tab["radius"], tab["size"], tab["theta"], tab["x"], tab["t_seen"],
            float(p.partial_k), float(p.max_obstacle_speed), float(p.gate_distance),
            float(stamp))
        ext_d = np.maximum(dets.length, dets.width) if dets.k else np.zeros(0)
        # a wall takes only detections on it (not a person walking along it)
        walls = on_walls(tab, dets.centre, dets.R, p.large_extent) if T and dets.k else None
        res = associate(x_pred, tab["P"][:, :2, :2], ext_t, C_t, dets.centre, dets.R, ext_d,
                        p.gate_chi2, p.gate_distance, p.size_ratio_gate, tab["x_seen"], reach,
                        p.size_gate_abs, walls,
                        (tab["xm"], tab["Pm"], self.bank.M if p.gate_modes != "off" else 0,
                         ext_t <= p.large_extent, ext_d <= p.large_extent))
        tab["last_detection"] = -1
        tab["merged"] = False
        tab["age"] += 1
        # without the free-space evidence (no returns given): unknown (-1), nothing vetoed
        tab["fs_age"] = np.minimum(tab["fs_age"] + 1, FS_NEVER) if free is not None else -1
        merged = np.zeros(0, np.intp)
        self.moving_merged = np.zeros(0, np.intp)   # detections: merged clusters of movers
        if res.pairs:
            pr = np.array(res.pairs, np.intp)
            # contiguous (one argument type for the compiled stages)
            rows, js = pr[:, 0].copy(), pr[:, 1].copy()
            started = res.started
            if p.merge_ratio > 0 and T > 1:
                # obstacles merged into one cluster: its centre is none's, all coast
                mg, members, owner = merges_of(tab, res.gated, rows, js, dets, ext_t, ext_d,
                                               x_pred, p.merge_ratio, p.own_k,
                                               held=p.held_surface)
                if mg.any():
                    self.stats["merged"] += int(mg.sum())
                    tab["merged"][rows[mg]] = True
                    tab["merged"][members] = True
                    merged = rows[mg]
                    owner[rows[mg]] = js[mg]
                    # members of clusters no larger than a wall piece follow their
                    # cluster; walls, what merged with one, and every member of a cluster
                    # that holds a static track (its centre is biased by what stands
                    # still: a mover coasts on its velocity) coast
                    g = np.flatnonzero((owner >= 0) & (ext_t <= p.large_extent))
                    g = g[ext_d[owner[g]] <= p.large_extent]
                    holds_static = np.zeros(dets.k, bool)   # clusters owning a static track
                    holds_static[owner[(owner >= 0) & ~tab["moving"]]] = True
                    g = g[~holds_static[owner[g]]]
                    if g.size:
                        self._group_update(g, owner[g], dets)
                    self.moving_merged = js[mg][tab["moving"][rows[mg]]]
                    rows, js, started = rows[~mg], js[~mg], started[~mg]
            tab["last_detection"][rows] = js
            if rows.size:
                self._measure_and_update(rows, js, dets, x_pred[rows], view,
                                         started if p.gate_modes == "restart" else None)
        if free is not None and T:
            # returns in an earlier scan's free space, to the track they are nearest to;
            # earlier returns of a track now in free space: it left that place
            hit = attribute(free[0], free[1], tab, x_pred, p.gate_distance, MIN_POINTS)
            hit |= _tk.in_ids(tab["id"], np.asarray(free[2], np.int64))
            tab["fs_age"][hit] = 0
        ut = np.array(res.unassigned_tracks, np.intp)
        if merged.size:
            ut = np.concatenate([ut, merged])
        if ut.size:
            self._missed(ut, x_pred, ext_t, view)
        # spare detections: part of a large track (a wall cut in two by an occluder)?
        newborn = np.array(res.unassigned_dets, np.intp)
        if newborn.size and T:
            ab = absorbed(tab, dets, newborn, p.large_extent, p.absorb_margin)
            self.stats["absorbed"] += int(ab.sum())
            newborn = newborn[~ab]
        # deletion
        limit = np.where(tab["confirmed"], p.delete_misses, p.tentative_delete_misses)
        keep = tab["misses"] < limit
        lost = ~keep & tab["confirmed"]      # deleted for misses: remembered (reid)
        self.stats["deleted"] += int((~keep).sum())
        new = self._births(dets, newborn, stamp) if newborn.size else None
        if new is not None:
            # a new track's own returns in free space count from its first scan
            new["fs_age"] = -1 if free is None else np.where(
                attribute(free[0], free[1], new, new["x"][:, :2], p.gate_distance, MIN_POINTS),
                0, new["fs_age"])
        # the guard: a diverged track (non-finite, or P beyond max_pos_std^2) is deleted
        # before anything publishes it
        div = keep & diverged(tab, p.max_pos_std)
        if div.any():
            self.stats["diverged"] += int(div.sum())
            keep &= ~div
        if new is not None and p.continue_tracks:
            # a newborn where a confirmed track just lost its detection continues it
            old, nb = continuations(tab, new, x_pred, ext_t, reach, p)
            old, nb = old[keep[old]], nb[keep[old]]
            if old.size:
                self.stats["continued"] += int(old.size)
                new["id"][nb] = tab["id"][old]
                self.stats["confirmed"] += int((~new["confirmed"][nb]).sum())
                new["confirmed"][nb] = True
                keep[old] = False
                lost[old] = False
        if p.reid_scans > 0:                 # re-identification (reid.py)
            lost &= ~div
            if T:
                lost &= ~self._reidentify(tab["confirmed"] & ~was_confirmed, lost, stamp)
            self.lost.add(tab, np.flatnonzero(lost), stamp)
        if new is not None or not keep.all():
            self._relayout(None if keep.all() else keep, new)
        self.classify()
        self.approach(np.asarray(robot_pos, float), np.asarray(robot_vel, float))
        return res

    # ------------------------------------------------------------------ internals
    def _reidentify(self, newly: np.ndarray, dying: np.ndarray, stamp: float) -> np.ndarray:
        """Tracks confirmed this scan (``newly``, T) that are a lost object take its id
        (``reid.py``): the confirmed rows deleted this scan for their misses (``dying``)
        and the remembered deleted ones (a lost track still coasting is not handed over:
        it may be the object, hidden). Returns the rows (T,) whose id was taken."""
        tab = self.tab
        taken = np.zeros(tab.size, bool)
        rows = np.flatnonzero(newly)
        if not rows.size:
            return taken
        live = np.flatnonzero(dying)
        ids, *lost = reid_candidates(tab, live, stamp, self.lost.tab, self.p.accel_std)
        n, l = reid_pairs(tab["x_born"][rows], tab["R_seen"][rows], tab["born"][rows],
                          extents(tab[rows]), *lost, self.p)
        if not n.size:
            return taken
        ids = ids[l]
        tab["id"][rows[n]] = ids
        for r, i in zip(rows[n], ids):
            self.tracks[r].id = int(i)
        from_live = l < live.size
        taken[live[l[from_live]]] = True
        forget = np.ones(self.lost.tab.size, bool)
        forget[l[~from_live] - live.size] = False
        self.lost.drop(forget)
        self.stats["reidentified"] += int(n.size)
        return taken

    def _group_update(self, rows: np.ndarray, js: np.ndarray, dets: Detections) -> None:
        """Tracks ``rows`` inside merged clusters ``js``: each somewhere within its
        cluster, so updated with the cluster's centre and R plus the spread of a point
        over the cluster's extent, ((length^2 + width^2) / 12) I; their shape, extent,
        model probabilities and motion evidence stay (the cluster's centre says nothing
        of them). Before, they coasted on their last velocity and drifted away from the
        cluster (two legs passing each other, a person beside a pillar)."""
        tab = self.tab
        spread = (dets.length[js] ** 2 + dets.width[js] ** 2) / 12.0
        R = dets.R[js] + spread[:, None, None] * np.eye(2)
        z = dets.centre[js]
        keep_llr, keep_mu = tab["llr"][rows].copy(), tab["mu"][rows].copy()
        self.bank.update(tab, rows, z, R, z)
        tab["llr"][rows] = keep_llr
        tab["mu"][rows] = keep_mu
        self.bank.mix(tab, rows)

    def _missed(self, ut: np.ndarray, x_pred: np.ndarray, ext_t: np.ndarray,
                view: "ScanView | None") -> None:
        """Tracks ``ut`` without a detection: x, P stay the prediction; a confirmed one
        hidden behind something nearer (or merged) coasts, the others count a miss
        (``track_kernel.missed_rows``; the numpy version: ``tests/tracking/reference_glue.
        missed``)."""
        p, tab = self.p, self.tab
        has_view = view is not None and view.ranges.size > 0 and view.inc != 0
        v = view if has_view else _NO_VIEW
        _tk.missed_rows(np.ascontiguousarray(ut, np.intp), x_pred, ext_t, tab["merged"],
                        tab["x"], tab["x_last"], tab["hit_streak"], tab["hit_hist"],
                        tab["confirmed"], tab["occluded_scans"], tab["misses"],
                        int(p.occluded_max_scans), has_view, v.ranges, float(v.origin[0]),
                        float(v.origin[1]), float(v.angle0), float(v.inc), float(v.range_max),
                        bool(v.full_circle), float(p.gate_distance),
                        _tk.window_mask(int(p.confirm_window), int(p.confirm_hits)))

    def _births(self, dets: Detections, js: np.ndarray, stamp: float) -> np.ndarray | None:
        """New rows for the spare detections ``js``; a detection whose centre or R is not
        finite, or R beyond max_pos_std^2, starts no track (counted as diverged)."""
        p = self.p
        Rb, zb = dets.R[js], dets.centre[js]
        with np.errstate(invalid="ignore"):
            ok = (np.isfinite(zb).all(axis=1) & np.isfinite(Rb).all(axis=(1, 2))
                  & (np.maximum(Rb[:, 0, 0], Rb[:, 1, 1]) <= p.max_pos_std ** 2))
        self.stats["diverged"] += int((~ok).sum())
        js = js[ok]
        if not js.size:
            return None
        new = births(dets, js, stamp, self.next_id, self.dtype, self.bank.mu0, p)
        self.next_id += js.size
        self.stats["born"] += js.size
        self.stats["confirmed"] += int(new["confirmed"].sum())
        return new

    def _measure_and_update(self, rows: np.ndarray, js: np.ndarray, dets: Detections,
                            xp: np.ndarray, view: "ScanView | None" = None,
                            restart: np.ndarray | None = None) -> None:
        """The measured centre and R of each associated pair (``measure``), then the
        filter update (or the re-anchoring of a track that changed shape). ``restart``
        (per pair): a start the mixture did not foresee (``gate_modes`` restart): the
        velocity from the two-point difference since the track was last seen."""
        p = self.p
        tab = self.tab
        m = measure(tab, rows, js, dets, xp, p, view)
        if np.any(m.shift):
            # move the state with the grown extent (not a measurement of motion)
            tab["xm"][rows, :, :2] += m.shift[:, None, :]
        re = m.reanchor
        if re.any():
            self.bank.reanchor(tab, rows[re], m.z[re], m.R[re])
        up = ~re
        if up.any():
            self.bank.update(tab, rows[up], m.z[up], m.R[up], m.zs[up])
            # the second detection: velocity from the two-point difference, where it is
            # better known than the prior (init_speed_std; a partial view's large R keeps
            # the Kalman update's shrinkage toward 0): (tr R + tr R_1) / dt^2 below
            # 2 init_speed_std^2
            second = _tk.second_rows(up, tab["hits"], tab["t_seen"], tab["R_seen"], rows, m.R,
                                     float(self._stamp), 2.0 * p.init_speed_std ** 2)
            if restart is not None:
                second = second | (restart & up)
            if second.any():
                r2 = rows[second]
                self.bank.two_point(tab, r2, m.z[second], m.R[second],
                                    self._stamp - tab["t_seen"][r2])
        # the track life of the updated: seen now, hits counted, confirmed once
        # confirm_hits of the last confirm_window scans were hits (M of N)
        self.stats["confirmed"] += _tk.commit_rows(
            tab["R_seen"], tab["x"], tab["x_last"], tab["x_seen"], tab["t_seen"], tab["hits"],
            tab["hit_streak"], tab["hit_hist"], tab["misses"], tab["occluded_scans"],
            tab["confirmed"], rows, m.R, float(self._stamp), int(p.confirm_hits),
            int(p.confirm_window))

