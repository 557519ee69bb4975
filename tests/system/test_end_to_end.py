"""The whole system: four services over Zenoh, against the same cores composed in one
process; `goanav up` as separate processes."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from services.compose import run_episode
from tests.conftest import ROOT, SCENARIOS, SHORT, free_port

from .pipeline import run_pipeline

pytestmark = pytest.mark.zenoh

PAPER = ["static30", "dynamic45", "dynamic-target", "dynamic-target-static30", "mixed20-15"]


def test_lockstep_over_zenoh_equals_the_cores_in_one_process(router_endpoint):
    scenario = str(SCENARIOS / "mixed20-15.yaml")
    rec = run_pipeline(router_endpoint, scenario, seed=3)
    ep = run_episode(scenario, seed=3)
    assert rec.outcome is not None
    zen = rec.trajectory()
    local = ep.trajectory[: len(zen)]
    assert len(zen) >= 50
    assert zen == local, "trajectories differ step for step"
    assert rec.outcome.kind == ep.outcome.kind
    assert rec.outcome.data["steps"] == ep.outcome.data["steps"]
    assert rec.outcome.data["path_length"] == pytest.approx(ep.outcome.data["path_length"], abs=1e-9)


@pytest.mark.parametrize("name", PAPER)
def test_paper_scenarios_reach_the_target_without_collision(router_endpoint, name):
    rec = run_pipeline(router_endpoint, str(SCENARIOS / f"{name}.yaml"), seed=1)
    out = rec.outcome
    assert out is not None, "no outcome"
    assert out.kind == "success", (out.kind, out.detail, out.data)
    # min_clearance is None where the scenario has no obstacle at all
    assert out.data["min_clearance"] is None or out.data["min_clearance"] > 0.0
    assert out.data["arrival_time"] is not None


def test_start_order_does_not_matter(router_endpoint):
    """The planner first, the world last: still one deterministic episode."""
    scenario = str(SHORT)
    rec = run_pipeline(router_endpoint, scenario, seed=2,
                       start_order=("planner", "tracking", "sensing", "world"))
    assert rec.outcome is not None and rec.outcome.kind == "success"
    assert rec.trajectory() == run_episode(scenario, seed=2).trajectory[: len(rec.trajectory())]


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def _goanav(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "services.cli", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_up_exit_on_done_prints_the_episode_line(tmp_path):
    router = f"tcp/127.0.0.1:{free_port()}"
    pic = tmp_path / "run.png"
    p = _goanav("up", "--scenario", str(SHORT), "--lockstep", "--headless",
                "--exit-on-done", "--json", "--router", router, "--picture", str(pic), "--wall-timeout", "240")
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err[-3000:]
    lines = [line for line in out.splitlines() if line.strip()]
    assert len(lines) == 1, out
    res = json.loads(lines[0])
    for key in ("outcome", "path_length", "arrival_time", "straight_distance", "min_clearance",
                "steps", "plan_ms_p50", "plan_ms_p99"):
        assert key in res, key
    assert res["outcome"] == "success"
    # arrival is within the goal tolerance (2 cm) of the target: the path can be that much
    # shorter than the straight line to the target itself
    assert res["path_length"] >= res["straight_distance"] - 2.0 and res["straight_distance"] > 50
    assert pic.exists() and pic.stat().st_size > 10_000
    # every service's log lines are prefixed with its name
    for name in ("router", "world", "sensing", "tracking", "planner"):
        assert f"[{name:<9}]" in err, name


def test_up_is_stopped_by_sigterm_leaving_no_process(tmp_path):
    router = f"tcp/127.0.0.1:{free_port()}"
    p = _goanav("up", "--scenario", str(SHORT), "--headless",
                "--router", router, "--picture", "none")
    try:
        deadline = time.monotonic() + 60
        kids: list[int] = []
        while time.monotonic() < deadline and len(kids) < 5:
            time.sleep(0.2)
            kids = _children(p.pid)
        assert len(kids) == 5, f"expected router + 4 services, saw {kids}"
        time.sleep(2.0)  # let them connect and run a little
        p.send_signal(signal.SIGTERM)
        p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.1)
    assert not any(_alive(k) for k in kids), "processes left behind"
