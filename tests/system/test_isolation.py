"""Two systems on one machine at once, and lockstep on a loaded machine: each run reaches
exactly the episode of the same cores composed in one process (timings aside)."""
from __future__ import annotations

import functools
import json
import os
import re
import socket
import subprocess
import sys
import threading

import pytest

from services.compose import run_episode
from services.evaluation.runner import Job, run_job, run_job_zenoh, strip_timings
from services.world.core import WorldCore
from shared.scenario import load_scenario
from tests.conftest import ROOT
from tests.evaluation.conftest import FAST, TINY

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]

TIMINGS = ("plan_ms_p50", "plan_ms_p99")


def core_result(res: dict, seed: int) -> dict:
    """The seed-determined part of an episode result: the world's metrics, no timings."""
    keys = (set(WorldCore(load_scenario(TINY), seed).metrics()) | {"outcome"}) - set(TIMINGS)
    keys.discard("scenario")                        # a path in one, the name in the other
    return {k: res.get(k) for k in sorted(keys)}


def in_process(seed: int) -> dict:
    """The episode of the cores composed in this process (computed once per seed: it is
    deterministic, and two tests compare with seed 3's)."""
    return dict(_in_process(seed))


@functools.lru_cache(maxsize=None)
def _in_process(seed: int) -> dict:
    ep = run_episode(str(TINY), seed=seed, overrides={"planner": {"swarm_size": 20}})
    return core_result({**ep.outcome.data, "outcome": ep.outcome.kind}, seed)


def test_two_runs_at_once_each_reach_their_own_result(tmp_path):
    """Two `goanav up` at the same time, the graph's router port taken by a third process:
    each takes a free port of its own and ends with the episode of a run alone."""
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    taken = f"tcp/127.0.0.1:{holder.getsockname()[1]}"
    graph = tmp_path / "graph.yaml"
    text = (ROOT / "deploy" / "graph.yaml").read_text()
    graph.write_text(re.sub(r"listen: \S+", f"listen: {taken}", text))
    env = {**os.environ, "GOANAV_RUN_DIR": str(tmp_path / "runs"), "PYTHONUNBUFFERED": "1"}
    seeds = (3, 3)
    procs = [subprocess.Popen(
        [sys.executable, "-m", "services.cli", "up", "--scenario", str(TINY), "--seed", str(s),
         "--graph", str(graph), "--lockstep", "--headless", "--exit-on-done", "--json", "--picture",
         "none", "--wall-timeout", "400", *[a for f in FAST for a in ("--set", f)]],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for s in seeds]
    try:
        outs = [p.communicate(timeout=500) for p in procs]
    finally:
        holder.close()
        for p in procs:
            if p.poll() is None:
                p.kill()
    expected = in_process(3)
    ports = []
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err[-3000:]
        got = re.search(rf"{re.escape(taken)} is taken .*using (tcp/127\.0\.0\.1:\d+)", err)
        assert got, err[-3000:]
        ports.append(got.group(1))
        assert not re.search(r"'foreign_run': [1-9]", err)        # nothing crossed
        res = json.loads([ln for ln in out.splitlines() if ln.startswith("{")][-1])
        assert core_result(res, 3) == expected
    assert ports[0] != ports[1]
    assert not list((tmp_path / "runs").glob("*.json"))          # run files removed


def _hog() -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def test_lockstep_through_the_services_on_a_loaded_machine_gives_the_same_line():
    job = Job(str(TINY), "goa", 2, FAST)
    hogs = [_hog() for _ in range(2)]
    try:
        loaded = run_job_zenoh(job, wall_timeout_s=400)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    local = run_job(job)
    assert loaded["steps"] > 10 and loaded["transport"]["clock_mode"] == "lockstep"
    assert strip_timings(loaded) == strip_timings(local), loaded["transport"]


def test_a_hand_started_world_of_another_run_on_the_same_router_is_refused(router_endpoint):
    """A second world publishing on the router of a run: the run's services refuse its
    messages (counted), the run ends with its own episode."""
    from tests.system.pipeline import run_pipeline

    from services import registry

    from shared.bus import ZenohBus
    from shared.topics import ODOM
    from shared.zconfig import build_config, client_settings

    stop = threading.Event()
    world = registry.load("world")
    intruder = world.Settings(scenario=str(TINY), seed=5, clock_mode="lockstep", run="intruder",
                              zenoh={"connect": [router_endpoint]})
    t = threading.Thread(target=world.main, args=(intruder,), kwargs={"stop": stop}, daemon=True)
    t.start()
    seen: set[str] = set()
    spy = ZenohBus(build_config(client_settings(router_endpoint)), name="spy")
    spy.subscribe(ODOM, lambda o: seen.add(o.run), depth=10_000)
    try:
        rec = run_pipeline(router_endpoint, str(TINY), seed=3,
                           overrides={n: {"run": "mine"} for n in ("world", "sensing",
                                                                   "tracking", "planner")}
                           | {"planner": {"run": "mine", "swarm_size": 20}})
        spy.drain()
    finally:
        spy.close()
        stop.set()
        t.join(timeout=15)
    assert seen == {"intruder", "mine"}              # both worlds published on this router
    out = rec.outcome
    assert out is not None and out.run == "mine"
    assert core_result({**out.data, "outcome": out.kind}, 3) == in_process(3)
