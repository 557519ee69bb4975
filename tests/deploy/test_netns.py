"""goanav across three machines: the distributed profile (deploy/distributed/hosts.yaml)
run in three Linux network namespaces joined by a bridge in a fourth.

Host ``base`` (A) runs the router and the world, ``robot`` (B) sensing and tracking,
``planner`` (C) the planner, each with ``goanav up --hosts ... --host NAME`` inside its
namespace (``ip netns exec``), at the addresses the profile names. Non-loopback addresses
exist only inside these namespaces, which the fixture deletes afterwards (with the veths
and the bridge), even when a test fails. Skipped where namespaces cannot be made.
"""
from __future__ import annotations

import concurrent.futures
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

from services.launcher.hosts import load_hosts
from tests.conftest import QUICK, ROOT, SCENARIOS, SHORT

from . import netns

pytestmark = pytest.mark.zenoh

HOSTS = ROOT / "deploy" / "distributed" / "hosts.yaml"
STATIC30 = str(SCENARIOS / "static30.yaml")
EPISODE = str(SHORT)   # what the lockstep multi-host run drives: ~12 s of sim time
REALTIME = str(QUICK)  # what the realtime one drives: ~6 s (the wall clock is its pace)
CUT_S = 2.0          # wall s the planner's host is cut off
START_CM = 15.0      # cut once the robot has travelled this far from its start, cm


@pytest.fixture
def topo():
    reason = netns.unavailable()
    if reason:
        pytest.skip(f"no network namespaces here: {reason}")
    netns.sweep_stale()
    prof, _ = load_hosts(HOSTS)
    t = netns.Topology({name: h.address for name, h in prof.hosts.items()}).create()
    t.router = prof.router_endpoint()
    try:
        yield t
    finally:
        problems = t.close()
        left = netns.ours()
        assert not left, f"namespaces left behind: {left}"
        assert not [p for p in problems if "cannot delete" in p], problems


def _up(topo, host: str, tmp_path: Path, *extra: str,
        scenario: str = EPISODE) -> tuple[subprocess.Popen, Path, Path]:
    out, err = tmp_path / f"{host}.out", tmp_path / f"{host}.err"
    argv = [sys.executable, "-m", "services.cli", "up", "--hosts", str(HOSTS), "--host", host,
            "--scenario", scenario, "--headless", "--exit-on-done", "--json", "--picture", "none",
            "--wall-timeout", "75", *extra]
    with out.open("w") as fo, err.open("w") as fe:
        p = topo.popen(host, argv, cwd=ROOT, stdout=fo, stderr=fe)
    return p, out, err


