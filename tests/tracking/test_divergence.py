"""No NaN / inf / runaway covariance reaches an ObstacleList: the degenerate circle fit
(three collinear returns), the diverged-track guard and the full pipeline case that
crashed (dynamic45, seed 0: a new track's P ~ 1e18, then NaN at step 111)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.tracking.core import TrackingCore, TrackingParams
from services.tracking.segmentation import (Clusters, cluster_points, detect, fit_circles,
                                            scan_points)
from services.tracking.tracker import MultiTracker, diverged

from .synth import Box, circle_detections, make_scan, cm_params

P = cm_params()
TP = P.track_params()

# three returns of a flat box face seen at ~23 length units in dynamic45 (seed 0): exactly
# collinear, the Kasa system singular; the first fallback gave them a radius of 1e9
FACE = np.array([[18.90812265239146, 7.964506354483323], [19.37144567083487, 8.020824279544993],
                 [19.82862336667307, 8.076395227219002]])


def one_cluster(n: int) -> Clusters:
    z = np.zeros(1, np.intp)
    return Clusters(order=np.arange(n), starts=z, counts=np.array([n]), label=np.zeros(n, np.intp))


def test_degenerate_circle_fit_stays_the_size_of_its_points():
    span = np.hypot(*(FACE[-1] - FACE[0]))
    c, r, rms = fit_circles(FACE, one_cluster(3))
    assert np.all(np.isfinite(c)) and np.isfinite(r[0]) and np.isfinite(rms[0])
    assert r[0] <= span and rms[0] <= span
    # two points: the same fallback
    c2, r2, rms2 = fit_circles(FACE[:2], one_cluster(2))
    assert r2[0] <= span and rms2[0] <= span
    # a proper arc is unaffected: three points of a circle of radius 2 about (5, 5)
    a = np.array([0.3, 0.8, 1.3])
    arc = np.stack([5 + 2 * np.cos(a), 5 + 2 * np.sin(a)], axis=1)
    c3, r3, rms3 = fit_circles(arc, one_cluster(3))
    np.testing.assert_allclose(c3[0], [5, 5], atol=1e-9)
    assert abs(r3[0] - 2.0) < 1e-9 and rms3[0] < 1e-9


def test_three_collinear_returns_give_a_sane_detection_and_track():
    # a box face 22 away, 1 wide, seen by a 1-degree laser: three collinear returns
    scan = make_scan([Box(22.0, 0.1, 0.6, 1.0)], beams=360)
    pts = scan_points(scan)
    cl = cluster_points(pts, P.seg_gap, math.radians(P.seg_lambda_deg), P.range_noise,
                        P.range_noise_abs, P.seg_noise_k, P.min_points)
    assert cl.counts.tolist() == [3]
    d = detect(pts, cl, P.fit_params())
    span = np.hypot(*(d.points_of(0)[-1] - d.points_of(0)[0]))
    # sigma = abs + frac * range + rms_k * rms, the rms bounded by the span
    bound = P.meas_std_abs + P.meas_std_frac * d.range[0] + P.meas_rms_k * span
    assert 0 < d.sigma[0] <= bound
    assert np.all(np.isfinite(d.R)) and d.R[0, 0, 0] <= bound ** 2 + 1e-12
    assert d.radius[0] < P.max_radius
    core = TrackingCore(cm_params(publish_tentative=True))
    res = core.step(scan)
    (o,) = res.obstacles.obstacles
    assert o.pos_cov[0] <= bound ** 2 + 1e-12 and o.pos_cov[3] <= bound ** 2 + 1e-12
    assert core.tracker.stats["diverged"] == 0


def _two_tracks() -> MultiTracker:
    mt = MultiTracker(TP)
    for k in range(5):
        mt.step(circle_detections([(5.0, 0.0), (0.0, 8.0)]), 0.1 * k, 0.1 if k else 0.0,
                np.zeros(2), np.zeros(2))
    assert len(mt.tracks) == 2 and all(t.confirmed for t in mt.tracks)
    return mt


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_track_with_a_non_finite_covariance_is_deleted_and_counted():
    mt = _two_tracks()
    bad = mt.tracks[0].id
    mt.tab["Pm"][0, 0, 0, 0] = np.nan          # one model of the bank went NaN
    mt.bank.mix(mt.tab, np.array([0]))
    assert diverged(mt.tab, TP.max_pos_std).tolist() == [True, False]
    mt.step(circle_detections([(5.0, 0.0), (0.0, 8.0)]), 0.5, 0.1, np.zeros(2), np.zeros(2))
    assert mt.stats["diverged"] == 1
    assert bad not in [t.id for t in mt.tracks]
    assert np.all(np.isfinite(mt.tab["P"])) and np.all(np.isfinite(mt.tab["x"]))
    # its detection starts a new track; the other track is untouched
    assert len(mt.tracks) == 2 and mt.tracks[0].hits == 6


def test_position_variance_beyond_the_bound_is_divergence():
    p = cm_params().track_params()
    assert math.isfinite(p.max_pos_std)
    mt = _two_tracks()
    mt.tab["P"][1, 1, 1] = mt.tab["Pm"][1, :, 1, 1] = (1.01 * p.max_pos_std) ** 2
    assert diverged(mt.tab, p.max_pos_std).tolist() == [False, True]
    assert not diverged(mt.tab, 1.02 * p.max_pos_std).any()
    # a detection whose R is already beyond the bound does not start a track
    huge = circle_detections([(-6.0, -6.0)], std=1e9)
    mt = MultiTracker(p)
    mt.step(huge, 0.0, 0.0, np.zeros(2), np.zeros(2))
    assert len(mt.tracks) == 0 and mt.stats["diverged"] == 1 and mt.stats["born"] == 0


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the poisoned row, on purpose
def test_the_core_never_publishes_a_diverged_track():
    core = TrackingCore(cm_params())
    scans = [make_scan([Box(8.0, 2.0, 3.0, 2.0)], stamp=0.1 * k, seq=k) for k in range(6)]
    for s in scans[:5]:
        core.step(s)
    assert len(core.tracker.tracks) == 1
    core.tracker.tab["xm"][0, :, 0] = np.inf
    core.tracker.tab["x"][0, 0] = np.inf
    res = core.step(scans[5])                   # would be a pydantic error without the guard
    assert core.tracker.stats["diverged"] == 1
    for o in res.obstacles.obstacles:
        assert all(math.isfinite(v) for v in (o.x, o.y, o.vx, o.vy, *o.pos_cov, *o.vel_cov))


def test_dynamic45_seed0_runs_to_an_outcome_with_finite_covariances(monkeypatch):
    """The episode that crashed at step 111 (P ~ 1e18, then NaN, refused by
    TrackedObstacle): it must end with an outcome, every published covariance finite and
    within the bound."""
    from services import compose
    from tests.conftest import SCENARIOS

    seen = {"lists": 0, "obstacles": 0, "worst": 0.0}
    cores = []
    orig = TrackingCore._obstacle_list

    def checked(self, scan, geo=None):
        if self not in cores:
            cores.append(self)
        ol = orig(self, scan, geo)
        seen["lists"] += 1
        for o in ol.obstacles:
            vals = (o.x, o.y, o.vx, o.vy, o.radius, *o.pos_cov, *o.vel_cov)
            assert all(math.isfinite(v) for v in vals), o
            seen["obstacles"] += 1
            seen["worst"] = max(seen["worst"], o.pos_cov[0], o.pos_cov[3])
        return ol

    monkeypatch.setattr(TrackingCore, "_obstacle_list", checked)
    from shared.scenario import load_scenario

    # the first 15 s (150 steps) hold the step that crashed; the rest adds nothing here
    sc = load_scenario(SCENARIOS / "dynamic45.yaml").model_copy(update={"time_limit": 15.0})
    ep = compose.run_episode(sc, seed=0)
    assert ep.outcome is not None
    assert ep.result["outcome"] in {"success", "collision", "timeout", "blocked"}
    assert ep.result["steps"] > 111
    assert seen["lists"] > 111 and seen["obstacles"] > 0
    (core,) = cores
    assert seen["worst"] <= core.tracker.p.max_pos_std ** 2
