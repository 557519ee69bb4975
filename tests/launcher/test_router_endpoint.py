"""The router endpoint of `goanav up` (a taken one is refused in one line, none asked for
gives a free port) and the run file through which the other tools find a run."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import pytest

from services.launcher import runfile
from services.launcher.runfile import EndpointTaken, choose_router, discover_router, live_runs
from tests.conftest import ROOT, SCENARIOS


@pytest.fixture
def taken():
    """A loopback port that another process (here: a plain listening socket) holds."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.bind(("127.0.0.1", 0))
    s.listen()
    try:
        yield f"tcp/127.0.0.1:{s.getsockname()[1]}"
    finally:
        s.close()


@pytest.fixture
def run_dir(tmp_path, monkeypatch):
    monkeypatch.setenv(runfile.RUN_DIR_ENV, str(tmp_path / "runs"))
    return tmp_path / "runs"


def _goanav(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "services.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, **(env or {})})


def test_a_taken_endpoint_asked_for_is_refused_and_none_asked_for_gives_a_free_port(taken):
    assert runfile.endpoint_free(taken) is False
    with pytest.raises(EndpointTaken, match="already taken"):
        choose_router(taken, "tcp/127.0.0.1:7447")
    ep, note = choose_router(None, taken)
    assert ep != taken and runfile.endpoint_free(ep) is True and taken in note
    free = runfile.free_endpoint()
    assert choose_router(None, free) == (free, None)
    assert choose_router(free, taken) == (free, None)


def test_up_on_a_taken_router_endpoint_gives_one_line_and_a_non_zero_exit(taken, run_dir):
    p = _goanav("up", "--scenario", str(SCENARIOS / "static30.yaml"), "--router", taken,
                "--lockstep", "--headless", "--exit-on-done", "--json", "--picture", "none")
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "already taken" in lines[0] and taken in lines[0], p.stderr
    assert "Traceback" not in p.stderr and p.stdout == ""
    assert not run_dir.exists() or not list(run_dir.iterdir())   # nothing was started


def test_router_on_a_taken_endpoint_gives_one_line(taken):
    p = _goanav("router", "--listen", taken)
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        f"goanav router: cannot listen on {taken}: the address is already in use"]


def test_run_files_of_live_launchers_are_found_and_stale_ones_dropped(run_dir):
    mine = runfile.new_info("aa11", "tcp/127.0.0.1:40001", "s.yaml", 3, "lockstep", 1.0)
    older = runfile.RunInfo(**{**mine.__dict__, "run": "bb22", "router": "tcp/127.0.0.1:40002",
                               "started_at": mine.started_at - 10})
    dead = runfile.RunInfo(**{**mine.__dict__, "run": "cc33", "pid": 2 ** 22 + 17})
    for info in (mine, older, dead):
        runfile.write_run_file(info)
    assert [r.run for r in live_runs()] == ["aa11", "bb22"]      # newest first
    assert not (run_dir / "cc33.json").exists()
    assert json.loads((run_dir / "aa11.json").read_text())["seed"] == 3
    router, info = discover_router("tool")
    assert router == "tcp/127.0.0.1:40001" and info.run == "aa11"
    runfile.remove_run_file(run_dir / "aa11.json")
    runfile.remove_run_file(run_dir / "bb22.json")
    assert discover_router("tool") == ("tcp/127.0.0.1:7447", None)


@pytest.mark.zenoh
def test_status_finds_the_run_through_its_run_file(router_endpoint, run_dir):
    """`goanav status` without --router asks the router named by the live run file."""
    runfile.write_run_file(runfile.new_info("dd44", router_endpoint, None, 1, "lockstep", None))
    p = _goanav("status", "--timeout", "1", env={runfile.RUN_DIR_ENV: str(run_dir)})
    assert f"via {router_endpoint}" in p.stdout, p.stderr
    assert "run dd44" in p.stderr and "Traceback" not in p.stderr
    # an explicit --router still wins
    p = _goanav("status", "--timeout", "1", "--router", router_endpoint.replace(
        router_endpoint.rsplit(":", 1)[1], "1"), env={runfile.RUN_DIR_ENV: str(run_dir)})
    assert "run dd44" not in p.stderr and p.returncode == 1


def test_a_router_that_cannot_listen_stops_the_launch_before_any_service(taken, run_dir,
                                                                         monkeypatch):
    """The endpoint was free when checked and taken before the router bound it."""
    import io

    from services.launcher import up as up_mod

    monkeypatch.setattr(up_mod, "endpoint_free", lambda ep: True)
    monkeypatch.setattr(up_mod, "choose_router", lambda asked, default: (asked, None))
    err = io.StringIO()
    rc = up_mod.up(str(SCENARIOS / "static30.yaml"), router=taken, lockstep=True,
                   exit_on_done=True, picture="none", out=io.StringIO(), err=err)
    text = err.getvalue()
    assert rc == 2 and "the router could not listen" in text, text
    assert "already in use" in text and "Traceback" not in text
    assert "[world" not in text and "[planner" not in text          # no service started


def test_goanav_run_without_a_router_takes_the_live_runs_and_an_explicit_one_wins(run_dir):
    from services.planner.shell import Settings
    from services.run_cli import find_run_router
    from shared.settings import load_settings

    runfile.write_run_file(runfile.new_info("ee55", "tcp/127.0.0.1:40005", None, 1, "lockstep", 0))
    s = load_settings(Settings)
    find_run_router(s, "goanav run planner")
    assert s.zenoh.connect == ["tcp/127.0.0.1:40005"]
    s = load_settings(Settings, flags={"zenoh": {"connect": ["tcp/127.0.0.1:40009"]}})
    find_run_router(s, "goanav run planner")
    assert s.zenoh.connect == ["tcp/127.0.0.1:40009"]


@pytest.mark.parametrize("run", ["3fa2b1c0d4e5", "123456789012", "12e456789012"])
def test_every_service_gets_the_run_id_and_the_world_the_pace(run):
    """Run ids that YAML would read as numbers still reach the services as strings."""
    from services.launcher.up import launch_plan
    from shared.settings import parse_set

    plan = launch_plan(str(SCENARIOS / "static30.yaml"), 4, run=run, pace=1.0, lockstep=True)
    for name, argv in plan.processes:
        sets = parse_set([argv[i + 1] for i, a in enumerate(argv) if a == "--set"])
        assert sets["run"] == run, name
        assert ("pace" in sets) == (name == "world") and sets.get("pace", 1.0) == 1.0
