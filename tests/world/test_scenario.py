"""Scenario files: validation errors naming file and field, random placement, the
paper's scenario files, and the ``goanav scenario`` commands."""
from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from services.cli import main as goanav
from shared.scenario import (Scenario, ScenarioError, _Shape, load_scenario, scenario_from_dict,
                             shape_gap)

from ..conftest import SCENARIOS
from .util import scenario_dict, static_free_space_connects, write_scenario

SCENARIO_FILES = sorted(SCENARIOS.glob("*.yaml"))


def error_of(tmp_path: Path, text: str | None = None, **over) -> str:
    p = tmp_path / "bad.yaml"
    if text is None:
        write_scenario(p, **over)
    else:
        p.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(p).resolve()
    msg = str(info.value)
    assert str(p) in msg, msg             # every message names the file
    return msg


# --------------------------------------------------------------------------- validation
def test_a_good_file_loads(tmp_path):
    sc = load_scenario(write_scenario(tmp_path / "ok.yaml"))
    assert isinstance(sc, Scenario) and sc.source.endswith("ok.yaml")
    assert sc.sensor.beams == 360 and sc.robot.drive == "holonomic"


def test_unknown_key_is_refused_with_its_path(tmp_path):
    msg = error_of(tmp_path, obstacles=[{"shape": "circle", "radius": 2, "at": [50, 50],
                                         "colour": "red"}])
    assert "obstacles.0.colour: unknown key" in msg
    msg = error_of(tmp_path, robot={"wheels": 3})
    assert "robot.wheels: unknown key" in msg
    msg = error_of(tmp_path, time_limt=10)
    assert "time_limt: unknown key" in msg


def test_negative_radius_names_the_field(tmp_path):
    obs = [{"shape": "circle", "radius": 2, "at": [30 + 10 * i, 20]} for i in range(3)]
    obs.append({"shape": "circle", "radius": -1, "at": [50, 80]})
    msg = error_of(tmp_path, obstacles=obs)
    assert "obstacles.3.radius: Input should be greater than 0" in msg


def test_errors_inside_a_motion_name_the_field_without_union_tags(tmp_path):
    obs = [{"shape": "circle", "radius": 2,
            "motion": {"kind": "orbit", "centre": [50, 50], "radius": -3, "omega": 1.0}}]
    msg = error_of(tmp_path, obstacles=obs)
    assert "obstacles.0.motion.radius: Input should be greater than 0" in msg
    obs = [{"shape": "rect", "width": 2, "height": 1, "at": [50, 50],
            "motion": {"kind": "constant_velocity", "speed": "fast"}}]
    msg = error_of(tmp_path, obstacles=obs)
    assert "obstacles.0.motion.speed: expected a number > 0 or 'random'" in msg
    msg = error_of(tmp_path, obstacles=[{"shape": "circle", "radius": 2, "at": [50, 50],
                                         "motion": {"kind": "teleport"}}])
    assert "obstacles.0.motion" in msg and "teleport" in msg


def test_obstacle_on_the_start_or_target_is_a_clear_error_naming_it(tmp_path):
    msg = error_of(tmp_path, obstacles=[
        {"shape": "circle", "radius": 3, "at": [50, 50]},
        {"name": "crate", "shape": "rect", "width": 4, "height": 2, "at": [11, 50]}])
    assert "obstacles.1" in msg and "crate" in msg and "overlaps the robot start" in msg
    msg = error_of(tmp_path, obstacles=[{"shape": "circle", "radius": 3, "at": [89, 51]}])
    assert "obstacles.0" in msg and "overlaps the target" in msg
    # an orbit whose random phase lands on the start is caught when resolving
    orbit = {"shape": "circle", "radius": 3,
             "motion": {"kind": "orbit", "centre": [10, 50], "radius": 1, "omega": 1,
                        "phase_deg": "random"}}
    msg = error_of(tmp_path, obstacles=[orbit])
    assert "obstacles.0" in msg and "overlaps the robot start" in msg


