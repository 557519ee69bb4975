"""Walking people: placement, determinism per seed, ORCA keeps them apart, the two-leg
gait, swept collisions of the robot with a walker."""
from __future__ import annotations

import numpy as np
import pytest

from services.world.core import WorldCore
from shared.crowd import legs
from shared.scenario import ScenarioError, load_scenario, scenario_from_dict

from ..conftest import SCENARIOS
from .util import make_scenario

M = {"units": "m", "bounds": {"xmin": -6, "xmax": 6, "ymin": -6, "ymax": 6}, "dt": 0.25,
     "time_limit": 20.0, "goal_tolerance": 0.3,
     "robot": {"start": [0.0, -5.0], "radius": 0.3, "max_speed": 1.0},
     "target": {"at": [0.0, 5.0]}}


def group(**over) -> dict:
    g = {"count": 6, "radius": 0.3, "speed": 1.0,
         "layout": {"kind": "circle", "centre": [0, 0], "radius": 3.5}}
    g.update(over)
    return g


def bodies(world) -> tuple[np.ndarray, np.ndarray]:
    """Times (T,) and centres (T, N, 2) of the world's trajectory bodies."""
    pts = [np.asarray(o.motion.points) for o in world.obstacles if o.motion.kind == "trajectory"]
    return pts[0][:, 0], np.stack([p[:, 1:] for p in pts], 1)


def min_pair_gap(P: np.ndarray, radius: float) -> float:
    """Smallest surface gap between two bodies over time (length unit)."""
    d = np.hypot(*(P[:, :, None] - P[:, None]).transpose(3, 0, 1, 2))
    n = P.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf
    return float(d.min() - 2 * radius)


def test_walk_is_deterministic_per_seed_and_differs_between_seeds():
    sc = make_scenario(**M, people=[group(heading_noise_deg=10)])
    a, b, c = (bodies(sc.resolve(s))[1] for s in (3, 3, 4))
    assert np.array_equal(a, b)
    assert a.shape != c.shape or not np.allclose(a, c)


def test_circle_walkers_reach_the_opposite_side():
    sc = make_scenario(**M, people=[group(count=4)])
    _, P = bodies(sc.resolve(1))
    assert np.allclose(P[-1], -P[0], atol=0.35)          # each at the antipode, standing
    assert np.allclose(P[-1], P[-2])


@pytest.mark.parametrize("avoid, apart", [("orca", True), ("none", False)])
def test_people_avoid_each_other_only_with_orca(avoid, apart):
    """Eight people crossing at the centre of a circle: ORCA keeps every pair at least the
    sum of the radii apart (small tolerance); walking straight they pass through each
    other (so the check can fail)."""
    sc = make_scenario(**M, people=[group(count=8, avoid=avoid, heading_noise_deg=5)])
    for seed in (0, 1, 2):
        _, P = bodies(sc.resolve(seed))
        gap = min_pair_gap(P, 0.3)
        assert (gap > -0.01) == apart, (seed, gap)


def test_every_people_scenario_keeps_its_people_apart():
    for name in ("crowd-crossing", "crowd", "herding"):
        sc = load_scenario(SCENARIOS / f"{name}.yaml")
        r = sc.people[0].radius
        for seed in (1, 2, 3):
            _, P = bodies(sc.resolve(seed))
            assert min_pair_gap(P, r) > -0.01 * r, (name, seed)


def test_crowd_family_draws_five_to_ten_people_per_seed():
    sc = load_scenario(SCENARIOS / "crowd.yaml")
    counts = {len(sc.resolve(s).obstacles) for s in range(12)}
    assert counts <= set(range(5, 11)) and len(counts) >= 3


