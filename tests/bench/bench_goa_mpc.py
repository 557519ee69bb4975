"""goa-mpc benchmark: wall time of one planning cycle (plan(), as the shell measures it) at
dt = 0.1 s with 30 tracked obstacles (10 moving), with and without static points (a wall
seen as 200 returns), holonomic and unicycle, next to the paper's planner (goa) on the
same scenes. Each scene is a running episode (warm start and route kept between cycles;
every 50 cycles the robot moves to the next scene, so the route is replanned). And the
cycles of a closed-loop clutter episode (deploy/scenarios/clutter.yaml, seed 1: the static
memory grows every scan, the route's grid changes every cycle): its planner inputs recorded
once (tests/bench/episode_replay.py) and replayed into a new planner, the CPU time of each
cycle the least of three replays (``goa_mpc_clutter_episode_cpu_ms``, with whether the
replay gave the episode's commands). Figures only, no assertions. With
``GOANAV_BENCH_BASELINE=DIR`` (a checkout of an earlier commit) also the holonomic CPU p50 /
p99 of both, and the clutter episode's, each in its own process, alternately in the same
run, and the ratios old / new (``goa_mpc_cycle_old_vs_new``,
``goa_mpc_clutter_old_vs_new``). Instructions per cycle (callgrind, not moved by the
load): tests/bench/instructions_goa_mpc.py.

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


CLUTTER = "deploy/scenarios/clutter.yaml"

_REPLAY = """
import json, pickle, sys, time
import numpy as np
from shared import codec
from shared.topics import OBSTACLES, ODOM, TARGET
from services.compose import planner_settings
from services.planner.base import make_planner
inputs = pickle.load(open({path!r}, "rb"))[:int(sys.argv[1])]
msgs = [(now, codec.decode(ODOM, od), None if tg is None else codec.decode(TARGET, tg),
         None if ol is None else codec.decode(OBSTACLES, ol)) for now, od, tg, ol in inputs]
T = []
for _ in range({rounds}):
    pl = make_planner("goa-mpc", planner_settings({seed}, "goa-mpc", None))
    t = []
    for now, od, tg, ol in msgs:
        t0 = time.thread_time()
        pl.plan(now, od, tg, ol)
        t.append(time.thread_time() - t0)
    T.append(t)
x = np.min(np.array(T), axis=0) * 1e3
print(json.dumps({{"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99))}}))
"""


def clutter_episode(steps: int | None, rounds: int = 3, seed: int = 1) -> dict[str, Any]:
    """CPU ms per cycle of goa-mpc over a clutter episode's recorded planner inputs (at
    most ``steps`` cycles): the least of ``rounds`` replays per cycle, p50 / p99; with
    $GOANAV_BENCH_BASELINE also that checkout's on the same inputs, alternately."""
    from .episode_replay import decoded, record, replay

    inputs, cmds, settings = record(CLUTTER, seed, steps=steps)
    msgs = decoded(inputs)
    T, same = [], True
    for _ in range(rounds):
        t, c = replay(msgs, settings)
        T.append(t)
        same &= c == cmds
    out: dict[str, Any] = {"goa_mpc_clutter_episode_cpu_ms": {
        **summary(np.min(np.array(T), axis=0), "ms"), "same_commands": same}}
    if os.environ.get("GOANAV_BENCH_BASELINE"):
        import pickle
        import tempfile

        with tempfile.NamedTemporaryFile(suffix=".pkl", delete=False) as f:
            pickle.dump(inputs, f)
        try:
            script = _REPLAY.format(path=f.name, rounds=rounds, seed=seed)
            out["goa_mpc_clutter_old_vs_new"] = stats.cycles_old_new(script, len(inputs), 1)
        finally:
            os.unlink(f.name)
    return out


def run(quick: bool) -> dict:
    n = 60 if quick else 400
    cpu = time.thread_time
    extra = ({"goa_mpc_cycle_old_vs_new": cycles_old_new(n)}
             if os.environ.get("GOANAV_BENCH_BASELINE") else {})
    return {
        **extra,
        **clutter_episode(100 if quick else None),
        "goa_mpc_cycle_ms": time_cycles("goa-mpc", n),
        "goa_mpc_cycle_cpu_ms": time_cycles("goa-mpc", n, clock=cpu),
        "goa_mpc_cycle_points_cpu_ms": time_cycles("goa-mpc", n, points=True, clock=cpu),
        "goa_mpc_cycle_unicycle_cpu_ms": time_cycles("goa-mpc", n, drive="unicycle", clock=cpu),
        "goa_cycle_ms": time_cycles("goa", n),
        "goa_cycle_cpu_ms": time_cycles("goa", n, clock=cpu),
    }


if __name__ == "__main__":
    print(json.dumps(run(False), indent=1))
