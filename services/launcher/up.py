"""``goanav up``: the router and every service of the graph as separate processes, a
monitor with a live status line, the episode result as one JSON line, a picture at the end.
"""
from __future__ import annotations

import json
import math
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shared import messages as m
from shared.bus import ZenohBus
from shared.node import install_stop_signals
from shared.run import RunGate, new_run_id
from shared.topics import CMD, EVENTS, OBSTACLES, ODOM, SCAN, TRUTH
from shared.zconfig import build_config, client_settings

from .graph import command_lines, load_graph
from .runfile import (EndpointTaken, choose_router, endpoint_free, new_info, remove_run_file,
                      write_run_file)
from .supervisor import Supervisor

OUTCOMES = ("success", "collision", "timeout", "blocked")
RESULT_KEYS = ("outcome", "path_length", "arrival_time", "straight_distance", "min_clearance",
               "steps", "plan_ms_p50", "plan_ms_p99")


@dataclass
class Monitor:
    """What the launcher sees of the running system (a viewer: it may read truth)."""

    truth: m.WorldTruth | None = None
    scan: m.LaserScan | None = None
    obstacles: m.ObstacleList | None = None
    cmd: m.VelocityCommand | None = None
    outcome: m.Event | None = None
    trail: list[tuple[float, float]] = field(default_factory=list)
    events: list[m.Event] = field(default_factory=list)

    def on_odom(self, msg: m.Odometry) -> None:
        if not self.trail or self.trail[-1] != (msg.x, msg.y):
            self.trail.append((msg.x, msg.y))

    def on_event(self, msg: m.Event) -> None:
        self.events.append(msg)
        if msg.kind in OUTCOMES and msg.source == "world" and self.outcome is None:
            self.outcome = msg

    def status_line(self) -> str:
        t = self.truth
        if t is None:
            return "waiting for the world ..."
        r, g = t.robot, t.target
        dist = math.hypot(g.x - r.x, g.y - r.y)
        speed = math.hypot(r.vx, r.vy)
        n_obs = len(self.obstacles.obstacles) if self.obstacles else 0
        n_mov = sum(o.motion == "moving" for o in self.obstacles.obstacles) if self.obstacles else 0
        cmd = f"{self.cmd.status} {self.cmd.plan_ms:.1f} ms" if self.cmd else "-"
        return (f"t={t.stamp:6.1f} s step={t.seq:5d} robot=({r.x:6.1f},{r.y:6.1f}) "
                f"to target={dist:6.1f} speed={speed:4.1f}/s tracks={n_obs} ({n_mov} moving) "
                f"cmd={cmd} [{t.status}]")


def episode_result(outcome: m.Event, scenario: str | None, seed: int | None) -> dict[str, Any]:
    d = dict(outcome.data)
    d["outcome"] = outcome.kind
    res = {k: d.get(k) for k in RESULT_KEYS}
    res.update({k: v for k, v in d.items() if k not in res})
    res["scenario"] = scenario
    res["seed"] = seed
    return res


@dataclass
class LaunchPlan:
    """What ``goanav up`` starts on this machine: the router's argv (None when the router
    runs elsewhere), the processes' argvs, the router endpoint, the clients' connect timeout."""

    router: str
    router_argv: list[str] | None
    processes: list[tuple[str, list[str]]]
    connect_timeout_ms: int | None = None


def launch_plan(scenario: str, seed: int | None, *, graph_path: str | None = None,
                router: str | None = None, lockstep: bool = False,
                extra_settings: dict[str, dict[str, Any]] | None = None,
                hosts_path: str | None = None, host: str | None = None, run: str = "",
                pace: float | None = None, enable: tuple[str, ...] = ()) -> LaunchPlan:
    """The processes of the graph (default deploy/graph.yaml, all on this machine), or with
    ``host`` those of one host of the distributed profile ``hosts_path`` (default
    deploy/distributed/hosts.yaml). GraphError on a bad file or an unknown host.
    ``run``: the run id for every service; ``pace``: the world's lockstep pace."""
    from .graph import GraphError
    from .hosts import DEFAULT_HOSTS, select_host

    extra = {k: dict(v) for k, v in (extra_settings or {}).items()}
    if host is None:
        if hosts_path is not None:
            raise GraphError("--hosts needs --host NAME (which host's processes to start)")
        graph = load_graph(graph_path) if graph_path else load_graph()
        router = router or graph.router.listen
        return LaunchPlan(router, _router_argv(router),
                          command_lines(graph, router, scenario, seed, lockstep, extra,
                                        run=run, pace=pace, enable=enable))
    if graph_path is not None:
        raise GraphError("--graph and --host do not go together: the hosts file names its graph")
    sel = select_host(hosts_path or DEFAULT_HOSTS, host, router)
    for name in sel.processes:  # clients wait for a router that may start later
        extra[name] = {"zenoh.connect_timeout_ms": sel.connect_timeout_ms, **extra.get(name, {})}
    return LaunchPlan(sel.router, _router_argv(sel.router) if sel.run_router else None,
                      command_lines(sel.graph, sel.router, scenario, seed, lockstep, extra,
                                    only=sel.processes, run=run, pace=pace, enable=enable),
                      sel.connect_timeout_ms)