def test_regions_walkers_cycle_between_the_ends_of_a_corridor():
    sc = make_scenario(**{**M, "bounds": {"xmin": 0, "xmax": 12, "ymin": 0, "ymax": 3},
                          "robot": {"start": [1, 1.5], "radius": 0.3, "max_speed": 1.0},
                          "target": {"at": [11, 1.5]}, "time_limit": 30.0},
                       people=[group(count=3, speed=1.0, at_goal="cycle", layout={
                           "kind": "regions", "start": {"xmin": 4, "xmax": 8, "ymin": 0.5, "ymax": 2.5},
                           "goals": [{"xmin": 0.4, "xmax": 0.8, "ymin": 0.5, "ymax": 2.5},
                                     {"xmin": 11.2, "xmax": 11.6, "ymin": 0.5, "ymax": 2.5}]})])
    _, P = bodies(sc.resolve(2))
    x = P[..., 0]
    assert (x.min(0) < 1.2).all() and (x.max(0) > 10.8).all()   # each reached both ends
    assert (P[..., 1] > 0.3 - 1e-6).all() and (P[..., 1] < 2.7 + 1e-6).all()   # walls kept


def test_legs_have_the_gait_of_a_walker():
    """Straight walk at 1 m/s: the legs stay 0.2-0.36 m apart, and they move alternately
    (one stands while the other swings at twice the walking speed)."""
    dt, v = 0.02, 1.0
    t = np.arange(0, 4, dt)
    P = np.c_[v * t, np.zeros_like(t)][:, None]                       # (T, 1, 2)
    H = np.tile([1.0, 0.0], (len(t), 1, 1))
    L = legs(P, H, step=0.3, spacing=0.2)[:, 0]                       # (T, 2, 2)
    sep = np.hypot(*(L[:, 0] - L[:, 1]).T)
    assert sep.min() == pytest.approx(0.2, abs=0.005) and sep.max() <= np.hypot(0.2, 0.3) + 1e-6
    speed = np.hypot(*np.diff(L, axis=0).transpose(2, 0, 1)) / dt   # (T-1, 2)
    slow, fast = speed.min(1), speed.max(1)
    assert np.median(slow) < 0.05 and np.median(fast) == pytest.approx(2 * v, rel=0.05)
    assert (speed[:, 0] > v).mean() == pytest.approx(0.5, abs=0.05)   # half the time each
    assert np.allclose(L.mean(1), P[:, 0], atol=0.16)                 # about the body


def test_corridor_people_are_seen_as_two_legs_each():
    sc = load_scenario(SCENARIOS / "corridor-people.yaml")
    w = sc.resolve(1)
    assert len(w.obstacles) == 2 * sc.people[0].count
    assert all(o.radius == pytest.approx(0.045) for o in w.obstacles)
    _, P = bodies(w)
    d = np.hypot(*(P[:, 0::2] - P[:, 1::2]).transpose(2, 0, 1))       # leg pairs
    assert d.min() > 0.199 and np.percentile(d, 99) < 0.37 and d.max() < 0.45   # turns: a bit more


def test_a_walker_hits_a_standing_robot_on_its_swept_motion():
    """A person walks at 1.5 m/s through the robot, which does not move: a collision with
    that person, found although a step (0.5 s) moves it farther than a robot diameter."""
    sc = make_scenario(**{**M, "dt": 0.5, "time_limit": 10.0,
                          "robot": {"start": [0, 0], "radius": 0.3, "max_speed": 1.0},
                          "target": {"at": [0, 5]}},
                       people=[group(count=1, speed=1.5, layout={
                           "kind": "regions", "start": {"xmin": -4, "xmax": -3.999, "ymin": 0, "ymax": 0.001},
                           "goals": [{"xmin": 4, "xmax": 4.001, "ymin": 0, "ymax": 0.001}]})])
    core = WorldCore(sc, seed=0)
    status = "running"
    while status == "running":
        status = core.step(0.0, 0.0)
    assert status == "collision" and core.collided_with == 0
    assert core.t == pytest.approx(2.5)            # contact at x = -0.6 after 3.4 m: t = 2.27


