"""Evaluation harness benchmark. Figures only, no assertions.

- Episodes per second of ``goanav bench`` on a short scenario (tests/evaluation/data/
  tiny.yaml, GOA with its default swarm of 100): in process with 1 worker and with every
  core, on a Dask LocalCluster (loopback) with 1 and 2 worker processes, and --via-zenoh
  (goanav up --lockstep per episode: router + four services as processes).
- The Table 2 sample (the paper's five scenarios x GOA, one seed each; not quick: the full
  set, 50 runs): CPU s per episode in one process.
- With ``GOANAV_BENCH_BASELINE=DIR`` (a checkout of an earlier commit), the same Table 2
  sample is run by that code in subprocesses in the same run, old and new alternately
  (two rounds each): CPU s per episode of both (medians, and each round), the ratio
  old / new, and whether every line is the same (timing keys aside); and the Table 2 set
  at a small count (``--quick``: 2 runs, else 10: 50 episodes) on every core, a fresh
  process of each code alternately (its pool's start-up included, as ``make results``
  pays it): wall s of both, the ratio, lines identical.

    python -m tests.bench --only evaluation [--quick]
    GOANAV_BENCH_BASELINE=/path/to/old/checkout python -m tests.bench --only evaluation --quick
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench.bench_evaluation --set 10   # the set alone
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench.bench_evaluation --bench 50 --rounds 2
        # goanav bench itself (figures included), wall and CPU of main + workers, old / new
"""
from __future__ import annotations

import json
import logging
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from services.evaluation.runner import TIMING_KEYS, make_jobs, run_jobs

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "evaluation" / "data" / "tiny.yaml"
TABLE2 = ["static30", "dynamic45", "dynamic-target", "dynamic-target-static30", "mixed20-15"]
NEW_KEYS = ("perception", "sets")   # line keys added since the baseline may predate them

_SAMPLE = """
import json, sys, time
from services.evaluation.runner import make_jobs, run_jobs
files, runs = json.loads(sys.argv[1]), int(sys.argv[2])
run_jobs(make_jobs([files[0]], ["goa"], 1, 1000), 1, progress=False)      # imports, warm-up
t0, c0 = time.perf_counter(), time.process_time()
rows = run_jobs(make_jobs(files, ["goa"], runs, 1), 1, progress=False)
print(json.dumps({"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0,
                  "rows": rows}))
"""


_SET = """
import json, sys, time
from services.evaluation.runner import make_jobs, run_jobs, strip_timings
files, runs, n_jobs = json.loads(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
t0, c0 = time.perf_counter(), time.process_time()
rows = run_jobs(make_jobs(files, ["goa"], runs, 1), n_jobs, progress=False)
print(json.dumps({"wall_s": time.perf_counter() - t0, "rows": [strip_timings(r) for r in rows]}))
"""


_BENCH = """
import json, os, resource, sys, tempfile, time
from pathlib import Path
from services.cli import main
from services.evaluation.runner import strip_timings
files, runs = json.loads(sys.argv[1]), sys.argv[2]
load0 = os.getloadavg()[0]
with tempfile.TemporaryDirectory() as out:
    t0 = time.perf_counter()
    rc = main(["bench", "--scenario", *files, "--planner", "goa", "--runs", runs,
               "--no-progress", "--out", out])
    wall = time.perf_counter() - t0
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    rows = [strip_timings(json.loads(x)) for x in Path(out, "episodes.jsonl").read_text().splitlines()]
    figs = sorted(os.listdir(Path(out, "figures")))
print(json.dumps({"rc": rc, "wall_s": wall, "main_cpu_s": me.ru_utime + me.ru_stime,
                  "workers_cpu_s": kids.ru_utime + kids.ru_stime, "rows": rows,
                  "figures": figs, "load": [load0, os.getloadavg()[0]]}))
"""


