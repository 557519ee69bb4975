"""The filter bank's modes (``filters.py``): a mover that stops, turns, reverses or starts
again is followed, in the paper's cm scale and in metres, with the default settings."""
from __future__ import annotations

import numpy as np
import pytest

from services.tracking.core import TrackingParams
from services.tracking.filters import initial_mu, transition_matrix
from services.tracking.tracker import MultiTracker
from shared.seeding import stream_rng

from .synth import circle_detections

# robot radius, max speed (length unit, /s), scan period (s), unit: the paper's robot in
# cm at 10 Hz, a person-sized robot in metres at 4 Hz (crowd-crossing)
SCENES = {"cm": (1.5, 5.0, 0.1, "cm"), "m": (0.3, 1.0, 0.25, "m")}


def track_params(scene: str, **kw):
    r, v, _, unit = SCENES[scene]
    return TrackingParams(robot_radius=r, robot_max_speed=v, **kw).resolved(unit)[0].track_params()


def follow(scene: str, path, seed: int = 1, **kw) -> list[np.ndarray]:
    """The published velocity (the filter's if moving, else 0, as ``core`` publishes it)
    of the one track of a disc of the robot's size moving along ``path`` (one centre per
    scan), measured with noise of 0.1 radius."""
    r, _, dt, _ = SCENES[scene]
    mt = MultiTracker(track_params(scene, **kw))
    rng = stream_rng(seed, "test.filters")
    out = []
    for k, c in enumerate(path):
        z = np.asarray(c, float) + 0.1 * r * rng.standard_normal(2)
        mt.step(circle_detections([z], r, 0.1 * r), k * dt, dt if k else 0.0,
                np.zeros(2), np.zeros(2))
        assert len(mt.tracks) == 1
        t = mt.tracks[0]
        out.append(np.array(t.vel) if t.moving else np.zeros(2))
    return out


def walk(scene: str, stop_at: int, scans: int, start_at: int | None = None) -> tuple:
    """A straight walk at 0.8 of the robot's speed along x that stands still from scan
    ``stop_at`` to ``start_at`` (then walks on): (centres, speed)."""
    r, vmax, dt, _ = SCENES[scene]
    v = 0.8 * vmax
    p0 = np.array([10.0 * r, 5.0 * r])
    s, path = 0.0, []
    for k in range(scans):
        if k and not (stop_at < k <= (start_at if start_at is not None else scans)):
            s += v * dt
        path.append(p0 + [s, 0.0])
    return path, v


def scans_to_still(vel, v: float, stop_at: int) -> int:
    """Scans after the stop until the published speed is below 10 % of the walking speed."""
    for n, w in enumerate(vel[stop_at + 1:], 1):
        if np.hypot(*w) < 0.1 * v:
            return n
    return len(vel)


@pytest.mark.parametrize("scene", SCENES)
def test_a_mover_that_stops_is_still_within_three_scans(scene):
    path, v = walk(scene, stop_at=30, scans=45)
    for seed in range(3):
        vel = follow(scene, path, seed)
        assert np.hypot(*(vel[30] - [v, 0.0])) < 0.3 * v        # it was followed walking
        n = scans_to_still(vel, v, 30)
        assert n <= 3, (scene, seed, n)
        # without the stop mode the motion models take longer
        assert scans_to_still(follow(scene, path, seed, stop_model=False), v, 30) > n


@pytest.mark.parametrize("scene", SCENES)
def test_a_stopped_mover_that_starts_again_is_followed(scene):
    path, v = walk(scene, stop_at=20, scans=50, start_at=30)
    vel = follow(scene, path)
    assert scans_to_still(vel, v, 20) <= 3
    err = [np.hypot(*(w - [v, 0.0])) / v for w in vel[31:]]
    assert min(err[:4]) < 0.3, (scene, np.round(err, 2))     # followed within 4 scans
    assert max(err[8:]) < 0.3, (scene, np.round(err, 2))


