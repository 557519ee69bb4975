"""GOA benchmark: one iteration (update + evaluation of N = 100 agents) at D = 2 and
D = 30, against mealpy's OriginalGOA (3.0.3, a benchmark-only extra) on the same N and D
in the same run: time ratio, and the best sphere values both reach after the same number
of iterations. Also the variant comparison on sphere / Rastrigin behind the default
(docs/planner.md). Figures only, no assertions.

    python -m tests.bench --only goa [--quick]
"""
from __future__ import annotations

import time
from typing import Any

import numpy as np

from services.planner import goa
from shared.seeding import stream_rng

from .stats import summary

N = 100
HALF = 100.0          # sphere on [-100, 100]^D


def ours(dim: int, iterations: int, seed: int, variant: str = goa.DEFAULT_VARIANT) -> dict[str, Any]:
    """Per-iteration wall times (s) and the best value after ``iterations``."""
    lb, ub = -HALF * np.ones(dim), HALF * np.ones(dim)
    sw = goa.GOASwarm(goa.sphere, lb, ub, N, rng=stream_rng(seed, "bench.goa"), variant=variant)
    cs = goa.c_schedule(iterations, 1.0, sw.c_min, sw.schedule)
    times = np.empty(iterations)
    clock = time.perf_counter
    for k, c in enumerate(cs):
        t0 = clock()
        sw.step(float(c))
        times[k] = clock() - t0
    return {"times": times, "best": sw.best_f}


def mealpy_goa(dim: int, iterations: int, seed: int) -> dict[str, Any] | None:
    """mealpy OriginalGOA: per-epoch wall times (s, its own history) and its best value."""
    try:
        from mealpy import GOA, FloatVar
    except ImportError:
        return None
    problem = {"bounds": FloatVar(lb=(-HALF,) * dim, ub=(HALF,) * dim), "minmax": "min",
               "obj_func": lambda x: float(np.sum(np.asarray(x) ** 2)), "log_to": None}
    model = GOA.OriginalGOA(epoch=iterations, pop_size=N)
    best = model.solve(problem, seed=seed)
    return {"times": np.asarray(model.history.list_epoch_time, float),
            "best": float(best.target.fitness)}


def variant_table(seeds: int, cases) -> dict[str, Any]:
    """Median / worst best value over seeds, per variant, for (function, D, iterations)."""
    out: dict[str, Any] = {}
    for fn, dim, L in cases:
        f, half = goa.FUNCTIONS[fn]
        for variant in goa.VARIANTS:
            vals = [goa.goa_minimise(f, -half * np.ones(dim), half * np.ones(dim), N, L, seed=s,
                                     variant=variant).best_f for s in range(seeds)]
            out[f"{fn}_d{dim}_L{L}_{variant}"] = {"median": float(np.median(vals)),
                                                 "worst": float(np.max(vals))}
    return out


def run(quick: bool) -> dict:
    iters_ours = 200 if quick else 1000
    iters_mealpy = 5 if quick else 30
    figures: dict[str, Any] = {}
    for dim in (2, 30):
        o = ours(dim, iters_ours, seed=1)
        o_same = ours(dim, iters_mealpy, seed=1)
        ref = ours(dim, iters_mealpy, seed=1, variant="reference")
        mp = mealpy_goa(dim, iters_mealpy, seed=1)
        row: dict[str, Any] = {
            "goanav_iteration_ms": summary(o["times"], "ms"),
            "goanav_reference_iteration_ms": summary(ref["times"], "ms"),
            f"goanav_best_after_{iters_mealpy}": o_same["best"],
            f"goanav_reference_best_after_{iters_mealpy}": ref["best"],
            f"goanav_best_after_{iters_ours}": o["best"],
        }
        if mp is not None:
            row["mealpy_iteration_ms"] = summary(mp["times"], "ms")
            row[f"mealpy_best_after_{iters_mealpy}"] = mp["best"]
            row["speedup_p50"] = float(np.median(mp["times"]) / np.median(o["times"]))
        else:
            row["mealpy"] = "not installed (pip install -e '.[bench]')"
        figures[f"D{dim}"] = row
    cases = ([("sphere", 2, 100), ("rastrigin", 2, 200)] if quick else
             [("sphere", 2, 100), ("sphere", 10, 200), ("sphere", 30, 200),
              ("rastrigin", 2, 200), ("rastrigin", 10, 300), ("ackley", 10, 300)])
    figures["variants"] = variant_table(3 if quick else 10, cases)
    return figures