def table2_bench_old_new(runs: int, rounds: int = 1) -> dict:
    """``goanav bench`` of the Table 2 set (the five scenarios x GOA, ``runs`` seeds each,
    figures included: what ``make results`` runs for Table 2) by a fresh process of this
    checkout and of $GOANAV_BENCH_BASELINE alternately (``rounds`` each): wall s, CPU s of
    the main process and of its workers (pool start-up, episodes, figures), the load
    average before and after, the lines (timings aside) and figure files identical."""
    from . import stats

    files = [str(ROOT / "deploy" / "scenarios" / f"{s}.yaml") for s in TABLE2]
    got = stats.old_new_runs(_BENCH, [json.dumps(files), str(runs)], rounds)
    out: dict = {}
    for k in ("old", "new"):
        out[f"{k}_wall_s_rounds"] = [g["wall_s"] for g in got[k]]
        out[f"{k}_cpu_s_rounds"] = [g["main_cpu_s"] + g["workers_cpu_s"] for g in got[k]]
        out[f"{k}_main_cpu_s_rounds"] = [g["main_cpu_s"] for g in got[k]]
        out[f"{k}_load_rounds"] = [g["load"] for g in got[k]]
        out[f"{k}_wall_s"] = statistics.median(out[f"{k}_wall_s_rounds"])
        out[f"{k}_cpu_s"] = statistics.median(out[f"{k}_cpu_s_rounds"])
    out["wall_old_over_new"] = out["old_wall_s"] / out["new_wall_s"]
    out["cpu_old_over_new"] = out["old_cpu_s"] / out["new_cpu_s"]
    skip = set(NEW_KEYS)
    a, b = got["old"][0], got["new"][0]
    out["episodes"] = len(b["rows"])
    out["lines_identical_except_timing"] = sum(
        {k: v for k, v in x.items() if k not in skip} == {k: v for k, v in y.items() if k not in skip}
        for x, y in zip(a["rows"], b["rows"]))
    out["figures_same_files"] = a["figures"] == b["figures"]
    return out


def table2_set_old_new(runs: int, rounds: int = 1) -> dict:
    """The Table 2 set (the five scenarios x GOA, ``runs`` seeds each) on every core, run
    by a fresh process of this checkout and of $GOANAV_BENCH_BASELINE alternately
    (``stats.old_new_runs``, ``rounds`` each): wall s (medians), old / new, lines identical."""
    from . import stats

    files = [str(ROOT / "deploy" / "scenarios" / f"{s}.yaml") for s in TABLE2]
    got = stats.old_new_runs(_SET, [json.dumps(files), str(runs), str(os.cpu_count() or 1)],
                             rounds)
    wall = {k: statistics.median(g["wall_s"] for g in got[k]) for k in got}
    skip = set(NEW_KEYS)
    same = sum({k: v for k, v in a.items() if k not in skip} ==
               {k: v for k, v in b.items() if k not in skip}
               for a, b in zip(got["old"][0]["rows"], got["new"][0]["rows"]))
    return {"episodes": len(got["new"][0]["rows"]), "old_wall_s": wall["old"],
            "new_wall_s": wall["new"], "speedup_old_over_new": wall["old"] / wall["new"],
            "old_wall_s_rounds": [g["wall_s"] for g in got["old"]],
            "new_wall_s_rounds": [g["wall_s"] for g in got["new"]],
            "lines_identical_except_timing": same}


def _rate(files: list[str], runs: int, n_jobs: int, via_zenoh: bool = False,
          cluster: str | None = None) -> tuple[float, float]:
    jobs = make_jobs(files, ["goa"], runs, 1)
    t0 = time.perf_counter()
    rows = run_jobs(jobs, n_jobs, via_zenoh=via_zenoh, progress=False, cluster=cluster)
    wall = time.perf_counter() - t0
    return len(rows) / wall, wall


