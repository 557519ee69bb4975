"""goa-mpc benchmark: wall time of one planning cycle (plan(), as the shell measures it) at
dt = 0.1 s with 30 tracked obstacles (10 moving), with and without static points (a wall
seen as 200 returns), holonomic and unicycle, next to the paper's planner (goa) on the
same scenes. Each scene is a running episode (warm start and route kept between cycles;
every 50 cycles the robot moves to the next scene, so the route is replanned). Figures
only, no assertions. With ``GOANAV_BENCH_BASELINE=DIR`` (a checkout of an earlier commit)
also the holonomic CPU p50 / p99 of both, each in its own process, alternately in the same
run, and the ratios old / new (``goa_mpc_cycle_old_vs_new``). Instructions per cycle
(callgrind, not moved by the load): tests/bench/instructions_goa_mpc.py.

    python -m tests.bench --only goa_mpc [--quick]
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench --only goa_mpc --quick
"""
from __future__ import annotations

import json
import os
import time
from typing import Any

import numpy as np

from services.planner.base import make_planner
from shared import messages as m
from tests.planner import sim

from .bench_planner import B, _cycle_scene
from . import stats
from .stats import summary


def _wall() -> list[list[float]]:
    ys = np.linspace(35.0, 65.0, 200)
    return np.stack([np.full_like(ys, 62.0), ys], 1).tolist()


def time_cycles(planner: str, n: int, points: bool = False, drive: str = "holonomic",
                clock=time.perf_counter) -> dict[str, Any]:
    """p50 / p99 of plan() over ``n`` cycles of a robot moving through the scenes
    (``clock``: wall time, or ``time.thread_time`` for the CPU time of this thread alone,
    which a shared machine's load does not inflate as much)."""
    pl = make_planner(planner)
    tgt = m.Target(stamp=0.0, x=90.0, y=50.0, tolerance=2.0)
    scenes = [_cycle_scene(s) for s in range(4)]
    wall = _wall() if points else []
    out = []
    for i in range(n + 10):
        obs, p = scenes[(i // 50) % len(scenes)]
        t = 0.1 * i
        p = p + np.array([0.02 * (i % 50), 0.0])                  # the robot creeps forward
        ol = sim.obstacle_list(obs, i, t).model_copy(update={"static_points": wall, "unit": "cm"})
        od = sim.odom(p, i, t, B).model_copy(update={"drive": drive, "unit": "cm"})
        t0 = clock()
        pl.plan(t, od, tgt, ol)
        if i >= 10:
            out.append(clock() - t0)
    return summary(out, "ms")


_CPU_CYCLES = """
import json, sys, time
from tests.bench.bench_goa_mpc import time_cycles
print(json.dumps(time_cycles("goa-mpc", int(sys.argv[1]), clock=time.thread_time)))
"""


def cycles_old_new(n: int, rounds: int = 2) -> dict[str, Any]:
    """Holonomic cycle p50 / p99 (CPU ms of the planning thread) of this checkout and
    of the one at $GOANAV_BENCH_BASELINE, alternately (``stats.cycles_old_new``)."""
    return stats.cycles_old_new(_CPU_CYCLES, n, rounds)


def run(quick: bool) -> dict:
    n = 60 if quick else 400
    cpu = time.thread_time
    extra = ({"goa_mpc_cycle_old_vs_new": cycles_old_new(n)}
             if os.environ.get("GOANAV_BENCH_BASELINE") else {})
    return {
        **extra,
        "goa_mpc_cycle_ms": time_cycles("goa-mpc", n),
        "goa_mpc_cycle_cpu_ms": time_cycles("goa-mpc", n, clock=cpu),
        "goa_mpc_cycle_points_cpu_ms": time_cycles("goa-mpc", n, points=True, clock=cpu),
        "goa_mpc_cycle_unicycle_cpu_ms": time_cycles("goa-mpc", n, drive="unicycle", clock=cpu),
        "goa_cycle_ms": time_cycles("goa", n),
        "goa_cycle_cpu_ms": time_cycles("goa", n, clock=cpu),
    }


if __name__ == "__main__":
    print(json.dumps(run(False), indent=1))
