"""Instructions per tracking step under valgrind's callgrind: a figure that, unlike times,
does not move with the load of a shared machine (cache misses and other processes do not
count). Not a ``bench_*`` module (it needs valgrind and takes a minute or two).

    python -m tests.bench.instructions [--scans 10] [--baseline DIR]

Runs ``TrackingCore.step`` on the scans of ``bench_tracking`` (default settings, 20 scans of
warm-up uninstrumented) in a child process under ``valgrind --tool=callgrind
--instr-atstart=no``, instrumentation switched on (``callgrind_control -i on``) for the
timed scans only, and prints millions of instructions per step; with ``--baseline`` also
those of the checkout DIR and the ratio old / new. ``--pieces`` adds the pieces of a step,
each called on its own on one scan (thousands of instructions per call, the cost of an
empty call taken off), and the codec's bytes of the obstacle list and of a scan.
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


# the pieces of one step on the last warm-up scan, each called REPS times between a dump
# and the next (callgrind_control -d zeroes the counters); "nothing" is the empty call
_PIECES = """
import math, os, subprocess, sys
from tests.bench.bench_tracking import ROBOT, scans
from services.tracking.core import TrackingCore, TrackingParams
from services.tracking.segmentation import (ScanView, cluster_points, detect, neighbour_gaps,
                                            scan_points, split_concave, split_corners)
from services.tracking.static import moving_clusters, static_geometry
REPS = int(sys.argv[1])
data = scans(21)
core = TrackingCore(TrackingParams(**ROBOT))
for s in data[:20]:
    core.step(s)
scan, p = data[20], core.params
lam = math.radians(p.seg_lambda_deg)
seg = (p.seg_gap, lam, p.range_noise, p.range_noise_abs, p.seg_noise_k)
pts = scan_points(scan)
cl0 = cluster_points(pts, *seg, p.min_points, p.seg_max_beam_gap)
cl1 = split_concave(pts, cl0, p.range_noise, p.range_noise_abs, p.concave_k, p.min_points)
cl = split_corners(pts, cl1, p.large_extent, p.corner_dev_frac * p.large_extent)
dets = detect(pts, cl, core.fit)
view = ScanView.of_points(pts, scan)
tab = core.tracker.tab
mc = moving_clusters(dets.k, tab["last_detection"], tab["moving"])
geo = static_geometry(pts, cl, mc, *seg)
fs = core.freespace
def remember():
    fs.remember(dets, view, tab)
    fs.past.pop()
try:   # a scan built in this process keeps its ranges' array (shared/trusted_rows.py)
    import numpy as np
    from shared.trusted_rows import floats
    kept = scan.model_copy(update={"ranges": floats(np.asarray(scan.ranges, float))})
except ImportError:    # (a checkout without it: its scans are lists)
    kept = scan
from shared.codec import encode
msg = core._obstacle_list(scan, geo)
pieces = {
    "nothing": lambda: None,
    "scan_points": lambda: scan_points(scan),
    "scan_points_kept": lambda: scan_points(kept),
    "encode_obstacles": lambda: encode(msg),
    "encode_scan": lambda: encode(kept),
    "cluster_points (with the gaps)": lambda: cluster_points(pts, *seg, p.min_points,
                                                             p.seg_max_beam_gap),
    "split_concave": lambda: split_concave(pts, cl0, p.range_noise, p.range_noise_abs,
                                           p.concave_k, p.min_points),
    "detect (fits, ends, R)": lambda: detect(pts, cl, core.fit),
    "FreeSpace.seen": lambda: fs.seen(view),
    "FreeSpace.evidence": lambda: fs.evidence(dets, view),
    "FreeSpace.remember": remember,
    "RingSensor.step": lambda: core.rings.step(dets, scan.range_max),
    "static_geometry": lambda: static_geometry(pts, cl, mc, *seg),
    "split_corners": lambda: split_corners(pts, cl1, p.large_extent,
                                           p.corner_dev_frac * p.large_extent),
    "ScanView.of_points": lambda: ScanView.of_points(pts, scan),
    "obstacle_list": lambda: core._obstacle_list(scan, geo),
}
pid = str(os.getpid())
ctl = lambda *a: subprocess.run(["callgrind_control", *a, pid], capture_output=True)
for name, f in pieces.items():
    f()
    ctl("-z")
    ctl("-i", "on")
    for _ in range(REPS):
        f()
    ctl("-i", "off")
    ctl("-d", name.split()[0])
"""


def callgrind_dumps(root: Path, script: str, *args: str) -> dict[str, int]:
    """Run ``python -c script args`` of the checkout ``root`` under callgrind, instrumented
    only where the script turns it on: the total instructions of each dump, keyed by its
    trigger (``dump NAME`` for the script's own, ``Program termination`` for the last)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        env = {**os.environ, "PYTHONPATH": str(root)}
        subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no",
                        f"--callgrind-out-file={out}", sys.executable, "-c", script, *args],
                       cwd=root, env=env, check=True, capture_output=True)
        found = {}
        for f in Path(tmp).glob("callgrind.out*"):
            text = f.read_text().splitlines()
            trig = [ln for ln in text if ln.startswith("desc: Trigger:")]
            tot = [int(ln.split()[1]) for ln in text if ln.startswith("totals:")]
            if trig and tot:
                found[trig[0][len("desc: Trigger: "):]] = tot[-1]
    return found


def instructions_of_pieces(root: Path, reps: int = 10) -> dict[str, float]:
    """Thousands of instructions per call of each piece of a step (``_PIECES``) of the
    checkout ``root``, less those of an empty call."""
    found = {trig.rsplit(" ", 1)[-1]: tot / reps / 1e3
             for trig, tot in callgrind_dumps(root, _PIECES, str(reps)).items()
             if trig.startswith("dump ")}
    names = list(_PIECE_NAMES)
    base = found.get("nothing", 0.0)
    return {n: found[n.split()[0]] - base for n in names if n.split()[0] in found}


_PIECE_NAMES = ("scan_points", "scan_points_kept (a scan built in this process)",
                "encode_obstacles (the ObstacleList's bytes)",
                "encode_scan (a LaserScan's bytes, built in this process)",
                "cluster_points (with the gaps)", "split_concave",
                "detect (fits, ends, R)", "FreeSpace.seen (the dropout fill)",
                "FreeSpace.evidence", "FreeSpace.remember",
                "RingSensor.step", "static_geometry", "split_corners", "ScanView.of_points",
                "obstacle_list (the messages, with the static lists)")


def instructions_per_step(root: Path, scans: int) -> float:
    """Millions of instructions per ``TrackingCore.step`` of the checkout ``root``."""
    total = callgrind_dumps(root, _CHILD, str(scans)).get("Program termination")
    if total is None:
        raise RuntimeError("callgrind wrote no totals")
    return total / scans / 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.bench.instructions",
                                 description="instructions per tracking step under callgrind")
    ap.add_argument("--scans", type=int, default=10, help="instrumented scans (default 10)")
    ap.add_argument("--baseline", metavar="DIR", help="also a checkout of an earlier commit")
    ap.add_argument("--pieces", action="store_true", help="also the pieces of a step")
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
    if args.pieces:
        new_p = instructions_of_pieces(ROOT)
        old_p = instructions_of_pieces(Path(args.baseline).resolve()) if args.baseline else {}
        print("thousands of instructions per call" + (": baseline, this checkout"
                                                      if old_p else ""))
        for name, k in new_p.items():
            print(f"  {name}: " + (f"{old_p[name]:.0f}, " if name in old_p else "") + f"{k:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
