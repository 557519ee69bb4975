"""Health replies and liveliness tokens: every service that runs through run_node gets them."""
from __future__ import annotations

import os
import socket

import msgpack
import pytest

from shared import codec, messages as m
from shared.bus import Rejected
from shared.health import HealthServer, build_health, health_payload, merge_status
from shared.topics import ALIVE, CMD, HEALTH, ODOM, TOPICS
from shared.zconfig import build_config, client_settings

from .conftest import run_service, wait_for


def cmd(seq: int) -> m.VelocityCommand:
    return m.VelocityCommand(stamp=0.1 * max(seq, 0), seq=seq, vx=1.0, vy=0.0)


def decode_health(payload: bytes) -> m.Health:
    return codec.decode_as(m.Health, payload, HEALTH.name, m.SCHEMA_VERSION)


# ------------------------------------------------------------------ keys and pure parts
def test_service_keys_come_from_the_registry_and_are_not_topics():
    assert ALIVE.key("r1", "planner") == "goanav/r1/alive/planner"
    assert HEALTH.key("r2", "world") == "goanav/r2/health/world"
    assert ALIVE.every("r1") == "goanav/r1/alive/**"
    assert ALIVE.service_of("goanav/r1/alive/sensing", "r1") == "sensing"
    for bad in ("goanav/r2/alive/sensing", "goanav/r1/alive/a/b", "goanav/r1/alive/"):
        with pytest.raises(ValueError):
            ALIVE.service_of(bad, "r1")
    for robot, svc in (("r1", "a/b"), ("r1", "*"), ("", "x"), ("r/1", "x")):
        with pytest.raises(ValueError):
            HEALTH.key(robot, svc)
    assert "alive" not in TOPICS and "health" not in TOPICS


def test_build_health_sums_the_counters_of_every_key_expression():
    stats = {"topics": {
        "goanav/r1/cmd": {"received": 5, "handled": 3, "published": 0, "stale_dropped": 1,
                          "malformed": {"msgpack": 1}, "rejected": {"seq_not_newer": 1},
                          "handler_errors": 0},
        "goanav/r1/odom": {"received": 2, "handled": 1, "published": 7, "stale_dropped": 0,
                           "malformed": {"msgpack": 2, "validation": 1}, "rejected": {},
                           "handler_errors": 1}},
        "tick_errors": 4, "last_error": "boom"}
    h = build_health(stats, service="s", robot="r1", pid=9, host="h", uptime_s=3.5,
                     wall_time_s=100.0, loop_age_s=0.25, extra={"k": 1})
    assert (h.messages_in, h.messages_out, h.stale_dropped) == (7, 7, 1)
    assert h.malformed == {"msgpack": 3, "validation": 1}
    assert h.rejected == {"seq_not_newer": 1}
    assert (h.handler_errors, h.tick_errors, h.last_error) == (1, 4, "boom")
    assert h.topics["goanav/r1/odom"].published == 7 and h.extra == {"k": 1}
    assert decode_health(health_payload(h)) == h


def test_unencodable_extra_is_replaced_so_the_counters_still_get_out():
    h = build_health({"topics": {}}, service="s", robot="r1", pid=1, host="h", uptime_s=0,
                     wall_time_s=0, extra={"obj": object()})
    back = decode_health(health_payload(h))
    assert back.service == "s" and "not encodable" in back.extra["error"]


def test_merge_status_lists_live_services_without_a_reply():
    h = build_health({"topics": {}}, service="b", robot="r1", pid=1, host="h", uptime_s=0,
                     wall_time_s=0)
    rows = merge_status(["a", "b"], [h], ["bad reply"])
    assert [(r.service, r.alive, r.health is not None) for r in rows] == [
        ("?", False, False), ("a", True, False), ("b", True, True)]
    assert rows[1].error == "no health reply"


# ------------------------------------------------------------------ memory bus
def test_memory_bus_keeps_the_same_counters(hub):
    tx, rx = hub.bus(name="tx"), hub.bus(name="rx")
    seen = []

    def on_cmd(msg):
        if seen and msg.seq <= seen[-1]:
            raise Rejected("seq_not_newer")
        if msg.vx < 0:
            raise RuntimeError("negative")
        seen.append(msg.seq)

    rx.subscribe(CMD, on_cmd)
    rx.subscribe(ODOM, lambda msg: None, depth=1)
    pub = tx.publisher(CMD)
    for seq in (1, 2, 2, 0):
        pub.put(cmd(seq))
    pub.put(m.VelocityCommand(stamp=1.0, seq=5, vx=-1.0, vy=0.0))
    pub.put_bytes(b"\xc1")
    pub.put_bytes(msgpack.packb({"stamp": 1.0, "vx": "fast", "vy": 0.0}))
    for i in range(3):
        tx.publish(ODOM, m.Odometry(stamp=float(i), seq=i, x=0, y=0, radius=1, max_speed=1, dt=0.1))
    rx.drain()
    h = rx.health()
    key = CMD.key("r1")
    assert seen == [1, 2]
    assert h.topics[key].received == 7 and h.topics[key].handled == 2
    assert h.topics[key].rejected == {"seq_not_newer": 2}
    assert h.malformed == {"msgpack": 1, "validation": 1}
    assert h.handler_errors == 1 and "validation" in h.last_error  # the last error seen
    assert h.topics[ODOM.key("r1")].stale_dropped == 2 and h.stale_dropped == 2
    assert h.messages_in == 10
    assert h.pid == os.getpid() and h.host == socket.gethostname() and h.service == "rx"
    assert h.loop_age_s is None  # no run_node loop
    out = tx.health()
    assert out.messages_out == 10 and out.topics[key].published == 7


