"""eval-tracking on a real recording with labels: the figures it reports are those of a
hand count over the same scans."""
from __future__ import annotations

import math

import pytest

from services.tracking.core import TrackingCore, TrackingParams
from services.tracking.labels import evaluate_bag, load_labels
from services.tracking.replay import iter_bag_scans
from tests.conftest import DATA

TRAIN = DATA / "leg_tracker_training"
BAG = "positive_2.bag"
pytestmark = pytest.mark.skipif(not (TRAIN / BAG).exists(), reason=(
    f"leg_tracker_training not found under {DATA} (set GOANAV_DATA to the data directory)"))


def test_labels_of_the_training_set_are_people_with_ids():
    labels = load_labels(TRAIN / "legs.csv")
    assert len({(lab.bag, lab.scan_index) for lab in labels}) == 1204
    assert sum(len(lab.parts) for lab in labels) == 1852
    assert all(math.dist(lab.parts[0], lab.parts[-1]) <= 0.5 for lab in labels)


def test_the_figures_are_those_of_a_hand_count(tmp_path):
    labels = [lab for lab in load_labels(TRAIN / "legs.csv") if lab.bag == BAG]
    res = evaluate_bag(iter_bag_scans(TRAIN / BAG, "right_scan"), labels)
    rows = res["per_scan"]
    n = sum(len(r["labels"]) for r in rows)
    assert n == res["labelled"] == len(labels)
    assert res["found"] == pytest.approx(sum(x["found"] for r in rows for x in r["labels"]) / n)
    walking = [x for r in rows for x in r["labels"] if x["walking"]]
    assert res["moving_found"] == pytest.approx(sum(x["moving_found"] for x in walking) / len(walking))
    # the hand count: the same tracker, a few labelled scans checked one by one
    by_scan = {}
    for lab in labels:
        by_scan.setdefault(lab.scan_index, []).append(lab)
    check = sorted(by_scan)[::15]
    core = TrackingCore(TrackingParams())
    counted = {}
    for k, scan in enumerate(iter_bag_scans(TRAIN / BAG, "right_scan")):
        ol = core.step(scan).obstacles
        if k in check:
            conf = [o for o in ol.obstacles if o.confirmed]
            counted[k] = [any(min(math.dist((o.x, o.y), p) for p in [(lab.x, lab.y), *lab.parts])
                              <= 0.3 for o in conf) for lab in by_scan[k]]
    reported = {r["scan"]: [x["found"] for x in r["labels"]] for r in rows if r["scan"] in check}
    assert reported == counted and len(counted) >= 5
    assert 0.0 <= res["mota"] <= 1.0 and 0.0 < res["motp"] <= 0.3 and res["id_switches"] >= 0
