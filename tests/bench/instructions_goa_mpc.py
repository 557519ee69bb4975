"""Instructions per goa-mpc plan cycle under valgrind's callgrind: the figure of
``bench_goa_mpc`` (the same running scenes, cm, 30 tracks) that the load of a shared
machine does not move. Not a ``bench_*`` module (it needs valgrind and takes minutes).

    python -m tests.bench.instructions_goa_mpc [--cycles 60] [--drive unicycle] [--points]
                                               [--baseline DIR]

Runs the cycles in a child process under ``valgrind --tool=callgrind --instr-atstart=no``
(10 cycles of warm-up uninstrumented), instrumentation on for each timed ``plan()`` alone
and a dump after each (``callgrind_control``), and prints millions of instructions per
cycle: p50, p99, mean, and the cycles that replanned the route; with ``--baseline`` the
same for the checkout DIR and the ratio old / new.
"""
from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

from .instructions import callgrind_dumps

ROOT = Path(__file__).resolve().parents[2]

_CHILD = """
import os, subprocess, sys
import numpy as np
from services.planner.base import make_planner
from shared import messages as m
from tests.planner import sim
from tests.bench.bench_planner import B, _cycle_scene
from tests.bench.bench_goa_mpc import _wall
n, drive, points = int(sys.argv[1]), sys.argv[2], sys.argv[3] == "1"
pl = make_planner("goa-mpc")
tgt = m.Target(stamp=0.0, x=90.0, y=50.0, tolerance=2.0)
scenes = [_cycle_scene(s) for s in range(4)]
wall = _wall() if points else []
pid = str(os.getpid())
ctl = lambda *a: subprocess.run(["callgrind_control", *a, pid], capture_output=True)
for i in range(n + 10):
    obs, p = scenes[(i // 50) % len(scenes)]
    t = 0.1 * i
    p = p + np.array([0.02 * (i % 50), 0.0])
    ol = sim.obstacle_list(obs, i, t).model_copy(update={"static_points": wall, "unit": "cm"})
    od = sim.odom(p, i, t, B).model_copy(update={"drive": drive, "unit": "cm"})
    r0 = pl.route.replans if pl.route is not None else 0
    if i >= 10:
        ctl("-z")
        ctl("-i", "on")
    pl.plan(t, od, tgt, ol)
    if i >= 10:
        ctl("-i", "off")
        ctl("-d", "cycle%d_%d" % (i, pl.route.replans - r0))
"""


def instructions_per_cycle(root: Path, cycles: int, drive: str = "holonomic",
                           points: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(millions of instructions of each timed cycle, whether it replanned) of ``root``."""
    found = {}
    for trig, tot in callgrind_dumps(root, _CHILD, str(cycles), drive,
                                     "1" if points else "0").items():
        if "cycle" in trig:
            i, rep = trig.rsplit("cycle", 1)[-1].split("_")
            found[int(i)] = (tot / 1e6, int(rep) > 0)
    if not found:
        raise RuntimeError("callgrind wrote no cycle dumps")
    rows = [found[i] for i in sorted(found)]
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


def _line(name: str, mi: np.ndarray, rep: np.ndarray) -> str:
    re = f", replanning cycles {np.round(mi[rep], 1).tolist()}" if rep.any() else ""
    return (f"{name}: p50 {np.percentile(mi, 50):.2f}, p99 {np.percentile(mi, 99):.2f}, "
            f"mean {mi.mean():.2f} M instructions per cycle (n {len(mi)}){re}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.bench.instructions_goa_mpc",
                                 description="instructions per goa-mpc cycle under callgrind")
    ap.add_argument("--cycles", type=int, default=60, help="instrumented cycles (default 60)")
    ap.add_argument("--drive", default="holonomic", choices=("holonomic", "unicycle"))
    ap.add_argument("--points", action="store_true", help="a wall of static points too")
    ap.add_argument("--baseline", metavar="DIR", help="also a checkout of an earlier commit")
    args = ap.parse_args(argv)
    if not (shutil.which("valgrind") and shutil.which("callgrind_control")):
        print("valgrind (with callgrind_control) is not installed", file=sys.stderr)
        return 2
    new, rep = instructions_per_cycle(ROOT, args.cycles, args.drive, args.points)
    print(_line("this checkout", new, rep))
    if args.baseline:
        old, rep_o = instructions_per_cycle(Path(args.baseline).resolve(), args.cycles,
                                            args.drive, args.points)
        print(_line(f"baseline {args.baseline}", old, rep_o))
        print(f"old / new: p50 {np.percentile(old, 50) / np.percentile(new, 50):.2f}, "
              f"p99 {np.percentile(old, 99) / np.percentile(new, 99):.2f}, "
              f"mean {old.mean() / new.mean():.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
