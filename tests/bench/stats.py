"""Timing helpers for the benchmarks (wall clock: ``time.perf_counter_ns``)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

UNITS_PER_S = {"s": 1.0, "ms": 1e3, "us": 1e6, "ns": 1e9}


def time_calls(fn: Callable[[], Any], n: int, warmup: int = 10) -> np.ndarray:
    """Wall time of ``n`` calls of ``fn()`` after ``warmup`` untimed calls: (n,) seconds."""
    for _ in range(warmup):
        fn()
    out = np.empty(n)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        fn()
        out[i] = clock() - t0
    return out * 1e-9


def summary(samples_s: np.ndarray | list[float], unit: str = "us") -> dict[str, Any]:
    """p50, p99, mean (in ``unit``: s, ms, us or ns) and n of samples given in seconds."""
    if unit not in UNITS_PER_S:
        raise ValueError(f"unit {unit!r}: one of {', '.join(UNITS_PER_S)}")
    x = np.asarray(samples_s, float).reshape(-1) * UNITS_PER_S[unit]
    if x.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "mean": float("nan"), "n": 0, "unit": unit}
    p50, p99 = np.percentile(x, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "mean": float(x.mean()), "n": int(x.size),
            "unit": unit}


def old_new_runs(script: str, args: list[str], rounds: int = 2) -> dict[str, list[dict]]:
    """The last JSON line that ``python -c script *args`` prints, run in this checkout
    ("new") and in the one at $GOANAV_BENCH_BASELINE ("old"), each in its own process,
    alternately ``rounds`` times in the same run."""
    roots = {"new": Path(__file__).resolve().parents[2],
             "old": Path(os.environ["GOANAV_BENCH_BASELINE"]).resolve()}
    got: dict[str, list[dict]] = {"new": [], "old": []}
    for _ in range(rounds):
        for name, root in roots.items():
            env = {**os.environ, "PYTHONPATH": str(root)}
            out = subprocess.run([sys.executable, "-c", script, *args], cwd=root, env=env,
                                 capture_output=True, text=True, check=True).stdout
            got[name].append(json.loads(out.splitlines()[-1]))
    return got


def cycles_old_new(script: str, n: int, rounds: int = 2) -> dict[str, Any]:
    """Cycle p50 / p99 (ms, as ``script`` prints them: a JSON line with "p50" and "p99",
    given ``n``) of this checkout and of the one at $GOANAV_BENCH_BASELINE, each in its own
    process (``python -c script n``), alternately ``rounds`` times in the same run; the
    medians over rounds and the ratios old / new."""
    got = old_new_runs(script, [str(n)], rounds)
    res: dict[str, Any] = {}
    for q in ("p50", "p99"):
        for name in got:
            res[f"{name}_cycle_{q}_ms"] = float(np.median([g[q] for g in got[name]]))
        res[f"ratio_old_over_new_{q}"] = res[f"old_cycle_{q}_ms"] / res[f"new_cycle_{q}_ms"]
    return res
