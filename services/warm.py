"""``goanav warm``: compile the compiled kernels (numba) once, ahead of their first use.

The tracker's and the planners' hot paths are numba kernels compiled on first use and
cached on disk (``__pycache__`` beside their modules, or ``NUMBA_CACHE_DIR``). Compiling
them takes some 20-60 s of CPU; every process that meets an empty cache pays it, so a
fresh install (``make install``) and ``make test`` run this first: a few short episodes
that reach every kernel with the argument types the services use (a cm-scale paper
scenario with ``goa``, a metre-scale crowd with ``goa-mpc``, with the tracker's default
settings). With a warm cache it takes a few seconds.

    goanav warm            # compile (or load) every kernel, print what it ran
    goanav warm --quiet
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from services.helpfmt import DefaultsHelpFormatter

SCENARIOS = Path(__file__).resolve().parents[1] / "deploy" / "scenarios"
WARM_JOBS: tuple[tuple[str, str], ...] = (
    ("dynamic45.yaml", "goa"),             # cm, the paper's method, movers
    ("crowd-crossing.yaml", "goa-mpc"),    # m, people (legs), 270 deg laser
)
"""(scenario file, planner) pairs run for a few simulated seconds each."""
WARM_SECONDS = 2.0
"""Simulated time per warm episode, s: enough for tracks to be confirmed and moving."""


def warm(quiet: bool = False) -> float:
    """Run the warm episodes in this process; the CPU seconds they took."""
    from services.evaluation.runner import Job, run_job

    t0 = time.process_time()
    for name, planner in WARM_JOBS:
        t = time.process_time()
        run_job(Job(str(SCENARIOS / name), planner, 1,
                    sets=(f"scenario:time_limit={WARM_SECONDS}",)))
        if not quiet:
            print(f"warm: {name} with {planner}: {time.process_time() - t:.1f} s CPU",
                  flush=True)
    from services.tracking.filters import warm as warm_filters
    warm_filters()     # what the episodes may not reach (a merged cluster's members)
    return time.process_time() - t0


def _main(args: argparse.Namespace) -> int:
    cpu = warm(quiet=args.quiet)
    if not args.quiet:
        print(f"warm: kernels compiled or loaded from the cache in {cpu:.1f} s CPU")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("warm", help="compile the numba kernels ahead of their first use",
                       description=__doc__.split("\n\n")[1],
                       formatter_class=DefaultsHelpFormatter)
    p.add_argument("--quiet", action="store_true", help="print nothing")
    p.set_defaults(func=_main)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m services.warm")
    parser.add_argument("--quiet", action="store_true")
    sys.exit(_main(parser.parse_args()))
