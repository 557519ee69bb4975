"""``gate_modes``: the association's Mahalanobis gate of an IMM is the largest of its
model-conditioned regions, not only the mixture's. A leg or person that has stood long
(its track's mixture tight, mostly the stop mode) and steps off keeps its track: the
constant-velocity mode, mixed from the stop mode's start (velocity std init_speed_std),
foresees the first step, so the track is moving at once instead of being published
standing while a new tentative track forms beside it."""
import numpy as np
import pytest

from services.tracking.tracker import MultiTracker
from shared.units import from_metres
from tests.tracking.test_tracker import dets_at, leg_params


def step_off(unit: str, dt: float, speed_m_s: float, **kw) -> list[list[tuple]]:
    """A leg (radius 0.05 m) standing 10 scans, then walking along +x at ``speed_m_s``;
    per scan after the first step: (id, confirmed, vx in m/s, moving) of every track."""
    m = lambda v: from_metres(v, unit)  # noqa: E731
    mt = MultiTracker(leg_params(unit, **kw))
    xs = [m(2.0)] * 10 + [m(2.0) + m(speed_m_s * dt) * i for i in range(1, 5)]
    out = []
    for k, x in enumerate(xs):
        d = dets_at([[x, m(1.0)]], radius=m(0.05), std=m(0.01))
        mt.step(d, dt * k, dt if k else 0.0, np.zeros(2), np.zeros(2))
        if k >= 10:
            out.append([(t.id, t.confirmed, float(t.vel[0]) / m(1.0), t.moving)
                        for t in mt.tracks])
    return out


@pytest.mark.parametrize("unit", ["m", "cm"])
@pytest.mark.parametrize("dt, speed", [(0.1, 2.5), (0.25, 2.2), (0.1333, 2.5)])
def test_a_standing_leg_that_steps_off_keeps_its_track_and_moves_at_once(unit, dt, speed):
    on = step_off(unit, dt, speed, gate_modes="gate")
    for tracks in on:
        assert len(tracks) == 1 and tracks[0][0] == 0 and tracks[0][1]   # one track, its id
    assert on[0][0][3] and on[0][0][2] == pytest.approx(speed, rel=0.1)  # moving at once
    # off: the step is outside the mixture's gate; the standing track stays (published
    # at rest) and a new tentative track is born on the leg
    off = step_off(unit, dt, speed, gate_modes="off")
    ids = {t[0]: t for t in off[0]}
    assert set(ids) == {0, 1} and not ids[0][3] and not ids[1][1]
    assert abs(off[-1][0][2]) < 0.05 * speed


@pytest.mark.parametrize("unit", ["m", "cm"])
def test_a_standing_leg_far_from_a_detection_does_not_take_it(unit):
    """The mode gate is still a gate: a detection beyond the start's reach
    (init_speed_std dt times the gate's sigma count) is another object."""
    m = lambda v: from_metres(v, unit)  # noqa: E731
    mt = MultiTracker(leg_params(unit, gate_modes="gate"))
    for k in range(10):
        mt.step(dets_at([[m(2.0), m(1.0)]], radius=m(0.05), std=m(0.01)), 0.1 * k,
                0.1 if k else 0.0, np.zeros(2), np.zeros(2))
    mt.step(dets_at([[m(2.45), m(1.0)]], radius=m(0.05), std=m(0.01)), 1.0, 0.1,
            np.zeros(2), np.zeros(2))
    assert sorted((t.id, t.confirmed) for t in mt.tracks) == [(0, True), (1, False)]


@pytest.mark.parametrize("unit", ["m", "cm"])
def test_restart_gives_a_started_pair_the_two_point_velocity(unit):
    """``restart``: the pair of the first step gets the two-point difference since the
    track was last seen (a newborn's second-detection velocity), not the Kalman update's
    blend; ``gate`` the update's."""
    dt, speed = 0.1, 2.5
    rs = step_off(unit, dt, speed, gate_modes="restart")
    assert len(rs[0]) == 1 and rs[0][0][0] == 0 and rs[0][0][3]
    assert rs[0][0][2] == pytest.approx(speed, rel=1e-6)
    gt = step_off(unit, dt, speed, gate_modes="gate")
    assert gt[0][0][2] != pytest.approx(speed, rel=1e-6)