@pytest.mark.parametrize("scene", SCENES)
def test_a_turning_mover_is_followed(scene):
    """An orbit of 8 radii at 0.8 of the robot's speed: the velocity error stays a small
    share of the speed, with the stop mode as without it."""
    r, vmax, dt, _ = SCENES[scene]
    v, R = 0.8 * vmax, 8.0 * r
    w = v / R
    ang = w * dt * np.arange(80)
    path = np.c_[20 * r + R * np.cos(ang), 20 * r + R * np.sin(ang)]
    true = v * np.c_[-np.sin(ang), np.cos(ang)]
    for stop in (True, False):
        err = [np.hypot(*(a - b)) / v for a, b in zip(follow(scene, path, stop_model=stop), true)]
        assert np.mean(err[20:]) < 0.2, (scene, stop, np.mean(err[20:]))


@pytest.mark.parametrize("scene", SCENES)
def test_a_reversal_is_followed_as_fast_as_without_the_stop_mode(scene):
    """A patrol reversing instantly passes through a stop: the motion models take the
    start's velocity spread, so the reversal is followed as soon as without the mode."""
    r, vmax, dt, _ = SCENES[scene]
    # 0.8 and 0.5 of the robot's speed (in metres at 4 Hz a faster reversal leaves the gate)
    v = {"cm": 0.8, "m": 0.5}[scene] * vmax
    xs = np.cumsum([v * dt if k < 30 else -v * dt for k in range(36)])
    path = np.c_[10 * r + xs, np.full(36, 5 * r)]

    def error(stop: bool) -> float:
        return float(np.mean([np.hypot(*(follow(scene, path, s, stop_model=stop)[-1] - [-v, 0]))
                              for s in range(4)]))
    assert error(True) < 1.2 * error(False) + 0.05 * v


def _walker_and_standing(scene: str, scans: int, **kw):
    """A walker and a standing disc, ``scans`` scans: their tracks (walker first)."""
    r, vmax, dt, _ = SCENES[scene]
    mt = MultiTracker(track_params(scene, **kw))
    rng = stream_rng(5, "test.filters.lr")
    path, v = walk(scene, stop_at=10 ** 6, scans=scans)
    for k, c in enumerate(path):
        n = 0.1 * r * rng.standard_normal((2, 2))
        z = [np.asarray(c) + n[0], np.array([40.0 * r, 40.0 * r]) + n[1]]
        mt.step(circle_detections(z, r, 0.1 * r), k * dt, dt if k else 0.0,
                np.zeros(2), np.zeros(2))
    return sorted(mt.tracks, key=lambda t: t.pos[0]), v


@pytest.mark.parametrize("scene", SCENES)
def test_a_straight_walk_stays_moving_and_a_standing_disc_static(scene):
    """The lr test weighs the motion models alone against the static filter: the stop
    mode does not make a standing obstacle look like a mover (its static evidence grows at
    least as fast as without the mode; counted in the motion likelihood, it would grow at
    about half the rate), nor a walker like a stop."""
    (walker, still), v = _walker_and_standing(scene, 40)
    assert walker.moving and walker.llr > 0 and np.hypot(*(walker.vel - [v, 0])) < 0.2 * v
    assert not still.moving and still.llr < 0
    on = _walker_and_standing(scene, 12)[0][1].llr
    off = _walker_and_standing(scene, 12, stop_model=False)[0][1].llr
    assert on < -5.0 and on <= off + 0.5, (on, off)


@pytest.mark.parametrize("model", ("imm", "imm-ct"))
def test_the_mode_transitions_are_a_markov_chain_with_the_stop_mode(model):
    p = track_params("cm", motion_model=model)
    Pi, mu0 = transition_matrix(p), initial_mu(p)
    assert Pi.shape == (p.models, p.models) == (p.moving_models + 1,) * 2
    np.testing.assert_allclose(Pi.sum(axis=1), 1.0)
    assert (Pi >= 0).all()
    np.testing.assert_allclose(Pi[:-1, -1], p.p_stop)         # every motion may stop
    assert Pi[-1, 0] == p.p_start and Pi[-1, -1] == 1.0 - p.p_start
    assert mu0.shape == (p.models,) and mu0.sum() == pytest.approx(1.0)
    off = track_params("cm", motion_model=model, stop_model=False)
    assert transition_matrix(off).shape == (off.moving_models,) * 2
    # cv stays one filter
    assert track_params("cm", motion_model="cv").models == 1
