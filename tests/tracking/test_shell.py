"""The tracking shell on a MemoryHub: topics, newest-only scans, bad input counted."""
from __future__ import annotations

import math

import msgpack
import pytest

from services.tracking.shell import Settings, TrackingNode
from shared.bus import MemoryHub
from shared.settings import load_settings
from shared.topics import OBSTACLES, RINGS, SCAN

from .synth import Circle, make_scan


def scan_map(scan, **over):
    d = scan.model_dump(mode="python")
    d.update(over)
    return msgpack.packb(d)


@pytest.fixture
def rig(hub: MemoryHub):
    node_bus = hub.bus(name="tracking")
    node = TrackingNode(node_bus, Settings(robot_radius=1.5, robot_max_speed=5.0))
    feeder = hub.bus(name="feeder")
    got = {"obstacles": [], "rings": []}
    watcher = hub.bus(name="watcher")
    watcher.subscribe(OBSTACLES, got["obstacles"].append)
    watcher.subscribe(RINGS, got["rings"].append)
    return node, node_bus, feeder, watcher, got


def test_one_obstacle_list_and_rings_per_scan(rig):
    node, node_bus, feeder, watcher, got = rig
    for k in range(5):
        feeder.publish(SCAN, make_scan([Circle(8, 3, 2)], stamp=0.1 * k, seq=k))
        node_bus.drain()
    watcher.drain()
    assert [o.seq for o in got["obstacles"]] == [0, 1, 2, 3, 4]
    assert [r.seq for r in got["rings"]] == [0, 1, 2, 3, 4]
    last = got["obstacles"][-1]
    assert len(last.obstacles) == 1 and last.range_max == 25.0
    assert node.core.stats.scans == 5


def test_only_the_newest_scan_is_handled(rig):
    node, node_bus, feeder, watcher, got = rig
    for k in range(4):
        feeder.publish(SCAN, make_scan([Circle(8, 3, 2)], stamp=0.1 * k, seq=k))
    node_bus.drain()
    watcher.drain()
    assert [o.seq for o in got["obstacles"]] == [3]
    assert node_bus.stats.topics[SCAN.key("r1")].stale_dropped == 3


def test_duplicates_are_ignored_and_counted(rig):
    node, node_bus, feeder, watcher, got = rig
    s = make_scan([Circle(8, 3, 2)], stamp=1.0, seq=10)
    for _ in range(3):
        feeder.publish(SCAN, s)
        node_bus.drain()
    watcher.drain()
    # the tracks are updated once; the repeats are answered with the same list again
    assert node.core.stats.stale == 2
    assert len(got["obstacles"]) == 3 and got["obstacles"][0] == got["obstacles"][2]
    older = make_scan([Circle(8, 3, 2)], stamp=0.5, seq=5)
    feeder.publish(SCAN, older)
    node_bus.drain()
    watcher.drain()
    assert len(got["obstacles"]) == 3 and node.core.stats.stale == 3   # older: nothing


@pytest.mark.parametrize("over,why", [
    ({"ranges": [1.0, 2.0, 3.0]}, "ranges do not match the angles"),
    ({"ranges": [-1.0] + [math.inf] * 359}, "negative range"),
    ({"pose": {"x": math.nan, "y": 0.0, "theta": 0.0}}, "NaN pose"),
    ({"angle_increment": 0.0}, "zero increment"),
])
def test_bad_scans_are_rejected_counted_and_the_service_goes_on(rig, over, why):
    node, node_bus, feeder, watcher, got = rig
    good = make_scan([Circle(8, 3, 2)], stamp=0.0, seq=0)
    pub = feeder.publisher(SCAN)
    pub.put_bytes(scan_map(good, **over))
    node_bus.drain()
    pub.put_bytes(b"\x93\x01\x02")  # not even a map
    node_bus.drain()
    st = node_bus.stats.topics[SCAN.key("r1")]
    assert sum(st.malformed.values()) == 2, why
    assert st.malformed.get("validation") == 1 and st.handler_errors == 0
    # still alive: the next good scan is tracked
    pub.put(good)
    node_bus.drain()
    watcher.drain()
    assert [o.seq for o in got["obstacles"]] == [0]
    assert node.core.stats.scans == 1


def test_settings_layers(monkeypatch, tmp_path):
    f = tmp_path / "tracking.yaml"
    f.write_text("tracking:\n  classifier: rings\n  preset: m\n  confirm_hits: 4\n")
    monkeypatch.setenv("GOANAV_TRACKING_CONFIRM_HITS", "5")
    s = load_settings(Settings, f, {"publish_rings": False})
    assert (s.classifier, s.preset, s.confirm_hits, s.publish_rings) == ("rings", "m", 5, False)
    assert s.gate_distance == 0.5  # the metre preset
    node = TrackingNode(MemoryHub().bus(), s)
    assert node.pub_rings is None and node.core.params.classifier == "rings"


def test_rings_can_be_turned_off(hub):
    node_bus = hub.bus(name="tracking")
    TrackingNode(node_bus, Settings(publish_rings=False, robot_radius=1.5,
                                    robot_max_speed=5.0))
    got = []
    w = hub.bus()
    w.subscribe(RINGS, got.append)
    hub.bus().publish(SCAN, make_scan([Circle(8, 3, 2)], stamp=0.0, seq=0))
    node_bus.drain()
    w.drain()
    assert got == []


def test_scans_before_the_robot_is_known_are_held_then_tracked_as_the_cores_do(hub):
    """Whichever of odometry and scan arrives first, the first scan is tracked with the
    robot's scale (as compose does); a sensor with no odometry is tracked after
    robot_wait_scans distinct scans."""
    from services.compose import build_cores
    from services.tracking.shell import Settings, TrackingNode
    from shared.scenario import load_scenario
    from shared.topics import OBSTACLES, ODOM, SCAN
    from tests.conftest import SCENARIOS

    world, sensing, tracking, _ = build_cores(load_scenario(SCENARIOS / "static30.yaml"), 1)
    odom, scan = world.odom(), sensing.scan(world.truth())
    tracking.set_robot(odom)
    want = tracking.step(scan).obstacles

    pub, out = hub.bus(name="world"), hub.bus(name="planner")
    got: list = []
    out.subscribe(OBSTACLES, got.append)
    bus = hub.bus(name="tracking")
    TrackingNode(bus, Settings())
    pub.publish(SCAN, scan)
    bus.drain(); out.drain()
    assert got == [], "held until the robot is known"
    pub.publish(SCAN, scan)                      # the world repeats its step: still one scan
    pub.publish(ODOM, odom)
    bus.drain(); out.drain()
    assert len(got) == 1 and got[0].model_dump() == want.model_dump()

    blind = hub.bus(name="tracking-2")
    got.clear()
    TrackingNode(blind, Settings(robot_wait_scans=2))
    for k in range(3):
        pub.publish(SCAN, scan.model_copy(update={"seq": -1, "stamp": scan.stamp + k}))
        blind.drain(); out.drain()
    assert len(got) == 1, "no odometry: tracked from the third distinct scan on"
