"""Instructions per tracking step under valgrind's callgrind: a figure that, unlike times,
does not move with the load of a shared machine (cache misses and other processes do not
count). Not a ``bench_*`` module (it needs valgrind and takes a minute or two).

    python -m tests.bench.instructions [--scans 10] [--baseline DIR]

Runs ``TrackingCore.step`` on the scans of ``bench_tracking`` (default settings, 20 scans of
warm-up uninstrumented) in a child process under ``valgrind --tool=callgrind
--instr-atstart=no``, instrumentation switched on (``callgrind_control -i on``) for the
timed scans only, and prints millions of instructions per step; with ``--baseline`` also
those of the checkout DIR and the ratio old / new.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

_CHILD = """
import os, subprocess, sys
from tests.bench.bench_tracking import ROBOT, scans
from services.tracking.core import TrackingCore, TrackingParams
n = int(sys.argv[1])
data = scans(20 + n)
core = TrackingCore(TrackingParams(**ROBOT))
for s in data[:20]:
    core.step(s)
subprocess.run(["callgrind_control", "-i", "on", str(os.getpid())], capture_output=True)
for s in data[20:]:
    core.step(s)
subprocess.run(["callgrind_control", "-i", "off", str(os.getpid())], capture_output=True)
"""


def instructions_per_step(root: Path, scans: int) -> float:
    """Millions of instructions per ``TrackingCore.step`` of the checkout ``root``."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        env = {**os.environ, "PYTHONPATH": str(root)}
        subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no",
                        f"--callgrind-out-file={out}", sys.executable, "-c", _CHILD, str(scans)],
                       cwd=root, env=env, check=True, capture_output=True)
        totals = [int(line.split()[1]) for line in out.read_text().splitlines()
                  if line.startswith("totals:")]
    if not totals:
        raise RuntimeError("callgrind wrote no totals")
    return totals[-1] / scans / 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.bench.instructions",
                                 description="instructions per tracking step under callgrind")
    ap.add_argument("--scans", type=int, default=10, help="instrumented scans (default 10)")
    ap.add_argument("--baseline", metavar="DIR", help="also a checkout of an earlier commit")
    args = ap.parse_args(argv)
    if not (shutil.which("valgrind") and shutil.which("callgrind_control")):
        print("valgrind (with callgrind_control) is not installed", file=sys.stderr)
        return 2
    new = instructions_per_step(ROOT, args.scans)
    print(f"this checkout: {new:.2f} M instructions per step")
    if args.baseline:
        old = instructions_per_step(Path(args.baseline).resolve(), args.scans)
        print(f"baseline {args.baseline}: {old:.2f} M instructions per step")
        print(f"old / new: {old / new:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
