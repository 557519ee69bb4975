"""The live server, as a Foxglove client sees it: a MemoryBus feeds the view shell with a
lockstep episode's messages; a WebSocket client subscribes and decodes them."""
from __future__ import annotations

import asyncio
import math
import threading

import pytest

from services.compose import build_cores
from services.foxglove import core
from services.foxglove.shell import FoxgloveSink, Settings, ViewNode, main, start_server
from shared import codec
from shared.bus import MemoryHub
from shared.scenario import load_scenario
from shared.units import metres_per
from shared.topics import CMD, OBSTACLES, ODOM, PLAN_DEBUG, SCAN, TRUTH
from tests.conftest import SCENARIOS

from .wsclient import collect

WANT = {core.CH_WORLD, core.CH_SCAN, core.CH_TRACKS, core.CH_TF, core.CH_PLOTS, core.CH_PLAN}


def _stamp(ts) -> float:
    return ts.seconds + ts.nanos * 1e-9   # google.protobuf.Timestamp


def _feed(hub: MemoryHub, view_bus, stop: threading.Event, sent: dict, max_steps: int = 300) -> None:
    """A lockstep episode of mixed20-15 through the cores, each message published on the
    hub and handled by the view at once; ``sent[(topic, seq)]`` keeps what was published."""
    world, sensing, tracking, planner = build_cores(load_scenario(SCENARIOS / "mixed20-15.yaml"), 3)
    pub = hub.bus(name="system")
    obstacles = None

    def put(topic, msg):
        msg = codec.decode(topic, codec.encode(msg))
        sent[(topic.name, msg.seq)] = msg
        pub.publish(topic, msg)
        view_bus.drain()

    for _ in range(max_steps):
        if stop.is_set() or world.done:
            break
        k = world.k
        truth, odom, target = world.truth(), world.odom(), world.target()
        put(TRUTH, truth)
        put(ODOM, odom)
        scan = sensing.scan(truth)
        if scan is not None:
            put(SCAN, scan)
            tracking.set_robot(odom)   # lengths relative to the robot, as compose does
            res = tracking.step(scan)
            if res is not None:
                obstacles = res.obstacles
                put(OBSTACLES, obstacles)
        out = planner.plan(odom.stamp, odom, target, obstacles)
        if out.debug is not None:
            put(PLAN_DEBUG, out.debug.model_copy(update={"seq": k}))
        cmd = out.cmd.model_copy(update={"seq": k, "plan_ms": 1.0})
        put(CMD, cmd)
        world.step(cmd.vx, cmd.vy, cmd_status=cmd.status, plan_ms=cmd.plan_ms)
        stop.wait(0.002)


def test_scene_scan_and_tracks_arrive_and_decode_to_the_run_values():
    server, ctx = start_server(Settings(port=0))
    hub = MemoryHub()
    view_bus = hub.bus(name="view")
    ViewNode(view_bus, FoxgloveSink(ctx))
    sent: dict = {}
    subscribed, stop = threading.Event(), threading.Event()
    feeder = threading.Thread(target=lambda: (subscribed.wait(10), _feed(hub, view_bus, stop, sent)), daemon=True)
    feeder.start()
    try:
        proto, got = asyncio.run(collect(f"ws://127.0.0.1:{server.port}", WANT, want=12,
                                         timeout_s=60, on_subscribed=subscribed.set))
    finally:
        stop.set()
        feeder.join(10)
        server.stop()
    assert proto in ("foxglove.sdk.v1", "foxglove.websocket.v1")
    assert all(len(got[c]) >= 12 for c in WANT), {c: len(v) for c, v in got.items()}

    for fs in got[core.CH_SCAN]:
        scan = next(s for (t, _), s in sent.items() if t == "scan" and abs(s.stamp - _stamp(fs.timestamp)) < 1e-6)
        k = 0.01  # the scenario is in cm
        expect = [r * k if math.isfinite(r) and scan.range_min <= r <= scan.range_max else None for r in scan.ranges]
        assert [None if math.isnan(r) else pytest.approx(r, rel=1e-6) for r in fs.ranges] == expect
        assert fs.frame_id == scan.frame_id

    moving_seen = 0
    for up in got[core.CH_TRACKS]:
        stamp = _stamp(up.entities[0].timestamp) if up.entities else None
        obs = next(o for (t, _), o in sent.items() if t == "obstacles" and abs(o.stamp - stamp) < 1e-6)
        ids = [e.id for e in up.entities if e.id.startswith("track/")]
        assert ids == [f"track/{o.id}" for o in obs.obstacles]
        for e, o in zip(up.entities, obs.obstacles):
            prim = e.cubes[0] if e.cubes else e.cylinders[0]
            k = metres_per(obs.unit)   # as the tracker declares it
            assert (prim.pose.position.x, prim.pose.position.y) == pytest.approx((o.x * k, o.y * k))
            assert bool(e.arrows) == (o.motion == "moving" and (o.vx != 0 or o.vy != 0))
            moving_seen += bool(e.arrows)
    assert moving_seen > 0, "mixed20-15 has moving obstacles: some tracks should be moving"

    full = 0
    for up in got[core.CH_WORLD]:
        if not up.entities:
            continue                                  # nothing moved since the last update
        truth = next(x for (t, _), x in sent.items() if t == "truth" and abs(x.stamp - _stamp(up.entities[0].timestamp)) < 1e-6)
        shown = {e.id: e for e in up.entities if e.id.startswith("obstacle/")}
        if up.deletions:                              # a full update: every obstacle
            full += 1
            assert len(shown) == len(truth.obstacles)
        for o in truth.obstacles:
            if f"obstacle/{o.id}" in shown:
                e = shown[f"obstacle/{o.id}"]
                prim = e.cubes[0] if e.cubes else e.cylinders[0]
                assert (prim.pose.position.x, prim.pose.position.y) == pytest.approx((o.x * 0.01, o.y * 0.01))
    assert full >= 1

    for p in got[core.CH_PLOTS]:
        odom = sent[("odom", p["seq"])]
        assert p["speed"] == pytest.approx(math.hypot(odom.vx, odom.vy) * 0.01)
        assert p["plan_ms"] in (None, 1.0)