@pytest.mark.parametrize("over,expected", [
    ({"obstacles": [{"shape": "circle", "radius": 2}]}, "obstacles.0: needs at: [x, y]"),
    ({"obstacles": [{"shape": "rect", "width": 2, "at": [50, 50]}]}, "a rect needs width and height"),
    ({"obstacles": [{"shape": "circle", "radius": 1, "at": [40, 40], "motion": {
        "kind": "patrol", "waypoints": [[0, 0], [1, 1]], "speed": 1}}]}, "at: not allowed"),
    ({"robot": {"start": [0.5, 50]}}, "robot.start: the robot disc"),
    ({"bounds": {"xmin": 10, "xmax": 5}}, "bounds: bounds need xmin < xmax"),
    ({"dt": 0}, "dt: Input should be greater than 0"),
    ({"target": {"motion": {"kind": "trajectory", "points": [[0, 1, 1], [0, 2, 2]]}}},
     "target.motion: points.1: times must increase strictly"),
    ({"target": {"at": [80, 50], "motion": {"kind": "constant_velocity", "vx": 1}}},
     "give both vx and vy"),
    ({"populations": [{"count": 3, "circle_radius": [4, 2]}]},
     "populations.0.circle_radius: low 4 is above high 2"),
])
def test_more_bad_fields(tmp_path, over, expected):
    assert expected in error_of(tmp_path, **over)


def test_yaml_syntax_error_and_duplicate_keys_name_the_file_and_line(tmp_path):
    msg = error_of(tmp_path, text="name: x\nbounds: {xmin: 0, xmax: 1\ndt: 0.1\n")
    assert "line" in msg and "YAML error" in msg
    msg = error_of(tmp_path, text="name: x\nname: y\n")
    assert "duplicate key 'name'" in msg and "line 2" in msg
    msg = error_of(tmp_path, text="- just\n- a list\n")
    assert "must be a mapping" in msg
    with pytest.raises(ScenarioError, match="nowhere.yaml: cannot read"):
        load_scenario(tmp_path / "nowhere.yaml")


# --------------------------------------------------------------------------- placement
def pop_scenario(**pop) -> Scenario:
    pops = [{"count": 20, "separation": 6.0, "clearance": 5.0, "wall_clearance": 2.0, **pop}]
    return scenario_from_dict(scenario_dict(populations=pops), "pop.yaml")


def shapes_of(world):
    return [_Shape(o.shape, o.start, o.radius, o.width, o.height, o.theta) for o in world.obstacles]


def test_population_keeps_its_gaps_to_each_other_start_target_and_walls():
    sc = pop_scenario()
    world = sc.resolve(3)
    assert len(world.obstacles) == 20
    shapes = shapes_of(world)
    for a, b in itertools.combinations(shapes, 2):
        assert shape_gap(a, b) >= 6.0 - 1e-9
    r = sc.robot.radius
    for s, o in zip(shapes, world.obstacles):
        for p in (sc.robot.start, world.target.start):
            assert s.sdf(np.array([p]))[0] - r >= 5.0 - 1e-9
        hx, hy = o.half_extents()
        x, y = o.start
        assert min(x - hx, 100 - x - hx, y - hy, 100 - y - hy) >= 2.0 - 1e-9
    assert {o.shape for o in world.obstacles} == {"circle", "rect"}
    assert [o.source for o in world.obstacles][:2] == ["populations.0[0]", "populations.0[1]"]


def test_population_is_deterministic_per_seed_and_differs_between_seeds():
    sc = pop_scenario(motion={"kind": "constant_velocity"})
    a, b, c = sc.resolve(5), sc.resolve(5), sc.resolve(6)
    assert a.model_dump() == b.model_dump()
    assert [o.start for o in a.obstacles] != [o.start for o in c.obstacles]
    # layout_seed pins the layout whatever the run seed
    d = scenario_from_dict({**scenario_dict(populations=[{"count": 5}]), "layout_seed": 9}, "x")
    assert d.resolve(1).model_dump()["obstacles"] == d.resolve(2).model_dump()["obstacles"]
    assert d.resolve(1).seed == 1 and d.resolve(2).seed == 2


def test_impossible_placement_is_a_clear_error():
    sc = pop_scenario(count=400, max_tries=3000)
    with pytest.raises(ScenarioError) as info:
        sc.resolve(0)
    msg = str(info.value)
    assert msg.startswith("pop.yaml: populations.0: placed only") and "of 400" in msg


def test_random_speeds_are_below_the_fraction_of_the_robot_speed():
    for motion in ({"kind": "constant_velocity"}, {"kind": "orbit", "radius": [3, 8]},
                   {"kind": "patrol", "leg_length": [5, 15], "mode": "random"}):
        world = pop_scenario(motion=motion, separation=2.0).resolve(2)
        speeds = []
        for o in world.obstacles:
            m = o.motion
            speeds.append({"constant_velocity": lambda: math.hypot(m.vx, m.vy),
                           "orbit": lambda: abs(m.omega) * m.radius,
                           "patrol": lambda: m.speed}[m.kind]())
            assert m.resolved
        assert min(speeds) >= 0.1 * 5.0 - 1e-9 and max(speeds) <= 0.8 * 5.0 + 1e-9
        assert max(speeds) - min(speeds) > 0.5          # drawn, not one value


