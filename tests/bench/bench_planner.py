"""Planner benchmark: wall time of one planning cycle (N = 100 grasshoppers, 30 tracked
obstacles, GOA mode), and planning quality on simulated episodes (tests/planner/sim.py:
a holonomic robot integrating its own commands, perfect tracking within 25 cm) for the
choices documented in docs/planner.md. Figures only, no assertions.

    python -m tests.bench --only planner [--quick]
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench --only planner --quick   # old vs new cycle
    python -m tests.bench.bench_planner --profile [--cycles 100]          # where a cycle goes
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench.bench_planner --instructions --cycles 20
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench.bench_planner --old-new [--cycles 300]
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench.bench_planner --pieces   # Table 2 sample
    python -m tests.bench.bench_planner --sweep variant|lambda|iterations|lookahead|escape [--seeds 20]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from services.planner.base import PlannerParams
from services.planner.core import GOAPlanner
from shared import messages as m
from tests.planner import sim

from . import stats
from .stats import summary

B = m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)
SENSE_RANGE = 25.0   # cm, the scenarios' laser range


def _cycle_scene(seed: int) -> tuple[list[sim.Obs], np.ndarray]:
    """30 obstacles (10 moving) around the robot, one of them on the way to the target."""
    rng = np.random.default_rng(seed)
    obs = [sim.Obs("circle", 58.0, 50.0, radius=4.0)]            # in the way: GOA runs
    while len(obs) < 30:
        x, y = rng.uniform(30, 70, 2)
        if np.hypot(x - 50, y - 50) < 7:
            continue
        v = rng.uniform(-2.5, 2.5, 2) if len(obs) > 20 else np.zeros(2)
        if rng.uniform() < 0.5:
            obs.append(sim.Obs("circle", x, y, radius=float(rng.uniform(1.5, 3.25)), vx=v[0], vy=v[1]))
        else:
            obs.append(sim.Obs("box", x, y, length=float(rng.uniform(3, 7)), width=float(rng.uniform(2, 3.5)),
                               theta=float(rng.uniform(0, np.pi)), vx=v[0], vy=v[1]))
    return obs, np.array([50.0, 50.0])


def time_cycles(n: int, params: PlannerParams | None = None) -> dict[str, Any]:
    """p50 / p99 of plan() (the shell measures the same span), 30 tracked obstacles."""
    params = params or PlannerParams()
    pl = GOAPlanner(params)
    samples: dict[str, list[float]] = {"optimised": [], "straight": [], "other": []}
    escape: list[float] = []
    tgt = m.Target(stamp=0.0, x=90.0, y=50.0, tolerance=2.0)
    scenes = [_cycle_scene(s) for s in range(8)]
    clock = time.perf_counter
    for i in range(n + 20):
        obs, p = scenes[i % len(scenes)]
        p = p + np.random.default_rng(i).uniform(-0.5, 0.5, 2)
        ol = sim.obstacle_list(obs, i, 0.1 * i)
        od = sim.odom(p, i, 0.1 * i, B)
        pl.reset()                        # a fresh cycle (no trap detected yet)
        t0 = clock()
        res = pl.plan(0.1 * i, od, tgt, ol)
        dt = clock() - t0
        if i >= 20:
            samples.get(res.cmd.status, samples["other"]).append(dt)
    # cycles in boundary-following mode (a trap detected: ray casting on top of GOA)
    pe = GOAPlanner(params)
    obs, p = scenes[0]
    for i in range(n // 2 + 40):
        res = pe.plan(0.1 * i, sim.odom(p, i, 0.1 * i, B), tgt, sim.obstacle_list(obs, i, 0.1 * i))
        if pe._escape is not None and res.debug.mode == "escape":
            t0 = clock()
            pe.plan(0.1 * i + 0.05, sim.odom(p, i, 0.1 * i + 0.05, B), tgt,
                    sim.obstacle_list(obs, i, 0.1 * i + 0.05))
            escape.append(clock() - t0)
    # the straight case: nothing on the way
    pl2 = GOAPlanner(params)
    straight = []
    obs = [o for o in scenes[0][0][1:] if abs(o.y - 50) > 10]
    for i in range(max(50, n // 4)):
        ol = sim.obstacle_list(obs, i, 0.1 * i)
        t0 = clock()
        res = pl2.plan(0.1 * i, sim.odom((30.0, 50.0), i, 0.1 * i, B), tgt, ol)
        straight.append(clock() - t0)
    return {"cycle_goa_30obs_ms": summary(samples["optimised"], "ms"),
            "cycle_straight_ms": summary(straight, "ms"),
            "cycle_escape_ms": summary(escape, "ms"),
            "goa_share": len(samples["optimised"]) / max(1, n)}


_CPU_CYCLES = """
import json, sys, time
from tests.bench import bench_planner as bp
bp.time = type("cpu", (), {"perf_counter": staticmethod(time.thread_time)})   # thread CPU time
print(json.dumps(bp.time_cycles(int(sys.argv[1]))["cycle_goa_30obs_ms"]))
"""


def profile_cycles(n: int, top: int = 15) -> str:
    """cProfile of n GOA-mode cycles of :func:`time_cycles`' scenes (after a warm-up):
    the top lines by own time and by number of calls, as text."""
    import cProfile
    import io
    import pstats

    pl = GOAPlanner(PlannerParams())
    tgt = m.Target(stamp=0.0, x=90.0, y=50.0, tolerance=2.0)
    scenes = [_cycle_scene(s) for s in range(8)]
    inputs = []
    for i in range(n):
        obs, p = scenes[i % len(scenes)]
        p = p + np.random.default_rng(i).uniform(-0.5, 0.5, 2)
        inputs.append((0.1 * i, sim.odom(p, i, 0.1 * i, B), tgt, sim.obstacle_list(obs, i, 0.1 * i)))
    for a in inputs[:10]:
        pl.reset()
        pl.plan(*a)
    prof = cProfile.Profile()
    prof.enable()
    for a in inputs:
        pl.reset()
        pl.plan(*a)
    prof.disable()
    out = io.StringIO()
    for key in ("tottime", "ncalls"):
        pstats.Stats(prof, stream=out).sort_stats(key).print_stats(top)
    return out.getvalue()


_CPU_STEP = """
import json, sys, time
import numpy as np
from services.planner.core import GOAPlanner
from services.planner.guard import CommandGuard
from shared import messages as m
from tests.bench import bench_planner as bp
from tests.planner import sim
n, part = int(sys.argv[1]), sys.argv[2] if len(sys.argv) > 2 else "guard"
pl, guard = GOAPlanner(), CommandGuard()
tgt = m.Target(stamp=0.0, x=90.0, y=50.0, tolerance=2.0)
scenes = [bp._cycle_scene(s) for s in range(8)]
out = []
for i in range(n + 20):
    obs, p = scenes[i % len(scenes)]
    p = p + np.random.default_rng(i).uniform(-0.5, 0.5, 2)
    ol, od = sim.obstacle_list(obs, i, 0.1 * i), sim.odom(p, i, 0.1 * i, bp.B)
    cmd = m.VelocityCommand(stamp=0.1 * i, seq=i, vx=3.0, vy=1.0, planner="goa", status="optimised")
    pl.reset()
    t0 = time.thread_time()
    if part == "step":                       # the planner's cycle, then the guard on its list
        cmd = pl.plan(0.1 * i, od, tgt, ol).cmd
    guard.check(cmd, od, ol)
    if i >= 20:
        out.append(time.thread_time() - t0)