def _wait_all(procs: dict, timeout_s: float) -> dict[str, int]:
    end = time.monotonic() + timeout_s
    codes = {}
    for host, (p, _, _) in procs.items():
        try:
            codes[host] = p.wait(timeout=max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            codes[host] = None
    return codes


def _episode(path: Path) -> dict:
    lines = [line for line in path.read_text().splitlines() if line.strip()]
    assert len(lines) == 1, f"{path.name}: expected one episode line, got {lines}"
    return json.loads(lines[0])


def _logs(procs: dict, host: str) -> str:
    return procs[host][2].read_text()


def _assert_success(res: dict) -> None:
    assert res["outcome"] == "success", res
    assert res["collided_with"] is None, res
    assert res["min_clearance"] is None or res["min_clearance"] > 0.0, res


def test_profile_places_router_and_services_on_their_hosts():
    prof, graph = load_hosts(HOSTS)
    assert prof.router_endpoint() == f"tcp/{prof.hosts[prof.router.host].address}:{prof.router.port}"
    placed = sorted(s for h in prof.hosts.values() for s in h.services)
    assert placed == sorted(p.name for p in graph.processes if p.enabled)
    assert prof.host_of("world") == prof.router.host


def test_launch_plan_starts_one_hosts_share_connecting_to_the_router_address():
    from services.launcher.up import launch_plan

    prof, _ = load_hosts(HOSTS)
    ep = prof.router_endpoint()
    robot = launch_plan(STATIC30, 1, hosts_path=str(HOSTS), host="robot")
    assert robot.router_argv is None and robot.router == ep
    assert [n for n, _ in robot.processes] == ["sensing", "tracking"]
    for _, argv in robot.processes:
        assert argv[argv.index("--router") + 1] == ep
        assert f"zenoh.connect_timeout_ms={prof.connect_timeout_ms}" in argv
    base = launch_plan(STATIC30, 1, hosts_path=str(HOSTS), host="base", lockstep=True)
    assert base.router_argv[-2:] == ["--listen", ep]
    assert [n for n, _ in base.processes] == ["world"] and "--lockstep" in base.processes[0][1]
    # the router's address is a setting: --router wins over the file
    moved = launch_plan(STATIC30, 1, hosts_path=str(HOSTS), host="planner",
                        router="tcp/192.0.2.7:7500")
    assert moved.processes[0][1][moved.processes[0][1].index("--router") + 1] == "tcp/192.0.2.7:7500"
    # without --host nothing changes: every process, loopback
    local = launch_plan(STATIC30, 1)
    assert local.router == "tcp/127.0.0.1:7447" and len(local.processes) == 4


def test_dry_run_prints_the_command_lines_of_a_host(capsys):
    from services.cli import main

    assert main(["up", "--hosts", str(HOSTS), "--host", "planner", "--scenario", STATIC30,
                 "--dry-run"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "the router runs on another host" in out[0]
    assert len(out) == 2 and "run planner" in out[1] and "tcp/10.231.0.1:7447" in out[1]


@pytest.mark.parametrize("body,needle", [
    ("router: {host: x}\nhosts: {a: {address: 10.0.0.1, services: [world, sensing, tracking, planner]}}\n",
     "not one of the hosts"),
    ("router: {host: a}\nhosts: {a: {address: 10.0.0.1, services: [world, sensing, tracking]},"
     " b: {address: 10.0.0.2, services: [planner, world]}}\n", "on two hosts"),
    ("router: {host: a}\nhosts: {a: {address: 10.0.0.1, services: [world, sensing, tracking]}}\n",
     "on no host"),
    ("router: {host: a}\nhosts: {a: {address: 10.0.0.1, services: [world, sensing, tracking, "
     "planner, nosuch]}}\n", "not in"),
    ("router: {host: a, endpoint: '10.0.0.1:7447'}\nhosts: {a: {address: 10.0.0.1, services: "
     "[world, sensing, tracking, planner]}}\n", "tcp/HOST:PORT"),
    ("router: {host: a}\nhosts: {a: {address: 'tcp/10.0.0.1', services: []}}\n", "address"),
])
def test_bad_hosts_files_name_the_file_and_the_problem(tmp_path, body, needle):
    from services.launcher.graph import GraphError

    f = tmp_path / "hosts.yaml"
    f.write_text(f"graph: {ROOT / 'deploy' / 'graph.yaml'}\n" + body)
    with pytest.raises(GraphError) as info:
        load_hosts(f)
    assert str(f) in str(info.value) and needle in str(info.value), str(info.value)


def test_unknown_host_is_refused_with_the_hosts_it_knows():
    from services.launcher.graph import GraphError
    from services.launcher.up import launch_plan

    with pytest.raises(GraphError, match="no host 'nope'.*base, robot, planner"):
        launch_plan(STATIC30, 1, hosts_path=str(HOSTS), host="nope")
    with pytest.raises(GraphError, match="--hosts needs --host"):
        launch_plan(STATIC30, 1, hosts_path=str(HOSTS))


def test_lockstep_across_three_hosts(topo, tmp_path):
    from services.compose import run_episode
    from shared.scenario import load_scenario

    # Lockstep waits for every step's inputs however long they take (no wall deadline):
    # deterministic even when a stage is slow at start-up on a loaded machine.
    procs = {}
    for host in ("planner", "robot", "base"):      # the router's host last: clients wait
        procs[host] = _up(topo, host, tmp_path, "--lockstep")
    # meanwhile the reference: the same cores composed in this process
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        reference = pool.submit(run_episode, EPISODE, seed=load_scenario(EPISODE).seed)
        codes = _wait_all(procs, 80)
        local = reference.result(timeout=120).outcome
    for host in procs:
        assert codes[host] == 0, f"{host}: exit {codes[host]}\n{_logs(procs, host)[-3000:]}"
    res = _episode(procs["base"][1])
    _assert_success(res)
    assert res["clock_mode"] == "lockstep"
    assert res["deadlines_missed"] == 0, res
    # the launchers on the other hosts saw the same episode over the links
    for host in ("robot", "planner"):
        other = _episode(procs[host][1])
        assert (other["outcome"], other["steps"], other["path_length"]) == \
            (res["outcome"], res["steps"], res["path_length"])
    # each host ran its own share, and the router listened on base's address
    base, robot, planner = (_logs(procs, h) for h in ("base", "robot", "planner"))
    assert f"router listening on {topo.router}" in base
    assert "[world    ]" in base and "[sensing  ]" not in base and "[planner  ]" not in base
    assert "[sensing  ]" in robot and "[tracking ]" in robot and "[world    ]" not in robot
    assert "[planner  ]" in planner and "[router   ]" not in planner and "[world    ]" not in planner
    # lockstep across the links is the same episode as the cores composed in one process
    assert res["seed"] == load_scenario(EPISODE).seed
    assert local.kind == res["outcome"]
    assert local.data["steps"] == res["steps"]
    assert local.data["path_length"] == pytest.approx(res["path_length"], abs=1e-9)


def _speed(r: dict) -> float:
    return math.hypot(r["vx"], r["vy"])


def test_planner_host_cut_for_two_seconds_in_realtime(topo, tmp_path):
    rec_file = tmp_path / "truth.jsonl"
    with (tmp_path / "recorder.err").open("w") as fe:    # host A's view of the truth
        recorder = topo.popen("base", [sys.executable, "-m", "tests.deploy.netns", "record",
                                       "--router", topo.router, "--out", str(rec_file),
                                       "--timeout", "90"], cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=fe)
    procs = {host: _up(topo, host, tmp_path, scenario=REALTIME)
             for host in ("base", "robot", "planner")}

    def truths() -> list[dict]:
        return [r for r in netns.read_records(rec_file) if "x" in r]

    end = time.monotonic() + 45
    while time.monotonic() < end:
        tr = truths()
        if tr and math.hypot(tr[-1]["x"] - tr[0]["x"], tr[-1]["y"] - tr[0]["y"]) >= START_CM \
                and _speed(tr[-1]) > 0:
            break
        if any(p.poll() is not None for p, _, _ in procs.values()):
            break
        time.sleep(0.02)
    else:
        pytest.fail(f"the robot did not get going: {truths()[-3:]}\n{_logs(procs, 'base')[-3000:]}")
    assert all(p.poll() is None for p, _, _ in procs.values()), \
        {h: _logs(procs, h)[-2000:] for h in procs}

    t_cut = time.monotonic()
    topo.cut("planner")
    try:
        time.sleep(CUT_S)
    finally:
        topo.restore("planner")
    t_restore = time.monotonic()

    codes = _wait_all(procs, 75)
    recorder.wait(timeout=15)
    for host in procs:
        assert codes[host] == 0, f"{host}: exit {codes[host]}\n{_logs(procs, host)[-3000:]}"
    res = _episode(procs["base"][1])
    _assert_success(res)
    assert res["clock_mode"] == "realtime"

    records = netns.read_records(rec_file)
    tr = [r for r in records if "x" in r]
    before = [r for r in tr if r["t"] < t_cut]
    blind = [r for r in tr if t_cut <= r["t"] < t_restore]
    after = [r for r in tr if r["t"] >= t_restore]
    assert any(_speed(r) > 0 for r in before), "the robot never moved before the cut"
    assert blind and _speed(blind[-1]) == 0.0, ("the robot did not stop while the planner was "
                                                f"cut off: speeds {[round(_speed(r), 2) for r in blind]}")
    # the stop: the first step of the still stretch that lasts until the restore
    i = len(blind) - 1
    while i > 0 and _speed(blind[i - 1]) == 0.0:
        i -= 1
    stopped, still = blind[i], blind[i:]
    assert all((r["x"], r["y"]) == (stopped["x"], stopped["y"]) for r in still), \
        "the robot moved while standing"
    assert len(still) >= 2, "the robot stood for less than two world steps while blind"
    moving = next((r for r in after if _speed(r) > 0.0), None)
    assert moving is not None, "the robot did not move again after the link came back"
    assert after[-1]["status"] == "success"
    brakes = [{"t_rel_cut_s": round(r["t"] - t_cut, 3), "kind": r["event"],
               **{k: r["data"].get(k) for k in ("brake", "reason", "steps", "wall_s") if k in r["data"]}}
              for r in records if r.get("source") == "world" and "brake" in (r.get("data") or {})]

    cmds_after = [r for r in records if "cmd" in r and r["t"] >= t_restore]

    def lag(c: dict) -> int | None:  # world steps between the command's step and now
        k = max((r["seq"] for r in tr if r["t"] <= c["t"]), default=None)
        return None if k is None else k - c["cmd"]

    first_cmd = cmds_after[0] if cmds_after else None
    fresh_cmd = next((c for c in cmds_after if (lag(c) or 0) <= 2), None)
    figures = {
        "cut_s": round(t_restore - t_cut, 3),
        "moving_at_cut": _speed(before[-1]) > 0,
        "cut_to_stop_s": round(max(0.0, stopped["t"] - t_cut), 3),
        "restore_to_moving_s": round(moving["t"] - t_restore, 3),
        "restore_to_first_cmd_s": None if first_cmd is None else round(first_cmd["t"] - t_restore, 3),
        "first_cmd_lag_steps": None if first_cmd is None else lag(first_cmd),
        "cmds_in_backlog": sum(1 for c in cmds_after if (lag(c) or 0) > 2),
        "restore_to_fresh_cmd_s": None if fresh_cmd is None else round(fresh_cmd["t"] - t_restore, 3),
        "world_steps_blind": len(blind),
        "stopped_steps": len(still),
        "world_brakes": res.get("brakes"),
        "world_braked_steps": res.get("braked_steps"),
        "brake_events": brakes,
        "arrival_time_s": res["arrival_time"],
        "path_length_cm": res["path_length"],
        "min_clearance_cm": res["min_clearance"],
        "steps": res["steps"],
    }
    (tmp_path / "cut.json").write_text(json.dumps(figures, indent=2) + "\n")
    print(f"\nplanner host cut {figures['cut_s']} s: robot stopped "
          f"{figures['cut_to_stop_s']} s after the cut, moved again "
          f"{figures['restore_to_moving_s']} s after the restore; {json.dumps(figures)}")
