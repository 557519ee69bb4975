"""Same bits, message by message: a digest (SHA-256) per episode of every message the
cores exchange in an in-process episode (clock, truth, odometry, target, scan, obstacle
list, command: their codec bytes, in order, the command's wall-clock ``plan_ms`` zeroed),
of its trajectory and of its outcome; with ``GOANAV_BENCH_BASELINE=DIR`` the same episodes
by that checkout's code, in a subprocess, and how many digests agree.

    python -m tests.bench.episode_digest --runs 2            # Table 2 scenarios, seeds 1, 2
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench.episode_digest --runs 2
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench.episode_digest --runs 1 --planner goa-mpc \
        --scenarios crowd-crossing,clutter
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench.episode_digest --runs 2 --in-process
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench.episode_digest --runs 2 --values

``--in-process`` runs the episodes as the evaluation does (``roundtrip=False``: no message
passes the codec) and hashes the trajectory, the commands and the whole result but its
timings. ``--values``: every message really goes through the codec (encoded, decoded: what
the next core reads is the decoded message, as over Zenoh) and the digest takes the
decoded message's values (msgpack of its ``model_dump``) instead of the codec's bytes:
the check for a change of the wire layout, whose bytes differ by design.
"""
from __future__ import annotations

import argparse
import json

from tests.bench import stats

_DIGESTS = """
import hashlib, json, sys
import msgpack
from services import compose
from services.evaluation.runner import Job, job_scenario, parse_sets
from shared import codec
files, runs, planner = json.loads(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
roundtrip = sys.argv[4] != "in-process"
values = sys.argv[4] == "values"
out = []
for f in files:
    for seed in range(1, runs + 1):
        h = hashlib.sha256()
        def rt(topic, msg, h=h):
            if values:                      # through the codec; the values decoded
                msg = codec.decode(topic, codec.encode(msg))
            kept = msg
            if getattr(msg, "plan_ms", None) is not None:
                kept = msg.model_copy(update={"plan_ms": 0.0})  # wall clock, not the seed's
            h.update(str(topic).encode())
            h.update(msgpack.packb(kept.model_dump(mode="python"), use_bin_type=True)
                     if values else codec.encode(kept))
            return msg
        compose._rt = rt
        job = Job(f, planner, seed)
        ep = compose.run_episode(job_scenario(job), seed=seed, planner=planner,
                                 overrides=parse_sets(job.sets), roundtrip=roundtrip)
        h.update(json.dumps([ep.trajectory, ep.commands, ep.result.get("outcome")]).encode())
        if not roundtrip:   # no message passes the codec: the whole result but the timings
            h.update(json.dumps({k: v for k, v in ep.result.items()
                                 if not k.startswith("plan_ms")}, sort_keys=True).encode())
        out.append({"episode": f"{ep.scenario}:{seed}", "digest": h.hexdigest(),
                    "steps": len(ep.trajectory), "outcome": ep.result.get("outcome")})
print(json.dumps(out))
"""


def digests(runs: int, scenarios: list[str] | None = None, rounds: int = 1,
            planner: str = "goa", in_process: bool = False, values: bool = False) -> dict:
    """Per-episode digests of this checkout and, with $GOANAV_BENCH_BASELINE, of that one
    (``stats.old_new_runs``); the count of episodes whose digests agree."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from .bench_evaluation import ROOT, TABLE2

    files = [str(ROOT / "deploy" / "scenarios" / f"{s}.yaml") for s in (scenarios or TABLE2)]
    mode = "in-process" if in_process else "values" if values else "codec"
    args = [json.dumps(files), str(runs), planner, mode]
    if not os.environ.get("GOANAV_BENCH_BASELINE"):
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        got = subprocess.run([sys.executable, "-c", _DIGESTS, *args], cwd=Path(ROOT), env=env,
                             capture_output=True, text=True, check=True).stdout
        return {"new": json.loads(got.splitlines()[-1])}
    both = stats.old_new_runs(_DIGESTS, args, rounds)
    new, old = both["new"][0], both["old"][0]
    same = sum(a["digest"] == b["digest"] for a, b in zip(old, new))
    return {"episodes": len(new), "identical": same, "new": new, "old": old}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2, help="seeds 1 .. RUNS of each scenario")
    ap.add_argument("--scenarios", default="", help="comma-separated names (default: Table 2's)")
    ap.add_argument("--planner", default="goa")
    ap.add_argument("--in-process", action="store_true",
                    help="as the evaluation runs episodes (roundtrip=False): the trajectory, "
                         "commands and the whole result (timings aside) instead of the messages")
    ap.add_argument("--values", action="store_true",
                    help="every message through the codec, its decoded values hashed (not "
                         "the codec's bytes): for a change of the wire layout")
    a = ap.parse_args()
    res = digests(a.runs, [s for s in a.scenarios.split(",") if s] or None, planner=a.planner,
                  in_process=a.in_process, values=a.values)
    if "identical" in res:
        print(f"episodes identical (every message, trajectory, outcome): "
              f"{res['identical']} of {res['episodes']}")
        for o, n in zip(res["old"], res["new"]):
            flag = "same" if o["digest"] == n["digest"] else "DIFFERENT"
            print(f"  {n['episode']:34s} {n['steps']:5d} steps {n['outcome']:10s} {flag}")
    else:
        print(json.dumps(res, indent=1))
