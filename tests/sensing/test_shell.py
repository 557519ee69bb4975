"""Sensing shell: settings precedence, the node on a MemoryHub, bad input."""
from __future__ import annotations

import argparse
import math

import pytest

from services import run_cli
from services.sensing.core import SensingCore
from services.sensing.shell import SensingNode, Settings, load_sensor_section, main
from shared import messages as m
from shared.scenario import SensorSpec
from shared.settings import SettingsError, load_settings
from shared.topics import EVENTS, SCAN, TRUTH

from .test_core import circle, truth

SCENARIO = """\
name: test
bounds: {xmin: 0, xmax: 100, ymin: 0, ymax: 100}
obstacles: [{shape: circle, x: 5, y: 5, radius: 1}]
sensor:
  beams: 90
  fov_deg: 180
  range_max: 40
  noise_std: 0.01
"""


@pytest.fixture
def scenario_file(tmp_path):
    p = tmp_path / "scn.yaml"
    p.write_text(SCENARIO)
    return p


# --------------------------------------------------------------------------- settings
def test_defaults_without_scenario():
    assert Settings().sensor_spec() == SensorSpec()


def test_scenario_sensor_section_gives_the_defaults(scenario_file):
    s = Settings(scenario=scenario_file).sensor_spec()
    assert (s.beams, s.fov_deg, s.range_max, s.noise_std) == (90, 180.0, 40.0, 0.01)
    assert s.range_min == SensorSpec().range_min   # not in the file: SensorSpec default


def test_only_given_sensor_fields_override_the_scenario(scenario_file, monkeypatch):
    s = load_settings(Settings, None, {"scenario": str(scenario_file), "seed": 4,
                                       "sensor": {"noise_std": 0.05, "rate_hz": 10}})
    spec = s.sensor_spec()
    assert s.seed == 4
    assert (spec.beams, spec.range_max) == (90, 40.0)          # from the scenario
    assert (spec.noise_std, spec.rate_hz) == (0.05, 10.0)      # from the settings
    monkeypatch.setenv("GOANAV_SENSING_SENSOR__BEAMS", "45")   # environment wins over flags
    spec = load_settings(Settings, None, {"scenario": str(scenario_file),
                                          "sensor": {"beams": 30}}).sensor_spec()
    assert (spec.beams, spec.noise_std) == (45, 0.01)


def test_goanav_run_arguments_reach_the_settings(scenario_file):
    p = argparse.ArgumentParser()
    run_cli.register(p.add_subparsers())
    args = p.parse_args(["run", "sensing", "--scenario", str(scenario_file), "--seed", "7",
                         "--set", "sensor.dropout=0.2", "--set", "heading_deg=90"])
    s = run_cli.settings_from_args(Settings, args, scenario=args.scenario, seed=args.seed)
    spec = s.sensor_spec()
    assert s.seed == 7 and s.heading_deg == 90.0
    assert (spec.beams, spec.dropout) == (90, 0.2)


@pytest.mark.parametrize("text,match", [
    ("sensor: {beams: 0}", "sensor.beams"),
    ("sensor: {colour: red}", "sensor.colour"),
    ("sensor: [1, 2]", "must be a mapping"),
    ("[1, 2]", "must be a mapping"),
    ("sensor: {beams: [", "cannot read"),
])
def test_bad_scenario_sensor_sections_name_the_field(tmp_path, text, match):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(SettingsError, match=match):
        load_sensor_section(p)


def test_missing_sensor_section_gives_defaults(tmp_path):
    p = tmp_path / "nosensor.yaml"
    p.write_text("name: x\n")
    assert load_sensor_section(p) == SensorSpec()


def test_main_refuses_bad_settings_before_opening_zenoh(tmp_path):
    assert main(Settings(scenario=tmp_path / "missing.yaml")) == 2
    assert main(Settings(sensor=SensorSpec(range_min=30.0, range_max=25.0))) == 2


def test_unknown_settings_are_refused():
    with pytest.raises(SettingsError):
        load_settings(Settings, None, {"sensor": {"beam": 3}})
    with pytest.raises(SettingsError):
        load_settings(Settings, None, {"beams": 3})


