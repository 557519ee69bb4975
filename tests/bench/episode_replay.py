"""A closed-loop episode's planner inputs, recorded once and replayed into a fresh planner:
the cycle time of goa-mpc on a real episode's scans (clutter: the static memory grows every
scan and the route's grid changes every cycle), without the world, sensing and tracking
around it. For the benchmarks only.

:func:`record` runs one lockstep episode in process (services.compose.run_episode) and
keeps, per cycle, the planner's arguments (time, odometry, target, obstacle list) as the
codec's bytes; :func:`replay` feeds them to a new planner of the same settings and returns
each cycle's time and command. The replay is the episode itself as long as the planner
answers as it did (the commands are compared: ``same``).

    python -m tests.bench.episode_replay deploy/scenarios/clutter.yaml --seed 1 [--steps 150]
"""
from __future__ import annotations

import argparse
import json
import time
from typing import Any, Callable

from shared import codec
from shared.topics import OBSTACLES, ODOM, TARGET

from .stats import summary

class _Enough(Exception):
    pass


Inputs = list[tuple[float, bytes, bytes | None, bytes | None]]


def record(scenario: str, seed: int, planner: str = "goa-mpc", steps: int | None = None
           ) -> tuple[Inputs, list[tuple[float, float, str]], dict]:
    """(inputs, commands (vx, vy, status), settings) of one episode (at most ``steps`` cycles)."""
    from services import compose

    inputs: Inputs = []
    cmds: list[tuple[float, float, str]] = []
    made: dict[str, Any] = {}
    build = compose.build_cores

    def cores(*a, **kw):
        world, sensing, tracking, plan = build(*a, **kw)
        inner = plan.plan

        def plan_rec(now, odom, target, obstacles):
            if steps is not None and len(inputs) >= steps:
                raise _Enough                                      # stop the episode here
            inputs.append((now, codec.encode(odom),
                           None if target is None else codec.encode(target),
                           None if obstacles is None else codec.encode(obstacles)))
            out = inner(now, odom, target, obstacles)
            cmds.append((out.cmd.vx, out.cmd.vy, out.cmd.status))
            return out

        plan.plan = plan_rec
        made["plan"] = plan
        return world, sensing, tracking, plan

    compose.build_cores = cores
    try:
        compose.run_episode(scenario, seed=seed, planner=planner)
    except _Enough:
        pass
    finally:
        compose.build_cores = build
    settings = compose.planner_settings(seed, planner, None)
    return inputs, cmds, settings


def decoded(inputs: Inputs) -> list[tuple]:
    """The recorded messages decoded (as the planner received them)."""
    return [(now, codec.decode(ODOM, od), None if tg is None else codec.decode(TARGET, tg),
             None if ol is None else codec.decode(OBSTACLES, ol)) for now, od, tg, ol in inputs]


def replay(msgs: list[tuple], settings: Any, clock: Callable[[], float] = time.thread_time
           ) -> tuple[list[float], list[tuple[float, float, str]]]:
    """(cycle times s, commands) of a new planner fed the decoded inputs ``msgs``."""
    from services.planner.base import make_planner

    pl = make_planner(settings.planner, settings)
    times, cmds = [], []
    for now, od, tg, ol in msgs:
        t0 = clock()
        out = pl.plan(now, od, tg, ol)
        times.append(clock() - t0)
        cmds.append((out.cmd.vx, out.cmd.vy, out.cmd.status))
    return times, cmds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--steps", type=int, default=None)
    a = ap.parse_args()
    inputs, cmds, settings = record(a.scenario, a.seed, steps=a.steps)
    times, again = replay(decoded(inputs), settings)
    print(json.dumps({"cycles": len(times), "same": again == cmds[:len(again)],
                      "cycle_cpu_ms": summary(times, "ms")}))


if __name__ == "__main__":
    main()
