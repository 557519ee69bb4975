"""Evaluation harness benchmark: episodes per second of ``goanav bench`` on a short
scenario (tests/evaluation/data/tiny.yaml, GOA with its default swarm of 100), in process
with 1 worker and with every core, against --via-zenoh (goanav up --lockstep per episode:
router + four services as processes); and (not quick) the wall time of the full Table 2
set (the paper's five scenarios x GOA x 50 runs, all cores). Figures only, no assertions.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

from services.evaluation.runner import make_jobs, run_jobs

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "evaluation" / "data" / "tiny.yaml"
TABLE2 = ["static30", "dynamic45", "dynamic-target", "dynamic-target-static30", "mixed20-15"]


def _rate(files: list[str], runs: int, n_jobs: int, via_zenoh: bool = False) -> tuple[float, float]:
    jobs = make_jobs(files, ["goa"], runs, 1)
    t0 = time.perf_counter()
    rows = run_jobs(jobs, n_jobs, via_zenoh=via_zenoh, progress=False)
    wall = time.perf_counter() - t0
    return len(rows) / wall, wall


def run(quick: bool) -> dict:
    cores = os.cpu_count() or 1
    n = 4 if quick else 12
    out: dict = {"cores": cores, "episodes_per_run": n}
    run_jobs(make_jobs([str(TINY)], ["goa"], 1, 1), 1, progress=False)     # warm-up (imports)
    out["in_process_jobs1_eps_hz"], out["in_process_jobs1_wall_s"] = _rate([str(TINY)], n, 1)
    out["in_process_all_cores_eps_hz"], out["in_process_all_cores_wall_s"] = _rate([str(TINY)], n, cores)
    nz = 1 if quick else 3
    out["via_zenoh_jobs1_eps_hz"], out["via_zenoh_jobs1_wall_s"] = _rate([str(TINY)], nz, 1, via_zenoh=True)
    out["speedup_in_process_vs_zenoh"] = out["in_process_jobs1_eps_hz"] / out["via_zenoh_jobs1_eps_hz"]
    if not quick:
        files = [str(ROOT / "deploy" / "scenarios" / f"{s}.yaml") for s in TABLE2]
        rate, wall = _rate(files, 50, cores)
        out["table2_goa_50_runs_wall_s"] = wall
        out["table2_goa_eps_hz"] = rate
    return out