def sample(root: Path, files: list[str], runs: int) -> dict:
    """The Table 2 sample run by the code at ``root`` in one subprocess (one core)."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.run([sys.executable, "-c", _SAMPLE, json.dumps(files), str(runs)],
                          cwd=root, env=env, capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.splitlines()[-1])


def _same(old: dict, new: dict) -> bool:
    skip = set(TIMING_KEYS) | set(NEW_KEYS)
    return {k: v for k, v in old.items() if k not in skip} == \
        {k: v for k, v in new.items() if k not in skip}


def table2_sample(runs: int, rounds: int = 2) -> dict:
    """CPU s per episode of the Table 2 sample; with GOANAV_BENCH_BASELINE, the old code's
    too, old and new in alternate subprocesses (``rounds`` each: the machine's load moves
    both alike), medians compared."""
    files = [str(ROOT / "deploy" / "scenarios" / f"{s}.yaml") for s in TABLE2]
    base = os.environ.get("GOANAV_BENCH_BASELINE")
    new_runs, old_runs = [], []
    for _ in range(rounds if base else 1):
        if base:
            old_runs.append(sample(Path(base), files, runs))
        new_runs.append(sample(ROOT, files, runs))
    new = new_runs[0]
    n = len(new["rows"])
    new_cpu = statistics.median(r["cpu_s"] for r in new_runs)
    out: dict = {"episodes": n, "new_cpu_s_per_episode": new_cpu / n,
                 "new_eps_per_cpu_s_hz": n / new_cpu,
                 "new_cpu_s_per_episode_rounds": [r["cpu_s"] / n for r in new_runs]}
    if base:
        old = old_runs[0]
        old_cpu = statistics.median(r["cpu_s"] for r in old_runs)
        out["old_cpu_s_per_episode"] = old_cpu / n
        out["old_eps_per_cpu_s_hz"] = n / old_cpu
        out["old_cpu_s_per_episode_rounds"] = [r["cpu_s"] / n for r in old_runs]
        out["speedup_old_over_new"] = old_cpu / new_cpu
        out["lines_identical_except_timing"] = sum(_same(a, b) for a, b in zip(old["rows"], new["rows"]))
    return out


def _dask_rates(n: int) -> dict:
    try:
        from distributed import LocalCluster
    except ImportError:
        return {"dask": "not installed (pip install 'goanav[cluster]')"}
    out = {}
    for workers in (1, 2):
        with LocalCluster(host="127.0.0.1", n_workers=workers, threads_per_worker=1,
                          processes=True, dashboard_address=None,
                          silence_logs=logging.CRITICAL) as cluster:   # no heartbeat noise at close
            _rate([str(TINY)], workers, workers, cluster=cluster.scheduler_address)   # warm-up
            rate, wall = _rate([str(TINY)], n, workers, cluster=cluster.scheduler_address)
        out[f"dask_{workers}_workers_eps_hz"], out[f"dask_{workers}_workers_wall_s"] = rate, wall
    return out


def run(quick: bool) -> dict:
    cores = os.cpu_count() or 1
    n = 4 if quick else 12
    out: dict = {"cores": cores, "episodes_per_run": n}
    run_jobs(make_jobs([str(TINY)], ["goa"], 1, 1), 1, progress=False)     # warm-up (imports)
    out["in_process_jobs1_eps_hz"], out["in_process_jobs1_wall_s"] = _rate([str(TINY)], n, 1)
    out["in_process_all_cores_eps_hz"], out["in_process_all_cores_wall_s"] = _rate([str(TINY)], n, cores)
    out.update(_dask_rates(n))
    nz = 1 if quick else 3
    out["via_zenoh_jobs1_eps_hz"], out["via_zenoh_jobs1_wall_s"] = _rate([str(TINY)], nz, 1, via_zenoh=True)
    out["speedup_in_process_vs_zenoh"] = out["in_process_jobs1_eps_hz"] / out["via_zenoh_jobs1_eps_hz"]
    out["table2_sample"] = table2_sample(1 if quick else 2)
    if os.environ.get("GOANAV_BENCH_BASELINE"):
        out["table2_set_old_new"] = table2_set_old_new(2 if quick else 10)
    if not quick:
        files = [str(ROOT / "deploy" / "scenarios" / f"{s}.yaml") for s in TABLE2]
        rate, wall = _rate(files, 50, cores)
        out["table2_goa_50_runs_wall_s"] = wall
        out["table2_goa_eps_hz"] = rate
    return out


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="the Table 2 sample or set, old against new")
    ap.add_argument("--set", type=int, default=0, metavar="RUNS",
                    help="the Table 2 set at RUNS seeds per scenario (needs $GOANAV_BENCH_BASELINE)")
    ap.add_argument("--sample", type=int, default=0, metavar="RUNS",
                    help="the Table 2 sample, CPU s per episode, at RUNS seeds per scenario")
    ap.add_argument("--bench", type=int, default=0, metavar="RUNS",
                    help="goanav bench of the Table 2 set with figures at RUNS seeds, old and "
                         "new alternately (needs $GOANAV_BENCH_BASELINE)")
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    if a.bench:
        print(json.dumps(table2_bench_old_new(a.bench, max(1, a.rounds // 2)), indent=1))
    if a.sample:
        print(json.dumps(table2_sample(a.sample, a.rounds), indent=1))
    if a.set:
        print(json.dumps(table2_set_old_new(a.set, max(1, a.rounds // 2)), indent=1))
