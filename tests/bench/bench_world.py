"""World benchmark: wall time of one world step with the 45 moving obstacles of
dynamic45 (motion models, swept collision checks, metrics), and of building the
per-step messages (truth, odom, target, clock). Figures only, no assertions."""
from __future__ import annotations

import time

import numpy as np

from services.world.core import WorldCore
from shared import codec
from shared.scenario import load_scenario
from shared.topics import TRUTH

from .stats import summary

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "deploy" / "scenarios" / "dynamic45.yaml"


def _fresh(sc):
    # no collision end: the robot stands still (obstacles keep moving; the swept checks
    # run as usual), a long time limit so the episode never ends during the timing
    return WorldCore(sc.model_copy(update={"time_limit": 1e9}), 1)


def run(quick: bool) -> dict:
    sc = load_scenario(SCENARIO)
    n = 2_000 if quick else 20_000
    core = _fresh(sc)
    rng = np.random.default_rng(0)
    cmds = rng.uniform(-0.2, 0.2, size=(n + 50, 2))       # small jitter about the start
    clock = time.perf_counter
    for i in range(50):                                     # warm-up
        core.step(*cmds[i], cmd_status="straight", plan_ms=1.0)
    step_s = np.empty(n)
    for i in range(n):
        if core.done:
            core = _fresh(sc)
        t0 = clock()
        core.step(*cmds[50 + i], cmd_status="straight", plan_ms=1.0)
        step_s[i] = clock() - t0
    m = 500 if quick else 3_000
    msg_s = np.empty(m)
    enc_s = np.empty(m)
    for i in range(m):
        t0 = clock()
        tr = core.truth()
        core.odom(), core.target(), core.clock("lockstep")
        t1 = clock()
        codec.encode(tr)
        msg_s[i], enc_s[i] = t1 - t0, clock() - t1
    return {
        "step_45_moving_us": summary(step_s, "us"),
        "messages_per_step_us": summary(msg_s, "us"),
        "truth_encode_us": summary(enc_s, "us"),
        "truth_bytes": len(codec.encode(core.truth())),
        "substeps_max": core.substeps_max,
    }
