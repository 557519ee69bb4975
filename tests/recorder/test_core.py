"""Recorder and player without Zenoh: schemas, the --replace filter, pacing, and a
recording made on a MemoryBus played back onto another."""
from __future__ import annotations

import json
import math

import msgpack
import pytest
from mcap.reader import make_reader

from services.recorder import core
from services.recorder.play import graph_filter, play
from services.recorder.shell import McapOut, RecorderNode
from shared import codec, messages as m
from shared.bus import MemoryHub
from shared.topics import CMD, EVENTS, ODOM, TOPICS

KEY = {name: t.key("r1") for name, t in TOPICS.items()}

GRAPH = {"world": ["clock", "truth", "odom", "target", "events"], "sensing": ["scan"],
         "tracking": ["obstacles", "rings"], "planner": ["cmd", "plan_debug", "events"]}


def _odom(seq: int) -> m.Odometry:
    return m.Odometry(stamp=0.1 * seq, seq=seq, unit="cm", x=float(seq), y=2.0, radius=1.5,
                      max_speed=5.0, dt=0.1)


def test_json_schema_of_every_topic_names_its_fields():
    for t in TOPICS.values():
        schema = json.loads(core.schema_data(t))
        assert set(t.model.model_fields) <= set(schema["properties"]), t.name
        assert core.schema_name(t) == f"goanav.{t.model.__name__}"


def test_replace_planner_drops_its_topics_and_its_events_only():
    f = core.play_filter(GRAPH, ["planner"])
    assert f.drop_topics == {"cmd", "plan_debug"}
    world_ev = codec.encode(m.Event(stamp=1.0, kind="success", source="world"))
    planner_ev = codec.encode(m.Event(stamp=1.0, kind="info", source="planner"))
    assert f.keeps("events", world_ev) and not f.keeps("events", planner_ev)
    assert not f.keeps("cmd", b"") and f.keeps("odom", b"")
    both = core.play_filter(GRAPH, ["tracking", "planner"])
    assert both.drop_topics == {"cmd", "plan_debug", "obstacles", "rings"}
    assert core.play_filter(GRAPH, []).keeps("cmd", b"")


def test_replace_by_service_name_and_unknown_names():
    f = core.play_filter({"base": ["odom"], "nav": ["cmd"]}, ["planner"], {"base": "world", "nav": "planner"})
    assert f.drop_topics == {"cmd"}
    with pytest.raises(core.PlayError, match="'mapper'"):
        core.play_filter(GRAPH, ["mapper"])
    assert graph_filter(["planner"]).drop_topics == {"cmd", "plan_debug"}   # deploy/graph.yaml


def test_wall_offsets_follow_the_rate():
    t = [5_000_000_000, 5_500_000_000, 7_000_000_000]
    assert core.wall_offsets(t, 1.0) == pytest.approx([0.0, 0.5, 2.0])
    assert core.wall_offsets(t, 2.0) == pytest.approx([0.0, 0.25, 1.0])
    assert core.wall_offsets(t, 0.0) == [0.0, 0.0, 0.0]
    assert core.wall_offsets(t, math.inf) == [0.0, 0.0, 0.0]


def test_select_topics():
    assert [t.name for t in core.select_topics(None)] == list(TOPICS)
    assert [t.name for t in core.select_topics(["scan", "odom", "scan"])] == ["scan", "odom"]
    with pytest.raises(ValueError, match="lidar"):
        core.select_topics(["lidar"])


def test_step_gate_waits_for_the_live_outputs_of_earlier_steps():
    g = core.StepGate({"k/cmd": [0, 1, 2]})
    assert g.missing(0) == {}
    assert g.missing(2) == {"k/cmd": 1}
    g.on_live("k/cmd", 1)
    assert g.missing(2) == {} and g.missing(None) == {"k/cmd": 2}


def _record(tmp_path, payloads, clock):
    hub = MemoryHub()
    rec_bus, pub = hub.bus(name="recorder"), hub.bus(name="pub")
    out = McapOut(open(tmp_path / "r.mcap", "wb"))
    node = RecorderNode(rec_bus, out, [ODOM, CMD, EVENTS], view=True, clock_ns=clock)
    for topic, payload in payloads:
        pub.publisher(topic).put_bytes(payload)
        rec_bus.drain()
    out.close()
    return node, tmp_path / "r.mcap"


def test_a_memory_recording_reads_back_raw_and_plays_in_order(tmp_path):
    ticks = iter(range(1, 10_000))
    clock = lambda: 1_000_000_000 * next(ticks)          # noqa: E731  one wall s per message
    bad = msgpack.packb({"v": 1, "stamp": "late"})
    payloads = [(ODOM, codec.encode(_odom(0))), (CMD, codec.encode(m.VelocityCommand(stamp=0.0, seq=0, vx=1.0))),
                (ODOM, bad), (ODOM, codec.encode(_odom(1))),
                (EVENTS, codec.encode(m.Event(stamp=0.1, seq=1, kind="info", source="planner")))]
    node, path = _record(tmp_path, payloads, clock)
    assert node.counts.by_key[KEY["odom"]] == 3
    assert node.counts.left_out == {KEY["odom"]: 1}           # recorded raw, not viewable
    with open(path, "rb") as f:
        rows = [(ch.topic, msg.data, msg.log_time, msg.publish_time) for _, ch, msg in make_reader(f).iter_messages()]
    raw = [(t, d) for t, d, _, _ in rows if t in KEY.values()]
    assert raw == [(t.key("r1"), p) for t, p in payloads]          # exactly as they travelled
    odom1 = next(r for r in rows if r[0] == KEY["odom"] and r[1] == payloads[3][1])
    assert odom1[3] == 100_000_000                                  # publish_time: stamp 0.1 s
    assert {"/robot", "/tf", "/plots"} <= {t for t, *_ in rows}
    assert sorted(r[3] for r in rows if r[0] == "/robot") == [0, 100_000_000]   # the odometry's stamps

    hub = MemoryHub()
    sink, bus = hub.bus(name="sink"), hub.bus(name="play")
    got = []
    for t in (ODOM, CMD, EVENTS):
        sink.subscribe(t, lambda b, t=t: got.append((t.name, b)), raw=True, depth=100)
    now = [0.0]
    slept = []

    def sleep(s):
        slept.append(s)
        now[0] += s

    counts = play(bus, str(path), rate=2.0, keep=core.play_filter(GRAPH, ["planner"]),
                  clock=lambda: now[0], sleep=sleep)
    sink.drain()
    assert [n for n, _ in got] == ["odom", "odom", "odom"]          # cmd and the planner's event left out
    assert counts.left_out == {KEY["cmd"]: 1, KEY["events"]: 1}
    # odom at wall 1 s, 3 s, 4 s (log times) -> due 0, 1, 1.5 s at rate 2
    assert sum(slept) == pytest.approx(1.5)
