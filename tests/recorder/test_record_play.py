"""Record a lockstep run over Zenoh, read it back, and play it into a live planner."""
from __future__ import annotations

import threading
import time
from collections import Counter

import pytest
import yaml
from mcap.reader import make_reader

from services import registry
from services.recorder import shell as recorder
from services.recorder.play import graph_filter, play
from shared import codec
from shared.bus import ZenohBus
from shared.health import query_status
from shared.topics import CMD, EVENTS, TOPICS
from shared.zconfig import build_config, client_settings
from tests.conftest import SCENARIOS
from tests.system.pipeline import settings_for

KEY = {name: t.key("r1") for name, t in TOPICS.items()}
pytestmark = pytest.mark.zenoh

SEED = 3
OUTCOMES = ("success", "collision", "timeout", "blocked")


def _short_scenario(tmp_path, seconds: float = 4.0) -> str:
    """mixed20-15 (moving obstacles, cm) cut to ``seconds`` of simulation: a timeout."""
    sc = yaml.safe_load((SCENARIOS / "mixed20-15.yaml").read_text())
    sc["time_limit"] = seconds
    path = tmp_path / "short.yaml"
    path.write_text(yaml.safe_dump(sc))
    return str(path)


def _start(name: str, settings, stop: threading.Event) -> threading.Thread:
    t = threading.Thread(target=registry.load(name).main, args=(settings,), kwargs={"stop": stop},
                         name=name, daemon=True)
    t.start()
    return t


def _wait(cond, timeout_s: float, poll_s: float = 0.1) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(poll_s)
    return cond()


def _published(bus: ZenohBus, services: set[str]) -> dict[str, int]:
    """Messages published per key, summed over ``services``' health counters."""
    out: Counter = Counter()
    for s in query_status(bus.session, "r1", timeout_s=2.0):
        if s.health is not None and s.health.service in services:
            for key, th in s.health.topics.items():
                out[key] += th.published
    return {k: v for k, v in out.items() if v}


def _until_quiet(bus: ZenohBus, services: set[str], timeout_s: float = 20.0) -> dict[str, int]:
    """The publishers' counters once two readings half a second apart agree."""
    last: dict[str, int] | None = None
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        now = _published(bus, services)
        if now == last:
            return now
        last = now
        time.sleep(0.5)
    raise AssertionError(f"publishers did not go quiet: {last}")


def _commands(payloads) -> dict[int, tuple[float, float, str]]:
    """seq -> (vx, vy, status) of the commands (re-sends of a step are identical)."""
    out: dict[int, tuple[float, float, str]] = {}
    for p in payloads:
        c = codec.decode(CMD, p)
        assert out.setdefault(c.seq, (c.vx, c.vy, c.status)) == (c.vx, c.vy, c.status)
    return out


@pytest.mark.slow
def test_record_a_lockstep_run_and_replay_it_into_a_live_planner(router_endpoint, tmp_path):
    scenario = _short_scenario(tmp_path)
    out = tmp_path / "run.mcap"
    zen = client_settings(router_endpoint).model_dump()
    pipeline = ("world", "sensing", "tracking", "planner")
    # the world publishes nothing after the end (lockstep has no wall-clock deadline, so
    # the replay meets the same steps)
    over = {"world": {"exit_on_done": False, "final_period_s": 1000.0}}
    rstop, sstop = threading.Event(), threading.Event()
    threads = []
    with ZenohBus(build_config(client_settings(router_endpoint)), name="test") as bus:
        events = []
        bus.subscribe(EVENTS, events.append, depth=10_000)
        rec = recorder.Settings(out=str(out), zenoh=zen)
        rthread = _start("recorder", rec, rstop)
        assert _wait(lambda: any(s.alive and s.service == "recorder"
                                 for s in query_status(bus.session, "r1", 1.0)), 20)
        try:
            for name in pipeline:
                threads.append(_start(name, settings_for(name, router_endpoint, scenario, SEED, over), sstop))
            bus.spin(until=lambda: any(e.source == "world" and e.kind in OUTCOMES for e in events), duration=120)
            assert any(e.source == "world" and e.kind in OUTCOMES for e in events), "no outcome"
            published = _until_quiet(bus, set(pipeline))
            time.sleep(0.3)
        finally:
            rstop.set()
            rthread.join(15)
            sstop.set()
            for t in threads:
                t.join(15)
    assert not rthread.is_alive()

    # read back: one msgpack channel per key, as many messages as were published, all valid
    per_key: Counter = Counter()
    cmds, foxglove = [], Counter()
    with open(out, "rb") as f:
        for schema, ch, msg in make_reader(f).iter_messages():
            if ch.message_encoding == "msgpack":
                topic = TOPICS[ch.metadata["goanav_topic"]]
                assert ch.topic == topic.key("r1") and schema.encoding == "jsonschema"
                codec.decode(topic, msg.data)
                per_key[ch.topic] += 1
                assert msg.publish_time == round(codec.decode(topic, msg.data).stamp * 1e9)
                if topic is CMD:
                    cmds.append(msg.data)
            else:
                foxglove[ch.topic] += 1
    assert dict(per_key) == published
    assert {TOPICS[n].key("r1") for n in ("clock", "truth", "odom", "scan", "obstacles", "cmd")} <= set(per_key)
    assert foxglove["/scan"] == per_key[KEY["scan"]]
    assert foxglove["/tracks"] == per_key[KEY["obstacles"]]
    original = _commands(cmds)
    assert len(original) >= 30

    # play with the planner, then tracking and the planner, replaced by live ones (same
    # seed): the same commands
    for replaced in (["planner"], ["tracking", "planner"]):
        commands, counts = _replay(router_endpoint, scenario, out, replaced, over)
        assert commands == original, replaced
        assert counts.timeouts == 0
        assert counts.left_out.get(KEY["cmd"]) == per_key[KEY["cmd"]]
        assert KEY["cmd"] not in counts.by_key and KEY["plan_debug"] not in counts.by_key
    assert counts.left_out.get(KEY["obstacles"]) == per_key[KEY["obstacles"]]
    assert counts.by_key[KEY["odom"]] == per_key[KEY["odom"]]


def _replay(router: str, scenario: str, path, replaced: list[str], over):
    """Live ``replaced`` services fed by ``goanav play --replace ... --lockstep``: (the
    commands made, the player's counts)."""
    stop = threading.Event()
    with ZenohBus(build_config(client_settings(router)), name="player") as bus:
        live: list[bytes] = []
        bus.subscribe(CMD, live.append, depth=100_000, raw=True)
        threads = [_start(n, settings_for(n, router, scenario, SEED, over), stop) for n in replaced]
        try:
            assert _wait(lambda: set(replaced) <= {s.service for s in query_status(bus.session, "r1", 1.0)
                                                  if s.alive}, 20)
            counts = play(bus, str(path), keep=graph_filter(replaced), lockstep=True)
            bus.spin(duration=0.3)
        finally:
            stop.set()
            for t in threads:
                t.join(15)
    return _commands(live), counts
