"""``goanav status``: live services and their health, as a table or JSON; exit 1 when
nothing answers."""
from __future__ import annotations

import json
import os

import pytest

from services.cli import main
from shared import messages as m
from shared.topics import CMD, HEALTH
from shared.zconfig import build_config, client_settings

from tests.conftest import free_port

from .conftest import run_service, wait_for

pytestmark = pytest.mark.zenoh


def _services(router_endpoint, names, robot="r1"):
    started = [run_service(build_config(client_settings(router_endpoint)), n, robot=robot)
               for n in names]
    return started


def _stop(started):
    for t, stop, _ in started:
        stop.set()
    for t, _, _ in started:
        t.join(10)


def _wait_visible(session, robot, names):
    def ok():
        got = {str(r.ok.key_expr).rsplit("/", 1)[-1]
               for r in session.get(HEALTH.every(robot), timeout=1) if r.ok is not None}
        return set(names) <= got
    assert wait_for(ok, timeout_s=5)


def test_status_lists_every_live_service_as_json(router_endpoint, zbus, capsys):
    started = _services(router_endpoint, ["alpha", "beta"])
    try:
        observer = zbus("observer")
        _wait_visible(observer.session, "r1", ["alpha", "beta"])
        pub = observer.publisher(CMD)
        assert wait_for(lambda: observer._zpubs[pub.key].matching_status.matching)
        pub.put(m.VelocityCommand(stamp=0.0, seq=1, vx=0.0, vy=0.0))
        pub.put_bytes(b"junk")
        assert wait_for(lambda: all(s[2]["bus"].stats.malformed_total() == 1 for s in started))
        capsys.readouterr()
        rc = main(["status", "--router", router_endpoint, "--robot", "r1", "--timeout", "2",
                   "--json"])
        out = json.loads(capsys.readouterr().out)
        assert rc == 0
        assert out["robot"] == "r1" and out["router"] == router_endpoint
        rows = {r["service"]: r for r in out["services"]}
        assert set(rows) == {"alpha", "beta"}
        for name, row in rows.items():
            h = row["health"]
            assert row["alive"] is True and h["pid"] == os.getpid() and h["service"] == name
            assert h["topics"][CMD.key("r1")]["received"] == 2
            assert h["malformed"] == {"msgpack": 1} and h["topics"][CMD.key("r1")]["handled"] == 1
    finally:
        _stop(started)


def test_status_table_and_robot_filter(router_endpoint, zbus, capsys):
    started = _services(router_endpoint, ["gamma"], robot="r7")
    try:
        _wait_visible(zbus("observer").session, "r7", ["gamma"])
        capsys.readouterr()
        assert main(["status", "--router", router_endpoint, "--robot", "r7"]) == 0
        text = capsys.readouterr().out
        lines = text.splitlines()
        assert lines[0].startswith("robot r7: 1 live service(s)")
        assert lines[1].split()[:3] == ["SERVICE", "ALIVE", "PID"]
        assert lines[2].split()[:3] == ["gamma", "yes", str(os.getpid())]
        assert any(CMD.key("r7") in line for line in lines)
        # another robot's status does not show r7's services, and nothing answers: exit 1
        assert main(["status", "--router", router_endpoint, "--robot", "r1", "--timeout",
                     "0.5"]) == 1
        assert "no service of robot r1 answered" in capsys.readouterr().err
    finally:
        _stop(started)


def test_status_exits_1_when_no_router_answers(capsys):
    ep = f"tcp/127.0.0.1:{free_port()}"
    assert main(["status", "--router", ep, "--timeout", "0.5"]) == 1
    assert "cannot reach the router" in capsys.readouterr().err


def test_status_refuses_bad_settings(capsys):
    assert main(["status", "--timeout", "0"]) == 2
    assert main(["status", "--set", "zenoh.profile=secure"]) == 2  # no identity
    assert "identity" in capsys.readouterr().err