# --------------------------------------------------------------------------- node
def make_node(hub, **spec_kw):
    bus = hub.bus(name="sensing")
    node = SensingNode(bus, SensingCore(SensorSpec(**spec_kw), seed=0), report_period_s=0.0)
    world = hub.bus(name="world")
    listener = hub.bus(name="tracker")
    scans, events = [], []
    listener.subscribe(SCAN, scans.append)
    listener.subscribe(EVENTS, events.append)
    return node, bus, world, listener, scans, events


def test_node_publishes_a_scan_per_truth(hub):
    node, bus, world, listener, scans, _ = make_node(hub)
    for k in range(5):
        world.publish(TRUTH, truth(seq=k, obstacles=[circle(10, 0, 2)]))
        bus.drain()
    listener.drain()
    assert [s.seq for s in scans] == [0, 1, 2, 3, 4]
    assert all(s.ranges[180] == pytest.approx(8.0) for s in scans)
    assert node.status()["counts"]["scans"] == 5


def test_node_works_on_the_newest_truth_only(hub):
    node, bus, world, listener, scans, _ = make_node(hub)
    for k in range(4):
        world.publish(TRUTH, truth(seq=k))
    bus.drain()
    listener.drain()
    assert [s.seq for s in scans] == [3]
    assert bus.stats.topics[TRUTH.key()].stale_dropped == 3


def test_node_counts_garbage_reports_it_and_keeps_scanning(hub):
    node, bus, world, listener, scans, events = make_node(hub)
    world.publish(TRUTH, truth(seq=0))
    bus.drain()
    node.tick(1.0)
    world.publisher(TRUTH).put_bytes(b"\x00garbage")
    bus.drain()
    node.tick(2.0)
    node.tick(3.0)                      # nothing new: no second event
    world.publish(TRUTH, truth(seq=1, obstacles=[circle(10, 0, 2)]))
    bus.drain()
    listener.drain()
    assert [s.seq for s in scans] == [0, 1]
    assert bus.stats.topics[TRUTH.key()].malformed == {"msgpack": 1}
    assert len(events) == 1
    ev = events[0]
    assert ev.kind == "info" and ev.source == "sensing"
    assert ev.data["malformed"] == {"msgpack": 1} and ev.data["counts"]["scans"] == 1


def test_node_report_is_rate_limited(hub):
    bus = hub.bus(name="sensing")
    node = SensingNode(bus, SensingCore(SensorSpec(), seed=0), report_period_s=10.0)
    world, listener = hub.bus(), hub.bus()
    events = []
    listener.subscribe(EVENTS, events.append)
    for t in (0.0, 1.0, 11.0):
        world.publisher(TRUTH).put_bytes(b"\xc1")
        bus.drain()
        node.tick(t)
    listener.drain()
    assert [e.data["malformed"]["msgpack"] for e in events] == [1, 3]


def test_node_ignores_duplicate_truths(hub):
    node, bus, world, listener, scans, _ = make_node(hub)
    for k in (0, 0, 1, 1, 3, 2, 4):
        world.publish(TRUTH, truth(seq=k))
        bus.drain()
    listener.drain()
    # a repeated step is answered with the same scan again (lockstep start-up), an older
    # one with nothing; the core counts both as duplicates
    assert [s.seq for s in scans] == [0, 0, 1, 1, 3, 4]
    assert scans[0] == scans[1] and scans[2] == scans[3]
    assert node.core.counts.duplicates == 3 and node.core.counts.restarts == 0
    world.publish(TRUTH, truth(seq=0))   # the world started a new episode
    bus.drain()
    listener.drain()
    assert scans[-1].seq == 0 and node.core.counts.restarts == 1


def test_scan_on_the_robots_key(hub):
    bus = hub.bus(robot="r7", name="sensing")
    SensingNode(bus, SensingCore(SensorSpec(beams=4), seed=0))
    got = []
    hub.bus().subscribe(SCAN, got.append, robot="r7")
    hub.bus().publish(TRUTH, truth(seq=0))
    bus.drain()
    for b in hub._buses:
        b.drain()
    assert len(got) == 1 and isinstance(got[0], m.LaserScan)
    assert math.isinf(got[0].ranges[0])
