"""Helpers for the fault tests: the router and the four services as separate processes,
started with the command lines `goanav up` uses (deploy/graph.yaml), a test-side recorder
of what a viewer sees (truth, commands, obstacles, events), kill -9 and restart.

Everything is stamped with the recorder's wall clock (``time.monotonic()``, s) when it
arrives; simulation time comes from the messages (``stamp``, s; ``seq``, steps).
"""
from __future__ import annotations

import json
import math
import os
import signal
import socket
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

from services.launcher.graph import command_lines, load_graph
from services.launcher.supervisor import Child, Supervisor
from shared import messages as m
from shared.bus import ZenohBus
from shared.health import ServiceStatus, query_status
from shared.topics import CMD, EVENTS, OBSTACLES, TRUTH
from shared.zconfig import build_config, client_settings

OUTCOMES = ("success", "collision", "timeout", "blocked")
SERVICES = ("world", "sensing", "tracking", "planner")


# ----------------------------------------------------------------------------- recording
@dataclass(frozen=True)
class Pose:
    """The robot in one truth message: arrival wall s, step, sim s, position, velocity."""

    wall: float
    seq: int
    t: float
    x: float
    y: float
    vx: float
    vy: float

    @property
    def still(self) -> bool:
        return self.vx == 0.0 and self.vy == 0.0