def test_a_port_in_use_is_one_clear_line_and_exit_1(capsys):
    server, _ = start_server(Settings(port=0))
    port = server.port
    try:
        rc = main(Settings(port=port), stop=threading.Event())
    finally:
        server.stop()
    assert rc == 1
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and f"127.0.0.1:{port}" in out[0]


@pytest.mark.slow
@pytest.mark.zenoh
def test_the_view_service_during_a_lockstep_run_over_zenoh(router_endpoint, tmp_path):
    """`goanav view`'s main() beside the four services (3 s of mixed20-15): a client sees the run."""
    import yaml

    from shared.bus import ZenohBus
    from shared.zconfig import build_config, client_settings
    from tests.system.pipeline import run_pipeline

    info: dict = {}
    started, stop = threading.Event(), threading.Event()
    view = threading.Thread(target=main, daemon=True, kwargs=dict(
        settings=Settings(port=0, zenoh=client_settings(router_endpoint).model_dump()),
        stop=stop, started=started, info=info))
    view.start()
    assert started.wait(30)
    got: dict = {}
    subscribed = threading.Event()

    def client():
        got.update(asyncio.run(collect(f"ws://127.0.0.1:{info['port']}", {core.CH_SCAN, core.CH_TRACKS, core.CH_PLOTS},
                                       want=10, timeout_s=90, on_subscribed=subscribed.set))[1])

    scans: list = []
    with ZenohBus(build_config(client_settings(router_endpoint)), name="scans") as bus:
        bus.subscribe(SCAN, scans.append, depth=100_000)
        watcher = threading.Thread(target=client, daemon=True)
        watcher.start()
        sc = yaml.safe_load((SCENARIOS / "mixed20-15.yaml").read_text())
        (tmp_path / "short.yaml").write_text(yaml.safe_dump({**sc, "time_limit": 3.0}))
        rec = run_pipeline(router_endpoint, str(tmp_path / "short.yaml"), seed=1)
        watcher.join(90)
        bus.spin(duration=0.3)
    stop.set()
    view.join(15)
    assert rec.outcome is not None and not view.is_alive()
    assert all(len(got.get(c, [])) >= 10 for c in (core.CH_SCAN, core.CH_TRACKS, core.CH_PLOTS)), \
        {c: len(v) for c, v in got.items()}
    by_stamp = {round(s.stamp, 6): s for s in scans}
    for fs in got[core.CH_SCAN]:
        scan = by_stamp[round(_stamp(fs.timestamp), 6)]
        valid = [r * 0.01 for r in scan.ranges if math.isfinite(r) and scan.range_min <= r <= scan.range_max]
        assert [r for r in fs.ranges if not math.isnan(r)] == pytest.approx(valid)
    odom = {o.seq: o for o in rec.odom}
    for p in got[core.CH_PLOTS]:
        assert p["speed"] == pytest.approx(math.hypot(odom[p["seq"]].vx, odom[p["seq"]].vy) * 0.01)
