"""Scoring the tracker on a recorded bag against hand-made labels (``goanav eval-tracking
--bag FILE --labels FILE``).

Labels file, CSV (header row) or JSON (a list of objects), one row per labelled object and
scan:

    time, id, x, y[, frame]     time: the scan's header stamp, s (the label is matched to
                                the scan nearest in time, within half a scan period);
                                id: the object's identity; x, y: its centre, m; frame:
                                "laser" (default: the scan's frame, moved with the scan's
                                pose) or "world"

The leg_tracker training labels (``bag, scan_index, stamp_s, leg, x_m, y_m``: leg centres
in the laser frame) are read too: the legs of a scan within ``person_dist`` (0.5 m) of each
other are one person (at their mean), and persons are given ids by linking them from scan
to scan (nearest within ``person_dist``).

Figures, per recording and in all, over the confirmed tracks (the published ones, a
person track or a leg's): ``found``: share of labelled objects with a confirmed track
within ``gate`` (0.3 m) of the object (its centre or one of its legs); ``moving_found``:
share of the labelled objects *while they walk* (label speed above ``walk_speed``) with a
confirmed moving track within the gate; ``id_switches``, ``mota``, ``motp`` (m), ``idf1``
(motmetrics, CLEAR MOT and ID measures, match gate ``gate``; a track farther than 3 gates
from every label of its scan is unknown, not false: not counted); ``time_to_moving_s``: per
walking object, from its first label to the first confirmed moving track within the gate
(median and worst over the objects).
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .core import TrackingCore, TrackingParams


@dataclass
class Label:
    time: float              # header stamp of the scan, s (absolute, as in the bag)
    id: int
    x: float                 # m
    y: float
    frame: str = "laser"
    parts: list[tuple[float, float]] = field(default_factory=list)   # legs, m
    scan_index: int | None = None
    bag: str | None = None


class LabelError(ValueError):
    """A labels file that cannot be read (names the file and the field)."""


def load_labels(path: str | Path, person_dist: float = 0.5) -> list[Label]:
    """Labels from a CSV or JSON file (see the module doc)."""
    path = Path(path)
    if not path.exists():
        raise LabelError(f"{path}: no such labels file")
    try:
        rows = json.loads(path.read_text()) if path.suffix == ".json" \
            else list(csv.DictReader(path.open(newline="")))
    except (OSError, json.JSONDecodeError, csv.Error) as exc:
        raise LabelError(f"{path}: cannot read labels: {exc}") from None
    if not isinstance(rows, list) or not rows:
        raise LabelError(f"{path}: no labels")
    keys = set(rows[0])
    try:
        if {"bag", "scan_index", "stamp_s", "x_m", "y_m"} <= keys:
            return _legs_to_people(rows, person_dist)
        out = []
        for r in rows:
            fr = str(r.get("frame") or "laser")
            if fr not in ("laser", "world"):
                raise LabelError(f"{path}: frame {fr!r} (expected laser or world)")
            out.append(Label(float(r["time"]), int(r["id"]), float(r["x"]), float(r["y"]), fr))
        return out
    except KeyError as exc:
        raise LabelError(f"{path}: missing field {exc.args[0]!r} (need time, id, x, y)") from None
    except (TypeError, ValueError) as exc:
        raise LabelError(f"{path}: bad value: {exc}") from None


def _legs_to_people(rows: list[dict], person_dist: float) -> list[Label]:
    """leg_tracker legs (one row per leg) -> persons with linked ids."""
    scans: dict[tuple[str, int], list[dict]] = {}
    for r in rows:
        scans.setdefault((r["bag"], int(r["scan_index"])), []).append(r)
    out: list[Label] = []
    next_id = 0
    last: dict[str, list[Label]] = {}
    for (bag, idx), legs in sorted(scans.items()):
        pts = [(float(r["x_m"]), float(r["y_m"])) for r in legs]
        groups: list[list[tuple[float, float]]] = []
        for p in pts:
            g = next((g for g in groups if math.dist(g[0], p) <= person_dist), None)
            (g.append(p) if g is not None else groups.append([p]))
        prev = last.get(bag, [])
        now = []
        for g in groups:
            c = (float(np.mean([p[0] for p in g])), float(np.mean([p[1] for p in g])))
            near = [q for q in prev if math.dist((q.x, q.y), c) <= person_dist]
            if near and near[0].scan_index is not None and idx - near[0].scan_index <= 10:
                pid = near[0].id
            else:
                pid, next_id = next_id, next_id + 1
            lab = Label(float(legs[0]["stamp_s"]), pid, c[0], c[1], "laser", g, idx, bag)
            now.append(lab)
        out.extend(now)
        last[bag] = now or prev
    return out


def _walking(labels: list[Label], walk_speed: float) -> dict[int, bool]:
    """Per label (by position in the list): is its object walking (speed from the same
    id's neighbouring labels, m/s)?"""
    by_id: dict[int, list[int]] = {}
    for i, lab in enumerate(labels):
        by_id.setdefault(lab.id, []).append(i)
    out = {}
    for ids in by_id.values():
        ids.sort(key=lambda i: labels[i].time)
        for k, i in enumerate(ids):
            a, b = labels[ids[max(0, k - 2)]], labels[ids[min(len(ids) - 1, k + 2)]]
            dt = b.time - a.time
            out[i] = dt > 0 and math.hypot(b.x - a.x, b.y - a.y) / dt > walk_speed
    return out


def evaluate_bag(scans: Iterable, labels: list[Label], t0: float | None = None,
                 params: dict[str, Any] | None = None, gate: float = 0.3,
                 walk_speed: float = 0.3, unknown_k: float = 3.0) -> dict[str, Any]:
    """Run the tracker over ``scans`` (from ``replay.iter_bag_scans``: stamps relative to
    the first scan, ``t0`` its absolute stamp; labels with a ``scan_index`` match by index)
    and score its confirmed tracks against ``labels`` (see the module doc)."""
    import motmetrics as mm

    core = TrackingCore(TrackingParams(**(params or {})))
    by_index: dict[int, list[int]] = {}
    for i, lab in enumerate(labels):
        if lab.scan_index is not None:
            by_index.setdefault(lab.scan_index, []).append(i)
    times = np.array([lab.time for lab in labels]) if labels else np.zeros(0)
    walking = _walking(labels, walk_speed)
    acc = mm.MOTAccumulator(auto_id=True)
    found = moving_found = n = n_walk = 0
    first_seen: dict[int, float] = {}
    first_moving: dict[int, float] = {}
    per_scan = []
    period = None
    last_stamp = None
    for k, scan in enumerate(scans):
        res = core.step(scan)
        if last_stamp is not None:
            period = scan.stamp - last_stamp
        last_stamp = scan.stamp
        if res is None:
            continue
        if by_index or t0 is None:
            sel = by_index.get(k, [])
        else:
            half = 0.5 * (period or 0.1)
            sel = np.flatnonzero(np.abs(times - (t0 + scan.stamp)) <= half).tolist()
        if not sel:
            continue
        c, s = math.cos(scan.pose.theta), math.sin(scan.pose.theta)

        def world(p, fr):
            if fr == "world":
                return p
            return (scan.pose.x + c * p[0] - s * p[1], scan.pose.y + s * p[0] + c * p[1])

        tracks = [o for o in res.obstacles.obstacles if o.confirmed]
        tp = np.array([[o.x, o.y] for o in tracks]).reshape(-1, 2)
        mv = np.array([o.motion == "moving" for o in tracks], bool)
        gt, D = [], []
        row = {"scan": k, "stamp": scan.stamp, "labels": []}
        for i in sel:
            lab = labels[i]
            pts = [world((lab.x, lab.y), lab.frame)] + [world(p, lab.frame) for p in lab.parts]
            d = np.min([np.hypot(*(tp - p).T) for p in pts], axis=0) if len(tp) else np.zeros(0)
            hit = bool((d <= gate).any())
            hit_mv = bool((d[mv] <= gate).any()) if mv.any() else False
            n += 1
            found += hit
            if walking.get(i):
                n_walk += 1
                moving_found += hit_mv
            first_seen.setdefault(lab.id, scan.stamp)
            if hit_mv and walking.get(i):
                first_moving.setdefault(lab.id, scan.stamp)
            gt.append(lab.id)
            D.append(np.where(d <= gate, d, np.nan))
            row["labels"].append({"id": lab.id, "found": hit, "moving_found": hit_mv,
                                  "walking": bool(walking.get(i))})
        # unlabelled tracks are unknown, not false: the MOT figures see the tracks near a
        # label (within ``unknown_k`` gates) only
        Dm = np.array(D).reshape(len(gt), len(tracks))
        near = np.zeros(len(tracks), bool)
        for i in sel:
            lab = labels[i]
            q = world((lab.x, lab.y), lab.frame)
            near |= np.hypot(*(tp - q).T) <= unknown_k * gate if len(tp) else near
        acc.update(gt, [o.id for o, m in zip(tracks, near) if m], Dm[:, near])
        per_scan.append(row)
    mh = mm.metrics.create()
    summ = mh.compute(acc, metrics=["mota", "motp", "idf1", "num_switches"], name="all") \
        if n else None
    ttm = [first_moving[i] - first_seen[i] for i in first_moving]

    def num(v):
        return None if v is None or not math.isfinite(float(v)) else float(v)

    return {
        "labelled": n, "found": found / n if n else None,
        "walking_labelled": n_walk, "moving_found": moving_found / n_walk if n_walk else None,
        "id_switches": int(summ["num_switches"].iloc[0]) if summ is not None else 0,
        "mota": num(summ["mota"].iloc[0]) if summ is not None else None,
        "motp": num(summ["motp"].iloc[0]) if summ is not None else None,   # mean distance, m
        "idf1": num(summ["idf1"].iloc[0]) if summ is not None else None,
        "time_to_moving_s": {"median": float(np.median(ttm)) if ttm else None,
                             "max": float(np.max(ttm)) if ttm else None,
                             "objects": len(ttm)},
        "tracks_born": core.tracker.stats["born"], "per_scan": per_scan,
    }


def combine(results: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The figures over all recordings (weighted by their labels)."""
    n = sum(r["labelled"] for r in results.values())
    nw = sum(r["walking_labelled"] for r in results.values())
    return {
        "labelled": n, "walking_labelled": nw,
        "found": sum((r["found"] or 0) * r["labelled"] for r in results.values()) / n if n else None,
        "moving_found": (sum((r["moving_found"] or 0) * r["walking_labelled"]
                             for r in results.values()) / nw) if nw else None,
        "id_switches": sum(r["id_switches"] for r in results.values()),
    }