def _router_argv(listen: str) -> list[str]:
    return [sys.executable, "-m", "services.cli", "router", "--listen", listen]


def default_router(graph_path: str | None) -> str:
    """The graph's router endpoint (GraphError on a bad graph file)."""
    return (load_graph(graph_path) if graph_path else load_graph()).router.listen


def _router_ready(child, timeout_s: float = 30.0) -> bool:
    """Wait until the router child says it listens (True) or exits (False). After
    ``timeout_s`` without either: True (the clients' connect retry takes over)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(line.startswith("router listening on") for line in list(child.lines)):
            return True
        if child.proc.poll() is not None:
            child.reader.join(timeout=1.0)   # its last line (why) is printed
            return False
        time.sleep(0.02)
    return True


def _describe(run: str, scenario: str, seed: int | None, lockstep: bool,
              pace: float | None, router: str) -> str:
    how = "paced to the wall clock" if pace else "as fast as the pipeline"
    clock = (f"lockstep, pace {pace or 0:g} ({how}; reproducible)" if lockstep
             else "realtime (timing depends on the machine)")
    return (f"goanav up: run {run or '(the world names it)'}: {Path(scenario).stem} seed {seed}, "
            f"{clock}; router {router}\n")


def up(scenario: str, *, graph_path: str | None = None, router: str | None = None,
       seed: int | None = None, lockstep: bool = False, headless: bool = True,
       exit_on_done: bool = False, picture: str | None = None, wall_timeout_s: float | None = None,
       extra_settings: dict[str, dict[str, Any]] | None = None,
       hosts_path: str | None = None, host: str | None = None, pace: float | None = None,
       run: str | None = None, json_line: bool = False,
       stop: threading.Event | None = None, out=sys.stdout, err=sys.stderr,
       enable: tuple[str, ...] = ()) -> int:
    """Run the system (or, with ``host``, one host's share of the distributed profile
    ``hosts_path``) until the outcome (``exit_on_done``), a signal or ``wall_timeout_s``.

    ``router``: the endpoint (refused with exit 2 when taken); default the graph's when
    free, else a free loopback port. ``pace`` (implies lockstep): simulation s per wall s
    at most (0: as fast as the pipeline). ``run``: the run id (default a fresh one; with
    ``host`` none unless given: the services bind to the world's). The run file
    (services/launcher/runfile.py) lets other tools find the run."""
    from shared.scenario import ScenarioError, load_scenario

    try:
        sc = load_scenario(scenario)
    except ScenarioError as exc:
        err.write(f"goanav up: {exc}\n")
        return 2
    if seed is None:
        seed = sc.seed  # one run seed for every service
    lockstep = lockstep or pace is not None
    note = None
    try:
        if host is None:
            router, note = choose_router(router, default_router(graph_path))
        run = run if run is not None else (new_run_id() if host is None else "")
        plan = launch_plan(scenario, seed, graph_path=graph_path, router=router,
                           lockstep=lockstep, extra_settings=extra_settings,
                           hosts_path=hosts_path, host=host, run=run, pace=pace,
                           enable=enable)
        if plan.router_argv is not None and endpoint_free(plan.router) is False:
            raise EndpointTaken(f"router endpoint {plan.router} is already taken (another "
                                f"run?); give another --router")
    except EndpointTaken as exc:
        err.write(f"goanav up: {exc}\n")
        return 2
    router = plan.router
    if note:
        err.write(f"goanav up: {note}\n")
    err.write(_describe(run, scenario, seed, lockstep, pace, router))
    monitor_kw = {} if plan.connect_timeout_ms is None else {"connect_timeout_ms": plan.connect_timeout_ms}
    stop = stop or threading.Event()
    install_stop_signals(stop)
    sup = Supervisor(out=err)
    mon = Monitor()
    gate = RunGate(run)              # the monitor shows this run only
    tty = err.isatty()
    status_shown = [False]

    def clear_status() -> None:
        if tty and status_shown[0]:
            err.write("\r\033[K")
            status_shown[0] = False

    sup.on_line = clear_status
    rc = 0
    run_file = None
    try:
        if plan.router_argv is not None and not _router_ready(sup.start("router", plan.router_argv)):
            err.write(f"goanav up: the router could not listen on {router} (taken meanwhile? "
                      f"see its line above); stopping\n")
            return 2                 # nothing else started; the finally stops the router
        for name, argv in plan.processes:
            sup.start(name, argv)
        if run:
            run_file = write_run_file(new_info(run, router, scenario, seed,
                                               "lockstep" if lockstep else "realtime", pace))
            err.write(f"goanav up: run file {run_file} (goanav status / snapshot / run find "
                      f"this run), or: export GOANAV_ZENOH__CONNECT='[\"{router}\"]'\n")
        try:
            bus = ZenohBus(build_config(client_settings(router, **monitor_kw)), name="launcher")
        except Exception as exc:  # zenoh raises its own error types
            err.write(f"goanav up: cannot connect to the router at {router}: {exc}\n")
            return 1  # the finally below stops what was started
        with bus:
            g = gate.guard
            bus.subscribe(TRUTH, g(lambda x: setattr(mon, "truth", x)), depth=1)
            bus.subscribe(SCAN, g(lambda x: setattr(mon, "scan", x)), depth=1)
            bus.subscribe(OBSTACLES, g(lambda x: setattr(mon, "obstacles", x)), depth=1)
            bus.subscribe(CMD, g(lambda x: setattr(mon, "cmd", x)), depth=1)
            bus.subscribe(ODOM, g(mon.on_odom), depth=100_000)
            bus.subscribe(EVENTS, g(mon.on_event), depth=1000)
            start = time.monotonic()
            last_status = 0.0
            while not stop.is_set():
                bus.spin(duration=0.1)
                now = time.monotonic()
                if now - last_status > (0.2 if tty else 5.0):
                    line = mon.status_line()
                    with sup._lock:
                        if tty:
                            err.write("\r\033[K" + line)
                            status_shown[0] = True
                        else:
                            err.write("[status   ] " + line + "\n")
                        err.flush()
                    last_status = now
                # the router or the world gone, or a service that failed by itself (exit
                # code > 0: bad settings, no Zenoh); one killed by a signal may be
                # restarted by hand (a lockstep step waits for it)
                dead = [c for c in sup.exited() if c.name in ("router", "world")
                        or (c.proc.returncode or 0) > 0]
                if dead and not (mon.outcome and exit_on_done):
                    clear_status()
                    err.write(f"goanav up: {dead[0].name} exited with code "
                              f"{dead[0].proc.returncode}; stopping\n")
                    rc = 1
                    break
                if mon.outcome is not None and exit_on_done:
                    bus.spin(duration=0.3)  # let the last odom / events arrive
                    break
                if wall_timeout_s is not None and now - start > wall_timeout_s:
                    clear_status()
                    err.write(f"goanav up: no outcome within {wall_timeout_s:g} s wall time; stopping\n")
                    rc = 3
                    break
    finally:
        clear_status()
        codes = sup.stop()
        remove_run_file(run_file)
    if mon.outcome is not None:
        res = episode_result(mon.outcome, scenario, seed)
        truth = mon.truth
        if truth is not None:
            res.setdefault("unit", truth.unit)
            if res.get("seed") is None and getattr(truth, "seed", None) is not None:
                res["seed"] = truth.seed
        name = Path(scenario).stem
        stem = f"out/run-{name}-seed{res['seed'] if res.get('seed') is not None else 'default'}"
        pic = picture or f"{stem}.png"
        from services.viewer.summary import human_line, write_detail

        out.write((json.dumps(res) if json_line else human_line(res, name, res.get("seed"))) + "\n")
        out.flush()
        try:
            detail = write_detail(Path(pic).with_suffix(".json") if pic != "none" else f"{stem}.json",
                                  res, run=run or None)
            err.write(f"goanav up: the full episode line: {detail}\n")
        except OSError as exc:
            err.write(f"goanav up: could not write the episode line: {exc}\n")
        if pic != "none":
            try:
                from services.viewer.draw import save_picture

                save_picture(pic, truth=truth, obstacles=mon.obstacles, trail=mon.trail,
                             title=f"{name}, seed {res.get('seed')}: {human_line(res).split(',')[0]}")
                err.write(f"goanav up: picture of the run: {pic}\n")
            except Exception as exc:  # the result matters more than the picture
                err.write(f"goanav up: could not draw the picture: {exc}\n")
        if rc == 0 and res["outcome"] not in OUTCOMES:
            rc = 1
    bad = {n: c for n, c in codes.items() if c not in (0, -15, None)}
    if bad:
        err.write(f"goanav up: processes exited with errors: {bad}\n")
    return rc


def _fmt(v: Any) -> str:
    return f"{v:.1f}" if isinstance(v, (int, float)) else "-"
