"""The message contract: registry, round trips, typed decoding errors, the Bus seam."""
from __future__ import annotations

import math
import time

import msgpack
import pytest
from hypothesis import given, settings, strategies as st

from shared import codec, messages as m
from shared.bus import MemoryHub
from shared.topics import CMD, SCAN, TOPICS, Topic


def sample_messages() -> dict[str, object]:
    b = m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)
    return {
        "clock": m.Clock(stamp=1.5, seq=15, dt=0.1, mode="lockstep"),
        "truth": m.WorldTruth(stamp=1.0, seq=10, bounds=b,
                              robot=m.RobotTruth(x=1, y=2, radius=1.5),
                              target=m.TargetTruth(x=90, y=90, tolerance=2.0),
                              obstacles=[m.ObstacleTruth(id=0, shape="circle", x=5, y=5, radius=2),
                                         m.ObstacleTruth(id=1, shape="rect", x=9, y=9, width=4,
                                                         height=2, theta=0.3, vx=1, moving=True)]),
        "odom": m.Odometry(stamp=1.0, seq=10, x=1, y=2, radius=1.5, max_speed=5, dt=0.1, geofence=b),
        "scan": m.LaserScan(stamp=1.0, seq=10, angle_min=-math.pi, angle_max=math.pi - math.pi / 2,
                            angle_increment=math.pi / 2, range_min=0.1, range_max=25,
                            ranges=[1.0, math.inf, 3.0, math.nan], pose=m.Pose2D(x=1, y=2)),
        "target": m.Target(stamp=1.0, x=90, y=90, tolerance=2),
        "obstacles": m.ObstacleList(stamp=1.0, seq=10, obstacles=[
            m.TrackedObstacle(id=3, x=1, y=2, vx=0.5, radius=2, motion="moving", approaching=True)]),
        "rings": m.RingSensorState(stamp=1.0, radii=[2, 5, 10, 25], matrix=[[0] * 4] * 4,
                                   counts=[[0] * 4] * 4),
        "cmd": m.VelocityCommand(stamp=1.0, seq=10, vx=1.0, vy=-1.0, planner="goa"),
        "events": m.Event(stamp=2.0, kind="success", source="world", data={"path_length": 130.2}),
        "plan_debug": m.PlanDebug(stamp=1.0, planner="goa", mode="optimised", swarm=[[1, 2]],
                                  fitness=[math.inf], chosen=[1, 2]),
    }


def test_registry_keys_match_the_issue():
    assert {t: TOPICS[t].key("r1") for t in TOPICS} == {
        "clock": "goanav/clock", "truth": "goanav/world/truth", "odom": "goanav/r1/odom",
        "scan": "goanav/r1/scan", "target": "goanav/r1/target",
        "obstacles": "goanav/r1/obstacles", "rings": "goanav/r1/rings",
        "cmd": "goanav/r1/cmd", "events": "goanav/r1/events",
        "plan_debug": "goanav/r1/plan_debug",
    }
    assert CMD.congestion == "block" and TOPICS["events"].congestion == "block"
    assert SCAN.key("r2") == "goanav/r2/scan"
    with pytest.raises(ValueError):
        SCAN.key("a/b")


def test_every_topic_has_a_sample_and_round_trips():
    samples = sample_messages()
    assert set(samples) == set(TOPICS)
    for name, msg in samples.items():
        back = codec.decode(TOPICS[name], codec.encode(msg))
        assert type(back) is type(msg)
        # NaN != NaN: compare through msgpack bytes instead
        assert codec.encode(back) == codec.encode(msg), name


@pytest.mark.parametrize("payload,reason", [
    (b"\xc1\xc1\xc1", "msgpack"),                       # never-used msgpack byte
    (msgpack.packb({"stamp": 1.0})[:-1], "msgpack"),    # truncated
    (msgpack.packb([1, 2, 3]), "not_a_map"),
    (msgpack.packb({"stamp": "soon", "vx": 1.0, "vy": 0.0}), "validation"),   # wrong type
    (msgpack.packb({"stamp": 1.0, "vx": float("nan"), "vy": 0.0}), "validation"),  # NaN
    (msgpack.packb({"stamp": 1.0, "vx": 1.0, "vy": 0.0, "v": 99}), "version"),
])
def test_bad_payloads_give_the_typed_error(payload, reason):
    with pytest.raises(codec.DecodeError) as info:
        codec.decode(CMD, payload)
    assert info.value.reason == reason


def _scan_map(**over):
    d = {"stamp": 0.0, "angle_min": 0.0, "angle_max": 3 * 0.1, "angle_increment": 0.1,
         "range_min": 0.1, "range_max": 10.0, "ranges": [1.0, 2.0, 3.0, 4.0],
         "pose": {"x": 0.0, "y": 0.0, "theta": 0.0}}
    d.update(over)
    return msgpack.packb(d)