x = 1e3 * np.array(out)
print(json.dumps({"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99))}))
"""


_PIECES = """
import collections, functools, json, sys, time
from pathlib import Path
from services.evaluation.runner import Job, run_job
from services.planner import core, goa, guard
T = collections.Counter()
def wrap(owner, name, label):
    f = getattr(owner, name)
    @functools.wraps(f)
    def timed(*a, **k):
        t0 = time.process_time()
        try:
            return f(*a, **k)
        finally:
            T[label] += time.process_time() - t0
    setattr(owner, name, timed)
for owner, name, label in [(core.GOAPlanner, "plan", "planner plan"), (goa, "goa_minimise", "  goa_minimise"),
                           (core.GOAPlanner, "_make_cycle", "  _make_cycle"),
                           (core.GOAPlanner, "straight_clear", "  straight_clear"),
                           (core.GOAPlanner, "_result", "  _result"),
                           (guard.CommandGuard, "check", "guard check"), (guard.Scene, "of", "  Scene.of"),
                           (guard.CommandGuard, "_static", "  _static"),
                           (guard.Scene, "clearance", "  Scene.clearance")]:
    wrap(owner, name, label)
files = [str(Path("deploy/scenarios") / f"{s}.yaml") for s in sys.argv[2].split(",")]
run_job(Job(files[0], "goa", 1, sets=("scenario:time_limit=2.0",)))      # warm-up
T.clear()
c0 = time.process_time()
for f in files:
    run_job(Job(f, "goa", 1))
T["whole sample"] = time.process_time() - c0
print(json.dumps(T))
"""


def episode_pieces(rounds: int = 2) -> dict[str, Any]:
    """CPU s of the planner's and the guard's pieces over the Table 2 sample (the paper's
    five scenarios x GOA, seed 1, in process, wrapper-timed), this checkout and
    $GOANAV_BENCH_BASELINE alternately, ``rounds`` each: medians."""
    from .bench_evaluation import TABLE2

    got = stats.old_new_runs(_PIECES, ["", ",".join(TABLE2)], rounds)
    return {k: {name: float(np.median([g[k] for g in got[name]])) for name in got}
            for k in got["new"][0]}


def guard_old_new(n: int, rounds: int = 2) -> dict[str, Any]:
    """The command guard's check alone (a fresh list each time: it reads the list) and a
    whole step (the GOA cycle, then the guard on the same list), thread CPU ms p50 / p99,
    of this checkout and of $GOANAV_BENCH_BASELINE alternately (``stats.cycles_old_new``)."""
    guard = _CPU_STEP.replace('sys.argv[2] if len(sys.argv) > 2 else "guard"', '"guard"')
    step = _CPU_STEP.replace('sys.argv[2] if len(sys.argv) > 2 else "guard"', '"step"')
    return {"guard_check": stats.cycles_old_new(guard, n, rounds),
            "plan_and_guard": stats.cycles_old_new(step, n, rounds)}


def cycles_old_new(n: int, rounds: int = 2) -> dict[str, Any]:
    """GOA-mode cycle p50 / p99 (CPU time of the planning thread, ms) of this checkout and
    of the one at $GOANAV_BENCH_BASELINE, alternately (``stats.cycles_old_new``)."""
    return stats.cycles_old_new(_CPU_CYCLES, n, rounds)


_CALLGRIND = """
import os, subprocess, sys
import numpy as np
from tests.bench import bench_planner as bp
from tests.planner import sim
from shared import messages as m
from services.planner.core import GOAPlanner
n = int(sys.argv[1])
pl = GOAPlanner()
tgt = m.Target(stamp=0.0, x=90.0, y=50.0, tolerance=2.0)
scenes = [bp._cycle_scene(s) for s in range(8)]
def cycle(i):
    obs, p = scenes[i % len(scenes)]
    p = p + np.random.default_rng(i).uniform(-0.5, 0.5, 2)
    pl.reset()
    pl.plan(0.1 * i, sim.odom(p, i, 0.1 * i, bp.B), tgt, sim.obstacle_list(obs, i, 0.1 * i))
for i in range(10):
    cycle(i)
subprocess.run(["callgrind_control", "-i", "on", str(os.getpid())], capture_output=True)
for i in range(10, 10 + n):
    cycle(i)
subprocess.run(["callgrind_control", "-i", "off", str(os.getpid())], capture_output=True)
"""


def instructions_per_cycle(root: Path, cycles: int = 20) -> float:
    """Millions of instructions per GOA-mode cycle (the scenes of :func:`time_cycles`,
    messages built inside the span) of the checkout ``root``, under valgrind's callgrind:
    a figure the load of a shared machine does not move."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        env = {**os.environ, "PYTHONPATH": str(root)}
        subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no",
                        f"--callgrind-out-file={out}", sys.executable, "-c", _CALLGRIND,
                        str(cycles)], cwd=root, env=env, check=True, capture_output=True)
        totals = [int(line.split()[1]) for line in out.read_text().splitlines()
                  if line.startswith("totals:")]
    if not totals:
        raise RuntimeError("callgrind wrote no totals")
    return totals[-1] / cycles / 1e6


def episodes(params: dict, seeds, n_moving: int = 0, kind: str = "field",
             steps: int = 1500) -> dict[str, Any]:
    """Success / collision counts, median path length (cm) and arrival time (s) of the
    successful runs, median cycle time, over random fields (30 obstacles, n_moving of them
    moving) or a trap layout (kind = wall / u / gap)."""
    rows = []
    for seed in seeds:
        if kind == "field":
            obs, start, goal = sim.random_field(seed, 30 - n_moving, n_moving), (5.0, 5.0), (95.0, 95.0)
        else:
            obs, start, goal = sim.trap(kind)
        pl = GOAPlanner(PlannerParams(**{"seed": seed, **params}))
        ep = sim.run(pl, obs, start, goal, bounds=B, steps=steps, timer=time.perf_counter,
                     sense_range=SENSE_RANGE)
        rows.append((ep.success, ep.collision, ep.path_length, ep.steps * sim.DT,
                     float(np.median(ep.plan_ms)) if ep.plan_ms else float("nan"),
                     ep.min_clearance))
    r = np.array(rows, float)
    ok = r[:, 0] > 0
    return {"runs": len(r), "success": int(ok.sum()), "collisions": int(r[:, 1].sum()),
            "path_cm": float(np.median(r[ok, 2])) if ok.any() else float("nan"),
            "arrival_s": float(np.median(r[ok, 3])) if ok.any() else float("nan"),
            "cycle_p50_ms": float(np.nanmedian(r[:, 4])),
            "min_clearance_cm": float(r[:, 5].min())}


def recorded_cycles(n_fields: int, steps: int = 600) -> list[tuple]:
    """GOA-mode planning problems met on episodes (mixed fields): (planner, odom, target,
    obstacles) to re-solve offline."""
    cycles: list[tuple] = []
    for seed in range(n_fields):
        obs = sim.random_field(seed, 15, 15)
        pl = GOAPlanner(PlannerParams(seed=seed))
        orig = pl.plan

        def plan(t, od, tg, ol, orig=orig, pl=pl):
            r = orig(t, od, tg, ol)
            if r.debug.mode == "optimised":
                cycles.append((pl, od, tg, ol))
            return r

        pl.plan = plan
        sim.run(pl, obs, (5.0, 5.0), (95.0, 95.0), bounds=B, steps=steps, sense_range=SENSE_RANGE)
    return cycles


def objective_gap(n: int, iterations=(0, 5, 10, 20), variants=("paper", "reference"),
                  grid: int = 161) -> dict[str, Any]:
    """How well GOA solves the planner's problem (eq. 12 over the step disc): on n
    recorded cycles, the relative gap of GOA's best to the best of a grid x grid search
    over the same square, for each variant and iteration count (negative: GOA better)."""
    from services.planner import goa
    from shared.seeding import stream_rng

    cycles = recorded_cycles(6)
    pick = np.random.default_rng(0).choice(len(cycles), min(n, len(cycles)), replace=False)
    g = np.linspace(-1.0, 1.0, grid)
    G = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    gaps = {(v, k): [] for v in variants for k in iterations}
    for i in pick:
        pl, od, tg, ol = cycles[i]
        pl.rescale(od)                                                # settings in cm
        cy = pl._make_cycle(od, np.array([tg.x, tg.y]), ol)
        f = lambda U: pl.objective(pl.candidates(U, cy), cy)
        opt = float(f(G).min())
        for v in variants:
            for k in iterations:
                r = goa.goa_minimise(f, -np.ones(2), np.ones(2), 100, k, variant=v,
                                     rng=stream_rng(1, "bench.gap", int(i)), init=np.zeros((1, 2)))
                gaps[(v, k)].append((r.best_f - opt) / max(abs(opt), 1e-12))
    out: dict[str, Any] = {"cycles": len(pick), "grid_points": grid * grid}
    for (v, k), x in gaps.items():
        x = np.asarray(x)
        out[f"{v}_it{k}"] = {"median_rel_gap": float(np.median(x)),
                             "p90_rel_gap": float(np.percentile(x, 90)),
                             "beats_grid_pct": float(100 * np.mean(x <= 0.0))}
    return out


def perfect_tracks(truth, sense_range: float = SENSE_RANGE) -> m.ObstacleList:
    """The obstacles of a WorldTruth as a perfect tracker within ``sense_range`` would
    report them (offline measurement only: the planner service never reads the truth)."""
    out = []
    for o in truth.obstacles:
        if o.shape == "circle":
            r, kw = o.radius, {"shape": "circle", "radius": o.radius}
        else:
            r = 0.5 * float(np.hypot(o.width, o.height))
            kw = {"shape": "box", "length": o.width, "width": o.height, "theta": o.theta, "radius": r}
        if np.hypot(o.x - truth.robot.x, o.y - truth.robot.y) - r <= sense_range:
            out.append(m.TrackedObstacle(id=o.id, x=o.x, y=o.y, vx=o.vx, vy=o.vy,
                                         motion="moving" if o.moving else "static", **kw))
    return m.ObstacleList(stamp=truth.stamp, seq=truth.seq, obstacles=out)


def world_episodes(scenarios, seeds, params: dict | None = None) -> dict[str, Any]:
    """The planner core driving the world service's core (services.world.core.WorldCore)
    on the deploy/scenarios files, with perfect tracking: outcome counts, median path
    length (cm) and arrival time (s) of successes, min clearance (cm), cycle p50 (ms)."""
    from pathlib import Path

    from services.world.core import WorldCore
    from shared.scenario import load_scenario

    root = Path(__file__).resolve().parents[2] / "deploy" / "scenarios"
    out: dict[str, Any] = {}
    for name in scenarios:
        sc = load_scenario(root / f"{name}.yaml")
        rows = []
        for seed in seeds:
            w = WorldCore(sc, seed)
            pl = GOAPlanner(PlannerParams(**{"seed": seed, **(params or {})}))
            ms = []
            while not w.done:
                od, tg, ol = w.odom(), w.target(), perfect_tracks(w.truth())
                t0 = time.perf_counter()
                r = pl.plan(od.stamp, od, tg, ol)
                ms.append((time.perf_counter() - t0) * 1e3)
                w.step(r.cmd.vx, r.cmd.vy, cmd_status=r.cmd.status, plan_ms=ms[-1])
            mt = w.metrics()
            rows.append((mt.get("outcome"), mt.get("path_length"), mt.get("arrival_time"),
                         mt.get("min_clearance"), float(np.median(ms))))
        ok = [r for r in rows if r[0] == "success"]
        out[name] = {"runs": len(rows), "success": len(ok),
                     "collisions": sum(r[0] == "collision" for r in rows),
                     "path_cm": float(np.median([r[1] for r in ok])) if ok else float("nan"),
                     "arrival_s": float(np.median([r[2] for r in ok])) if ok else float("nan"),
                     "min_clearance_cm": float(min((r[3] for r in rows if r[3] is not None),
                                                   default=float("nan"))),
                     "cycle_p50_ms": float(np.median([r[4] for r in rows]))}
    return out


SWEEPS: dict[str, list[dict]] = {
    "variant": [{"goa_variant": "paper"}, {"goa_variant": "reference"}],
    # robot-relative (lambda1 in steps, lambda2 per step; the paper robot's step is 0.5 cm):
    # lambda1 1, 0.3, 0.1, 0.03 cm with lambda2 0.1 / cm; then (1, 0.01) and (0.1, 0.001)
    "lambda": [{"lambda1": 2.0 * l1, "lambda2": 0.05} for l1 in (1.0, 0.3, 0.1, 0.03)]
              + [{"lambda1": 2.0, "lambda2": 0.005}, {"lambda1": 0.2, "lambda2": 0.0005}],
    "iterations": [{"iterations": k} for k in (0, 5, 10, 20, 40)],
    "lookahead": [{"lookahead_steps": k} for k in (1, 5, 10, 20)],
    "escape": [{"escape_enabled": True}, {"escape_enabled": False}],
    "region": [{"search_region": "disc"}, {"search_region": "box"}],
}


def sweep(name: str, seeds: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for params in SWEEPS[name]:
        key = ",".join(f"{k}={v}" for k, v in params.items())
        out[key] = {
            "static30": episodes(params, range(seeds), 0),
            "mixed15_15": episodes(params, range(seeds), 15),
            **{f"trap_{k}": episodes(params, range(1), kind=k, steps=1500)
               for k in ("wall", "u", "gap")},
        }
    return out


def run(quick: bool) -> dict:
    figures: dict[str, Any] = time_cycles(100 if quick else 1000)
    if os.environ.get("GOANAV_BENCH_BASELINE"):
        figures["cycle_old_vs_new"] = cycles_old_new(100 if quick else 300)
        figures["guard_old_vs_new"] = guard_old_new(100 if quick else 300)
    seeds = range(2 if quick else 10)
    figures["episodes_default"] = {"static30": episodes({}, seeds, 0),
                                   "mixed15_15": episodes({}, seeds, 15)}
    figures["objective_gap"] = objective_gap(20 if quick else 150,
                                             (0, 5) if quick else (0, 5, 10, 20))
    try:
        figures["world_scenarios"] = world_episodes(
            ["static30"] if quick else ["static30", "dynamic45", "mixed20-15", "dynamic-target",
                                        "dynamic-target-static30", "comparison"],
            range(1 if quick else 5))
    except ImportError as exc:                     # the world service is not there
        figures["world_scenarios"] = f"skipped: {exc}"
    if not quick:
        figures["episodes_reference_variant"] = {
            "static30": episodes({"goa_variant": "reference"}, seeds, 0),
            "mixed15_15": episodes({"goa_variant": "reference"}, seeds, 15)}
    return figures


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="planner measurements behind docs/planner.md")
    ap.add_argument("--sweep", choices=sorted(SWEEPS) + ["gap"], help="one parameter sweep "
                    "(gap: GOA vs a grid search on recorded planning problems)")
    ap.add_argument("--seeds", type=int, default=20, help="random fields per configuration")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--profile", action="store_true", help="cProfile of GOA-mode cycles")
    ap.add_argument("--cycles", type=int, default=100, help="cycles to profile")
    ap.add_argument("--instructions", action="store_true", help="instructions per GOA cycle "
                    "under callgrind (valgrind); with $GOANAV_BENCH_BASELINE also the old code's")
    ap.add_argument("--old-new", action="store_true", help="with $GOANAV_BENCH_BASELINE: the "
                    "GOA cycle, the guard's check and both in a step, old against new")
    ap.add_argument("--pieces", action="store_true", help="with $GOANAV_BENCH_BASELINE: CPU s of "
                    "the planner's and the guard's pieces over the Table 2 sample, old and new")
    a = ap.parse_args()
    if a.old_new:
        print(json.dumps({"cycle": cycles_old_new(a.cycles), **guard_old_new(a.cycles)}, indent=1))
        raise SystemExit(0)
    if a.pieces:
        print(json.dumps(episode_pieces(), indent=1))
        raise SystemExit(0)
    if a.instructions:
        here = Path(__file__).resolve().parents[2]
        got = {"new_M_instructions": instructions_per_cycle(here, a.cycles)}
        if os.environ.get("GOANAV_BENCH_BASELINE"):
            got["old_M_instructions"] = instructions_per_cycle(
                Path(os.environ["GOANAV_BENCH_BASELINE"]).resolve(), a.cycles)
            got["ratio_old_over_new"] = got["old_M_instructions"] / got["new_M_instructions"]
        print(json.dumps(got))
        raise SystemExit(0)
    if a.profile:
        print(profile_cycles(a.cycles))
        raise SystemExit(0)
    if a.sweep == "gap":
        res = objective_gap(150, (0, 5, 10, 20))
    else:
        res = sweep(a.sweep, a.seeds) if a.sweep else run(a.quick)
    print(json.dumps(res, indent=1, default=float))