@dataclass
class Recorder:
    """A viewer on the bus (ZenohBus client of the router), spun in its own thread so that
    the arrival times do not depend on what the test thread does."""

    router: str
    poses: list[Pose] = field(default_factory=list)
    cmds: list[tuple[float, m.VelocityCommand]] = field(default_factory=list)
    obstacles: list[tuple[float, int, int]] = field(default_factory=list)  # (wall s, seq, n)
    events: list[tuple[float, m.Event]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._stop = threading.Event()
        self.bus = ZenohBus(build_config(client_settings(self.router)), name="fault-recorder")
        try:
            self.bus.subscribe(TRUTH, self._on_truth, depth=1_000_000)
            self.bus.subscribe(CMD, lambda c: self.cmds.append((time.monotonic(), c)),
                               depth=1_000_000)
            self.bus.subscribe(OBSTACLES,
                               lambda o: self.obstacles.append((time.monotonic(), o.seq,
                                                                len(o.obstacles))),
                               depth=1_000_000)
            self.bus.subscribe(EVENTS, lambda e: self.events.append((time.monotonic(), e)),
                               depth=100_000)
            self._thread = threading.Thread(target=self._spin, name="recorder", daemon=True)
            self._thread.start()
        except BaseException:
            self.bus.close()
            raise

    def _spin(self) -> None:
        self.bus.spin(until=self._stop.is_set, poll=0.01)

    def _on_truth(self, msg: m.WorldTruth) -> None:
        r = msg.robot
        self.poses.append(Pose(time.monotonic(), msg.seq, msg.stamp, r.x, r.y, r.vx, r.vy))

    def close(self) -> None:
        self._stop.set()
        if getattr(self, "_thread", None) is not None:
            self._thread.join(timeout=10)
        self.bus.close()

    def dump(self, path: Path) -> None:
        """Everything recorded, as JSON (for a look after a failure)."""
        data = {"poses": [asdict(p) for p in list(self.poses)],
                "cmds": [dict(wall=w, seq=c.seq, stamp=c.stamp, vx=c.vx, vy=c.vy, status=c.status,
                              plan_ms=c.plan_ms) for w, c in list(self.cmds)],
                "obstacles": list(self.obstacles),
                "events": [dict(wall=w, **e.model_dump()) for w, e in list(self.events)]}
        path.write_text(json.dumps(data, default=_jsonable))

    # -- queries (safe from the test thread: lists only grow) --------------------------
    def last(self) -> Pose | None:
        return self.poses[-1] if self.poses else None

    def outcome(self) -> m.Event | None:
        for _, e in list(self.events):
            if e.source == "world" and e.kind in OUTCOMES:
                return e
        return None

    def status(self, robot: str = "r1") -> dict[str, ServiceStatus]:
        """The live services that answer health (``goanav status``), by name."""
        rows = query_status(self.bus.session, robot, timeout_s=5.0)
        return {r.service: r for r in rows if r.alive and r.health is not None}

    def brake_events(self, which: str) -> list[tuple[float, m.Event]]:
        return [(w, e) for w, e in list(self.events)
                if e.source == "world" and e.data.get("brake") == which]

    def steps(self) -> list[Pose]:
        """One pose per step (the first copy of a repeated step), in step order."""
        seen: dict[int, Pose] = {}
        for p in list(self.poses):
            seen.setdefault(p.seq, p)
        return [seen[k] for k in sorted(seen)]


def wait_until(pred: Callable[[], Any], timeout_s: float, what: str,
               context: Callable[[], str] = lambda: "", poll_s: float = 0.02) -> Any:
    """Poll ``pred()`` until it returns something truthy (returned), or fail after
    ``timeout_s`` wall s saying ``what`` was awaited."""
    deadline = time.monotonic() + timeout_s
    while True:
        got = pred()
        if got:
            return got
        if time.monotonic() > deadline:
            raise AssertionError(f"no {what} within {timeout_s:g} wall s; {context()}")
        time.sleep(poll_s)


# ----------------------------------------------------------------------------- processes
def _port_open(endpoint: str) -> bool:
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
    try:
        with socket.create_connection((host, int(port)), timeout=0.2):
            return True
    except OSError:
        return False


class System:
    """Router + the graph's services as subprocesses (``python -m services.cli router`` /
    ``run SERVICE``, as `goanav up` starts them). Output goes to ``log_path``.
    :meth:`close` stops every process ever started (SIGTERM, then SIGKILL)."""

    def __init__(self, log_path: Path, router: str, scenario: str, seed: int,
                 settings: dict[str, dict[str, Any]] | None = None):
        self.router = router
        self.log_path = log_path
        self.argv = dict(command_lines(load_graph(), router, scenario, seed, False, settings))
        self.argv["router"] = [sys.executable, "-m", "services.cli", "router", "--listen", router]
        self.current: dict[str, Child] = {}
        self._log = open(log_path, "w", buffering=1)
        self.sup = Supervisor(out=self._log)

    def start(self, name: str) -> Child:
        assert name not in self.current or self.current[name].proc.poll() is not None, \
            f"{name} is running"
        self.current[name] = self.sup.start(name, self.argv[name])
        return self.current[name]

    def start_router(self, timeout_s: float = 60.0) -> None:
        self.start("router")
        wait_until(lambda: _port_open(self.router), timeout_s, f"router on {self.router}",
                   self.tail)

    def kill(self, name: str) -> None:
        """kill -9 the process (its process group: the service and nothing else), reaped."""
        child = self.current[name]
        os.killpg(child.proc.pid, signal.SIGKILL)
        child.proc.wait(timeout=30)

    def dead(self, clean_ok: tuple[str, ...] = ()) -> list[str]:
        """Processes that exited by themselves (not killed by us); an exit code 0 of
        the ones in ``clean_ok`` is fine (the world with ``exit_on_done``)."""
        return [f"{n} (rc {c.proc.returncode})" for n, c in self.current.items()
                if c.proc.poll() is not None and c.proc.returncode != -signal.SIGKILL
                and not (n in clean_ok and c.proc.returncode == 0)]

    def tail(self, n: int = 40) -> str:
        self._log.flush()
        try:
            lines = self.log_path.read_text().splitlines()
        except OSError:
            return ""
        return "process log tail:\n" + "\n".join(lines[-n:])

    def close(self) -> dict[str, int]:
        try:
            return self.sup.stop(timeout_s=10.0)
        finally:
            self._log.close()


# ----------------------------------------------------------------------------- analysis
def still_run(steps: list[Pose], after_seq: int, before_seq: int | None = None) -> list[Pose]:
    """The trailing run of still steps at one position among ``steps`` (one pose per step,
    in step order, see :meth:`Recorder.steps`) with ``after_seq < seq < before_seq``."""
    window = [p for p in steps if p.seq > after_seq and (before_seq is None or p.seq < before_seq)]
    run: list[Pose] = []
    for p in reversed(window):
        if not p.still or (run and (p.x, p.y) != (run[-1].x, run[-1].y)):
            break
        run.append(p)
    return run[::-1]


def first_moving(steps: list[Pose], after_seq: int, after_wall: float) -> Pose | None:
    """The first step after ``after_seq`` that arrived after ``after_wall`` with a
    non-zero velocity (the robot moved during the step that led to it)."""
    for p in steps:
        if p.seq > after_seq and p.wall > after_wall and not p.still:
            return p
    return None


def empty_lists_after(rec: Recorder, after_wall: float) -> dict[str, int]:
    """After ``after_wall``: how many obstacle lists were empty before the first non-empty
    one (a tracker that starts again has no confirmed track yet), and how many steps the
    robot moved meanwhile (truth seq up to the first non-empty list's)."""
    obs = [o for o in list(rec.obstacles) if o[0] > after_wall]
    if not obs:
        return {"empty_obstacle_lists": 0, "steps_moved_on_empty_lists": 0}
    full = next((o for o in obs if o[2] > 0), None)
    last_seq = full[1] if full is not None else math.inf
    empty = [o for o in obs if o[2] == 0 and o[1] < last_seq]
    moved = [p for p in rec.steps() if obs[0][1] < p.seq <= last_seq and not p.still]
    return {"empty_obstacle_lists": len(empty),
            "steps_moved_on_empty_lists": len(moved) if empty else 0}


def write_figures(path: Path, figures: dict[str, Any]) -> None:
    path.write_text(json.dumps(figures, indent=2, sort_keys=True, default=_jsonable))
    print(f"\n[faults] {path.name}: " + json.dumps(figures, sort_keys=True, default=_jsonable))


def _jsonable(x: Any) -> Any:
    if isinstance(x, Pose):
        return asdict(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return str(x)