@pytest.mark.parametrize("over", [
    {"ranges": [1.0, 2.0]},                      # ranges do not match the angles
    {"ranges": [1.0, -2.0, 3.0, 4.0]},           # negative range
    {"pose": {"x": float("nan"), "y": 0.0}},     # NaN pose
    {"angle_increment": 0.0},
])
def test_bad_scans_are_refused(over):
    with pytest.raises(codec.DecodeError):
        codec.decode(SCAN, _scan_map(**over))


def test_scan_accepts_inf_nan_zero_as_no_return():
    msg = codec.decode(SCAN, _scan_map(ranges=[math.inf, math.nan, 0.0, 4.0]))
    assert math.isinf(msg.ranges[0]) and math.isnan(msg.ranges[1])


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=256))
def test_garbage_never_raises_anything_but_decode_error(data):
    for topic in TOPICS.values():
        try:
            codec.decode(topic, data)
        except codec.DecodeError:
            pass


def test_memory_bus_delivers_counts_and_survives_bad_input(hub: MemoryHub):
    a, b = hub.bus(name="a"), hub.bus(name="b")
    got = []
    b.subscribe(CMD, got.append)
    boom = []

    def bad_handler(msg):
        boom.append(msg)
        raise RuntimeError("handler bug")

    b.subscribe(SCAN, bad_handler)
    pub = a.publisher(CMD)
    pub.put(m.VelocityCommand(stamp=0.0, vx=1.0, vy=0.0))
    pub.put_bytes(b"garbage")
    a.publisher(SCAN).put_bytes(_scan_map())
    pub.put(m.VelocityCommand(stamp=0.1, vx=2.0, vy=0.0))
    assert b.drain() == 4
    assert [c.vx for c in got] == [1.0, 2.0]
    st_cmd = b.stats.topics["goanav/r1/cmd"]
    assert st_cmd.malformed == {"msgpack": 1} and st_cmd.handled == 2
    assert b.stats.topics["goanav/r1/scan"].handler_errors == 1 and len(boom) == 1
    with pytest.raises(TypeError):
        pub.put(m.Target(stamp=0.0, x=0, y=0, tolerance=1))


def test_depth_one_keeps_only_the_newest(hub: MemoryHub):
    a, b = hub.bus(), hub.bus()
    got = []
    b.subscribe(CMD, got.append, depth=1)
    for i in range(10):
        a.publish(CMD, m.VelocityCommand(stamp=float(i), vx=float(i), vy=0.0))
    b.drain()
    assert [c.vx for c in got] == [9.0]
    assert b.stats.topics["goanav/r1/cmd"].stale_dropped == 9


def test_wildcard_subscription(hub: MemoryHub):
    a, b = hub.bus(robot="r2"), hub.bus()
    got = []
    b.subscribe(CMD, got.append, key=CMD.wildcard())
    a.publish(CMD, m.VelocityCommand(stamp=0.0, vx=1.0, vy=0.0))
    b.drain()
    assert len(got) == 1


@pytest.mark.zenoh
def test_zenoh_bus_carries_a_hand_built_scan(zbus):
    """A publisher with no goanav imports: a plain msgpack map on the scan key."""
    import zenoh as z

    rx = zbus("tracker-like")
    got = []
    rx.subscribe(SCAN, got.append)
    tx = zbus("foreign")  # only its raw session is used below
    payload = msgpack.packb({
        "stamp": 12.5, "seq": 125, "frame_id": "laser",
        "angle_min": -1.5707963, "angle_max": 1.5707963, "angle_increment": 3.1415926 / 4,
        "range_min": 0.05, "range_max": 5.6, "ranges": [1.0, 1.5, float("inf"), 2.0, 0.0],
        "pose": {"x": 0.0, "y": 0.0, "theta": 0.0},
    })
    deadline = time.monotonic() + 5
    while not got and time.monotonic() < deadline:
        tx.session.put("goanav/r1/scan", payload, congestion_control=z.CongestionControl.BLOCK)
        rx.spin(duration=0.2, until=lambda: bool(got))
    assert got, "scan not received"
    assert got[0].stamp == 12.5 and got[0].ranges[:2] == [1.0, 1.5]
    tx.session.put("goanav/r1/scan", b"\x00garbage")
    rx.spin(duration=1.0, until=lambda: rx.stats.malformed_total() > 0)
    assert rx.stats.topics["goanav/r1/scan"].malformed.get("msgpack", 0) >= 1


def test_readme_message_layouts_are_current():
    from pathlib import Path

    from shared.contract_doc import splice

    readme = Path(__file__).resolve().parents[1] / "README.md"
    text = readme.read_text()
    assert splice(text) == text, "run: python -m shared.contract_doc --write README.md"
