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
from shared.topics import CMD, EVENTS, OBSTACLES, ODOM, SCAN, TRUTH
from shared.zconfig import build_config, client_settings

from .graph import command_lines, load_graph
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
                hosts_path: str | None = None, host: str | None = None,
                enable: tuple[str, ...] = ()) -> LaunchPlan:
    """The processes of the graph (default deploy/graph.yaml, all on this machine), or with
    ``host`` those of one host of the distributed profile ``hosts_path`` (default
    deploy/distributed/hosts.yaml). GraphError on a bad file or an unknown host."""
    from .graph import GraphError
    from .hosts import DEFAULT_HOSTS, select_host

    extra = {k: dict(v) for k, v in (extra_settings or {}).items()}
    if host is None:
        if hosts_path is not None:
            raise GraphError("--hosts needs --host NAME (which host's processes to start)")
        graph = load_graph(graph_path) if graph_path else load_graph()
        router = router or graph.router.listen
        return LaunchPlan(router, _router_argv(router),
                          command_lines(graph, router, scenario, seed, lockstep, extra, enable=enable))
    if graph_path is not None:
        raise GraphError("--graph and --host do not go together: the hosts file names its graph")
    sel = select_host(hosts_path or DEFAULT_HOSTS, host, router)
    for name in sel.processes:  # clients wait for a router that may start later
        extra[name] = {"zenoh.connect_timeout_ms": sel.connect_timeout_ms, **extra.get(name, {})}
    return LaunchPlan(sel.router, _router_argv(sel.router) if sel.run_router else None,
                      command_lines(sel.graph, sel.router, scenario, seed, lockstep, extra,
                                    only=sel.processes, enable=enable),
                      sel.connect_timeout_ms)


def _router_argv(listen: str) -> list[str]:
    return [sys.executable, "-m", "services.cli", "router", "--listen", listen]


def up(scenario: str, *, graph_path: str | None = None, router: str | None = None,
       seed: int | None = None, lockstep: bool = False, headless: bool = True,
       exit_on_done: bool = False, picture: str | None = None, wall_timeout_s: float | None = None,
       extra_settings: dict[str, dict[str, Any]] | None = None,
       hosts_path: str | None = None, host: str | None = None,
       stop: threading.Event | None = None, out=sys.stdout, err=sys.stderr,
       enable: tuple[str, ...] = ()) -> int:
    """Run the system (or, with ``host``, one host's share of the distributed profile
    ``hosts_path``) until the outcome (``exit_on_done``), a signal or ``wall_timeout_s``."""
    from shared.scenario import ScenarioError, load_scenario

    try:
        sc = load_scenario(scenario)
    except ScenarioError as exc:
        err.write(f"goanav up: {exc}\n")
        return 2
    if seed is None:
        seed = sc.seed  # one run seed for every service
    plan = launch_plan(scenario, seed, graph_path=graph_path, router=router, lockstep=lockstep,
                       extra_settings=extra_settings, hosts_path=hosts_path, host=host,
                       enable=enable)
    router = plan.router
    monitor_kw = {} if plan.connect_timeout_ms is None else {"connect_timeout_ms": plan.connect_timeout_ms}
    stop = stop or threading.Event()
    install_stop_signals(stop)
    sup = Supervisor(out=err)
    mon = Monitor()
    tty = err.isatty()
    status_shown = [False]

    def clear_status() -> None:
        if tty and status_shown[0]:
            err.write("\r\033[K")
            status_shown[0] = False

    sup.on_line = clear_status
    rc = 0
    try:
        if plan.router_argv is not None:
            sup.start("router", plan.router_argv)
        for name, argv in plan.processes:
            sup.start(name, argv)
        try:
            bus = ZenohBus(build_config(client_settings(router, **monitor_kw)), name="launcher")
        except Exception as exc:  # zenoh raises its own error types
            err.write(f"goanav up: cannot connect to the router at {router}: {exc}\n")
            return 1  # the finally below stops what was started
        with bus:
            bus.subscribe(TRUTH, lambda x: setattr(mon, "truth", x), depth=1)
            bus.subscribe(SCAN, lambda x: setattr(mon, "scan", x), depth=1)
            bus.subscribe(OBSTACLES, lambda x: setattr(mon, "obstacles", x), depth=1)
            bus.subscribe(CMD, lambda x: setattr(mon, "cmd", x), depth=1)
            bus.subscribe(ODOM, mon.on_odom, depth=100_000)
            bus.subscribe(EVENTS, mon.on_event, depth=1000)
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
                dead = [c for c in sup.exited() if c.name in ("router", "world")]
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
    if mon.outcome is not None:
        res = episode_result(mon.outcome, scenario, seed)
        out.write(json.dumps(res) + "\n")
        out.flush()
        pic = picture or f"out/run-{Path(scenario).stem}-seed{seed if seed is not None else 'default'}.png"
        if pic != "none":
            try:
                from services.viewer.draw import save_picture

                save_picture(pic, truth=mon.truth, obstacles=mon.obstacles, trail=mon.trail,
                             title=f"{Path(scenario).stem}: {res['outcome']}, path "
                                   f"{_fmt(res.get('path_length'))}, t {_fmt(res.get('arrival_time'))} s")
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