def test_static_population_avoids_a_moving_target_path():
    tgt = {"motion": {"kind": "patrol", "waypoints": [[90, 50], [50, 90]], "speed": 1}}
    d = scenario_dict(populations=[{"count": 25, "separation": 5.0, "clearance": 3.0,
                                    "wall_clearance": 2.0}])
    d["target"] = tgt
    sc = scenario_from_dict(d, "x")
    world = sc.resolve(1)
    path = np.c_[np.linspace(90, 50, 200), np.linspace(50, 90, 200)]
    for s in shapes_of(world):
        assert s.sdf(path).min() - sc.robot.radius >= 3.0 - 1e-6


# --------------------------------------------------------------------------- the files
PAPER = {  # file: (static, moving, straight distance in cm)
    "static30": (30, 0, 121.79), "dynamic45": (0, 45, 122.82), "dynamic-target": (0, 0, 95.13),
    "dynamic-target-static30": (30, 0, 121.99), "mixed20-15": (20, 15, 125.74),
    "comparison": (10, 5, 122.96),
}


def test_the_paper_scenarios_are_all_there():
    assert {p.stem for p in SCENARIO_FILES} >= set(PAPER)


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.stem)
def test_every_scenario_file_validates_and_leaves_a_path(path):
    sc = load_scenario(path)
    for seed in (sc.seed, 11, 12):
        world = sc.resolve(seed)
        assert static_free_space_connects(world, h=sc.robot.radius / 4), \
            f"{path.name} seed {seed}: no free path"
        for o in world.obstacles:
            if o.moving and path.stem in PAPER:
                v = {"constant_velocity": lambda m: math.hypot(m.vx, m.vy),
                     "orbit": lambda m: abs(m.omega) * m.radius,
                     "patrol": lambda m: m.speed}[o.motion.kind](o.motion)
                assert v < sc.robot.max_speed       # the paper: obstacles slower than the robot
    if path.stem in PAPER:
        n_static, n_moving, dist = PAPER[path.stem]
        moving = sum(o.moving for o in world.obstacles)
        assert (len(world.obstacles) - moving, moving) == (n_static, n_moving)
        assert round(world.straight_distance, 2) == dist
        assert sc.units == "cm" and sc.sensor.range_max == 25.0 and sc.sensor.beams == 360
    text = path.read_text()
    assert text.startswith("#"), "each file documents its choices in a comment at the top"


def test_comparison_distance_is_exact():
    world = load_scenario(SCENARIOS / "comparison.yaml").resolve()
    assert world.straight_distance == pytest.approx(122.96, abs=1e-9)
    static = [s for s, o in zip(shapes_of(world), world.obstacles) if not o.moving]
    assert min(shape_gap(a, b) for a, b in itertools.combinations(static, 2)) >= 9.0


# --------------------------------------------------------------------------- the CLI
def test_scenario_check_cli(tmp_path, capsys):
    good = write_scenario(tmp_path / "good.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(scenario_dict(obstacles=[{"shape": "circle", "radius": -2,
                                                            "at": [50, 50]}])))
    assert goanav(["scenario", "check", str(good)]) == 0
    out = capsys.readouterr()
    assert out.out.startswith(f"OK   {good}: t: 0 obstacles")
    assert goanav(["scenario", "check", str(good), str(bad)]) == 2
    out = capsys.readouterr()
    assert "OK" in out.out and f"{bad}: obstacles.0.radius: Input should be greater than 0" in out.err
    assert goanav(["scenario", "check", *map(str, SCENARIO_FILES)]) == 0
    assert capsys.readouterr().out.count("OK ") == len(SCENARIO_FILES)


def test_scenario_show_cli(capsys):
    assert goanav(["scenario", "show", str(SCENARIOS / "dynamic45.yaml"), "--seed", "4"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["seed"] == 4 and len(doc["obstacles"]) == 45
    assert all(o["motion"]["kind"] != "static" for o in doc["obstacles"])
    assert goanav(["scenario", "show", str(SCENARIOS / "nope.yaml")]) == 2


@pytest.mark.parametrize("content,says", [
    (b"name: x\n\xff\xfe units: cm\n", "not UTF-8 text (byte 8: 0xff)"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "not a text file"),
])
def test_scenario_check_refuses_binary_and_non_utf8_files_in_one_line(tmp_path, capsys,
                                                                     content, says):
    path = tmp_path / "weird.yaml"
    path.write_bytes(content)
    assert goanav(["scenario", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: {says}" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