def test_serve_health_on_a_memory_bus_only_names_the_service(hub):
    bus = hub.bus(name="bus-name")
    bus.serve_health("planner", extra_fn=lambda: {"swarm": 40})
    bus.serve_health("other")  # idempotent: the first call wins
    h = bus.health()
    assert h.service == "planner" and h.extra == {"swarm": 40}


# ------------------------------------------------------------------ over zenoh
def _get_health(session, key: str, timeout_s: float = 2.0) -> list[m.Health]:
    return [decode_health(r.ok.payload.to_bytes()) for r in session.get(key, timeout=timeout_s)
            if r.ok is not None]


@pytest.mark.zenoh
def test_run_node_serves_health_and_holds_a_liveliness_token(router_endpoint, zbus):
    observer = zbus("observer")
    tokens = []
    lsub = observer.session.liveliness().declare_subscriber(
        ALIVE.every("r1"), lambda s: tokens.append((str(s.kind), str(s.key_expr))), history=True)
    try:
        t, stop, box = run_service(build_config(client_settings(router_endpoint)), "echo",
                                   tick_fails=2)
        alive_key = ALIVE.key("r1", "echo")
        assert wait_for(lambda: any(k == alive_key and "PUT" in kind for kind, k in tokens))
        pub = observer.publisher(CMD)
        zpub = observer._zpubs[pub.key]
        assert wait_for(lambda: zpub.matching_status.matching)  # the service subscribed
        for seq in (1, 2, 2):
            pub.put(cmd(seq))
        pub.put_bytes(b"\x00\x01garbage")
        node = box["node"]
        assert wait_for(lambda: node.seen == 2 and box["bus"].stats.malformed_total() == 1)

        def current():
            got = _get_health(observer.session, HEALTH.key("r1", "echo"))
            return got[0] if got else None

        assert wait_for(lambda: (h := current()) is not None and h.extra.get("seen") == 2,
                        timeout_s=5)
        h = current()
        key = CMD.key("r1")
        assert (h.service, h.robot, h.pid, h.host) == ("echo", "r1", os.getpid(),
                                                       socket.gethostname())
        assert h.uptime_s > 0 and h.loop_age_s is not None
        assert h.topics[key].received == 4 and h.topics[key].handled == 2
        assert h.topics[key].rejected == {"seq_not_newer": 1} and h.malformed == {"msgpack": 1}
        assert h.tick_errors == 2 and h.extra == {"seen": 2, "last_seq": 2}
        # the status side sees it too (a liveliness query through the router: asked again
        # until it answers, as a loaded machine can let one query time out)
        def alive() -> list[str]:
            return [ALIVE.service_of(str(r.ok.key_expr), "r1")
                    for r in observer.session.liveliness().get(ALIVE.every("r1"), timeout=2)
                    if r.ok is not None]

        assert wait_for(lambda: alive() == ["echo"], timeout_s=30)

        stop.set()
        t.join(10)
        assert not t.is_alive()
        assert wait_for(lambda: any(k == alive_key and "DELETE" in kind for kind, k in tokens))
        assert list(observer.session.liveliness().get(ALIVE.every("r1"), timeout=1)) == []
        assert _get_health(observer.session, HEALTH.key("r1", "echo"), 1.0) == []
    finally:
        lsub.undeclare()


@pytest.mark.zenoh
def test_failing_health_extras_and_snapshots_never_crash_the_service(router_endpoint, zbus):
    observer = zbus("observer")
    t, stop, box = run_service(build_config(client_settings(router_endpoint)), "flaky",
                               extra_fails=True)
    try:
        key = HEALTH.key("r1", "flaky")
        assert wait_for(lambda: bool(_get_health(observer.session, key, 1.0)))
        for _ in range(20):
            replies = _get_health(observer.session, key, 1.0)
        assert "extra failed on purpose" in replies[0].extra["error"]
        pub = observer.publisher(CMD)
        assert wait_for(lambda: observer._zpubs[pub.key].matching_status.matching)
        pub.put(cmd(7))
        assert wait_for(lambda: box["node"].seen == 1)  # still handling messages
        assert t.is_alive()
    finally:
        stop.set()
        t.join(10)

    # a snapshot that raises: an error reply, counted, and the server keeps answering
    calls = []

    def snapshot():
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("snapshot broke")
        return build_health({"topics": {}}, service="raw", robot="r1", pid=1, host="h",
                            uptime_s=0, wall_time_s=0)

    server = HealthServer(observer.session, "r1", "raw", snapshot)
    try:
        other = zbus("asker").session
        first = list(other.get(HEALTH.key("r1", "raw"), timeout=2))
        assert len(first) == 1 and first[0].ok is None
        assert b"snapshot broke" in first[0].err.payload.to_bytes()
        assert [h.service for h in _get_health(other, HEALTH.key("r1", "raw"))] == ["raw"]
        assert server.errors == 1 and server.queries == 2
    finally:
        server.close()
