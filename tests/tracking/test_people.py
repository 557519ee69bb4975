"""The two legs of a walking person (metres, a real laser's view) become one moving
person track with the person's centre and velocity; two people walking past each other
are never one track."""
from __future__ import annotations

import math

import numpy as np

from services.tracking.core import TrackingCore, TrackingParams
from shared.seeding import stream_rng

from .synth import Circle, make_scan

LEG_R, GAIT_HZ, STRIDE = 0.05, 1.0, 0.15    # m, Hz, m: each leg swings +-STRIDE about the body


def legs(body, v, t, phase=0.0):
    """The two legs of a person at ``body`` walking with velocity ``v`` (m/s) at time t."""
    sp = math.hypot(*v)
    ux, uy = v[0] / sp, v[1] / sp
    out = []
    for side, ph in ((1.0, phase), (-1.0, phase + math.pi)):
        s = STRIDE * math.sin(2 * math.pi * GAIT_HZ * t + ph)
        out.append(Circle(body[0] + s * ux - side * 0.1 * uy, body[1] + s * uy + side * 0.1 * ux,
                          LEG_R))
    return out


def walk(people, scans=30, seed=1):
    """Scans of people [(start, velocity)] seen by a laser at the origin (10 Hz, 512 beams
    over 180 degrees, 1 cm noise) through a TrackingCore with the default settings."""
    core = TrackingCore(TrackingParams())
    rng = stream_rng(seed, "test.people")
    out = []
    for k in range(scans):
        t = 0.1 * k
        bodies = [(s[0] + v[0] * t, s[1] + v[1] * t) for s, v in people]
        shapes = [c for (s, v), b in zip(people, bodies) for c in legs(b, v, t, phase=s[0])]
        scan = make_scan(shapes, stamp=t, seq=k, beams=512, fov_deg=180.0, range_max=5.6,
                         noise=0.003, rng=rng)
        out.append((bodies, core.step(scan).obstacles))
    return core, out


def test_a_walker_is_one_moving_person_track():
    v = (0.0, 1.2)
    core, out = walk([((3.0, -1.8), v)])
    assert core.params.people and core.basis.regime == "physical"
    for bodies, ol in out[8:]:
        (bx, by), = bodies
        near = [o for o in ol.obstacles if math.hypot(o.x - bx, o.y - by) < 0.5]
        assert len(near) == 1, near                    # one track, not one per leg
        o = near[0]
        assert o.motion == "moving" and math.hypot(o.x - bx, o.y - by) < 0.15
        assert math.hypot(o.vx - v[0], o.vy - v[1]) < 0.5


def test_two_people_passing_each_other_are_not_merged():
    _, out = walk([((2.5, -1.5), (0.0, 1.2)), ((3.2, 1.5), (0.0, -1.2))], scans=26)
    persons = 0
    for bodies, ol in out:
        for o in ol.obstacles:
            if o.radius <= 2 * LEG_R:
                continue                                # a leg track (or a cluster of two)
            persons += 1
            d = min(math.hypot(o.x - bx, o.y - by) for bx, by in bodies)
            assert d < 0.3, (o, bodies)                 # never a person between the two
    assert persons > 20
    # after the crossing, each walker has its own track
    bodies, ol = out[-1]
    for bx, by in bodies:
        assert any(math.hypot(o.x - bx, o.y - by) < 0.3 for o in ol.obstacles)
    assert np.isfinite([o.x for o in ol.obstacles]).all()