def test_impossible_people_placement_is_a_clear_error():
    sc = make_scenario(**M, people=[group(count=40, max_tries=500)])
    with pytest.raises(ScenarioError, match=r"test.yaml: people.0: placed only \d+ of 40 people"):
        sc.resolve(0)


def test_bad_people_fields_name_the_field():
    with pytest.raises(ScenarioError, match=r"people.0.count: expected a whole number"):
        make_scenario(**M, people=[group(count=-1)])
    with pytest.raises(ScenarioError, match=r"people.0.legs.spacing: unknown key|people.0.legs.step"):
        make_scenario(**M, people=[group(legs={"radius": 0.05, "spacing": 0.2})])


def test_a_laser_sees_two_leg_size_returns_of_a_walker():
    """A person (legs) walking straight at the robot from 3.5 m: the simulated laser (0.25
    deg beams) returns two separate clusters, each at most a leg diameter wide, 0.2-0.36 m
    apart, and the nearer leg changes as they step (alternate motion)."""
    from services.sensing.core import SensingCore
    from services.viewer.draw import scan_points

    sc = make_scenario(**{**M, "dt": 0.1, "time_limit": 6.0,
                          "robot": {"start": [0, 0], "radius": 0.3, "max_speed": 1.0},
                          "target": {"at": [0, -5]}, "sensor": {"beams": 1440, "range_min": 0.05,
                                                                "range_max": 10.0}},
                       people=[group(count=1, speed=1.0, legs={"radius": 0.045, "spacing": 0.2,
                                                               "step": 0.3}, layout={
                           "kind": "regions", "start": {"xmin": 0, "xmax": 0.001, "ymin": 3.5, "ymax": 3.501},
                           "goals": [{"xmin": 0, "xmax": 0.001, "ymin": 1.2, "ymax": 1.201}]})])
    core = WorldCore(sc, seed=0)
    sensing = SensingCore(sc.sensor)
    nearer = []
    for _ in range(20):                                   # 2 s: from 3.5 m to 1.5 m
        pts = scan_points(sensing.scan(core.truth()))
        pts = pts[np.hypot(*pts.T) < 4.0]                 # the person only (no walls)
        pts = pts[np.argsort(np.arctan2(pts[:, 1], pts[:, 0]))]
        gaps = np.hypot(*np.diff(pts, axis=0).T)
        clusters = np.split(pts, np.flatnonzero(gaps > 0.05) + 1)
        assert len(clusters) == 2
        assert max(np.hypot(*(c[-1] - c[0])) for c in clusters) <= 0.09 + 1e-6
        centres = [c.mean(0) for c in clusters]
        assert 0.15 < np.hypot(*(centres[0] - centres[1])) < 0.37
        nearer.append(int(np.argmin([np.hypot(*c) for c in centres])))
        core.step(0.0, 0.0)
    assert 0 in nearer and 1 in nearer


def test_the_same_crowd_in_cm_walks_the_same_paths():
    """Every default is relative to the bodies and the robot: the crowd-crossing scene
    written in cm walks the metre paths x 100."""
    sc = load_scenario(SCENARIOS / "crowd-crossing.yaml")
    d = sc.model_dump(exclude={"sensor"})
    g = d["people"][0]
    cm = {**d, "units": "cm", "bounds": {k: v * 100 for k, v in d["bounds"].items()},
          "goal_tolerance": 30.0, "target": {"at": [0.0, 400.0]},
          "robot": {"start": [0.0, -400.0], "radius": 30.0, "max_speed": 100.0},
          "people": [{**g, "radius": 30.0, "speed": 100.0,
                      "layout": {**g["layout"], "radius": 400.0, "jitter": 50.0}}]}
    _, P_m = bodies(sc.resolve(4))
    _, P_cm = bodies(scenario_from_dict(cm, "cm.yaml").resolve(4))
    assert np.allclose(P_cm / 100.0, P_m, atol=1e-3)
