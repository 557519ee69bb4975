"""``goanav warm``: compile the compiled kernels (numba) once, ahead of their first use.

The tracker's and the planners' hot paths are numba kernels compiled on first use and
cached on disk (``__pycache__`` beside their modules, or ``NUMBA_CACHE_DIR``). Compiling
them takes some 20-60 s of CPU; every process that meets an empty cache pays it, so a
fresh install (``make install``) and ``make test`` run this first: a few short episodes
that reach every kernel with the argument types the services use (a cm-scale paper
scenario with ``goa``, a metre-scale crowd with ``goa-mpc``, with the tracker's default
settings). With a warm cache it takes a few seconds. An empty cache is filled by two
processes at once first (the tracker's kernels beside the rest), then the episodes run.

    goanav warm            # compile (or load) every kernel, print what it ran
    goanav warm --quiet
    goanav warm --jobs 1   # one process only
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


def _cache_warm() -> bool:
    """Whether numba's cache holds an index of any of our kernels (a fresh install: none)."""
    import os

    root = Path(os.environ.get("NUMBA_CACHE_DIR") or Path(__file__).resolve().parent)
    return next(root.rglob("*.nbi"), None) is not None


def _compile_part(part: str) -> None:
    """One half of a cold compile, in a process of its own: the tracker's kernels (its
    synthetic scenes, ``preload.warm_kernels``), or everything else (the warm episodes with
    true perception: world, laser, planners)."""
    from services.evaluation.runner import Job, run_job

    if part == "tracker":
        from services.tracking.preload import warm_kernels
        warm_kernels()
        return
    for name, planner in WARM_JOBS:
        run_job(Job(str(SCENARIOS / name), planner, 1,
                    sets=(f"scenario:time_limit={WARM_SECONDS}",), perception="truth"))


def warm(quiet: bool = False, jobs: int = 2) -> float:
    """Run the warm episodes in this process; the CPU seconds they took. With ``jobs`` > 1
    an empty cache is first filled by two processes at once (``_compile_part``: the tracker
    and the rest compile side by side), then the episodes here load what they wrote and
    compile whatever types those missed."""
    from services.evaluation.runner import Job, run_job

    if jobs > 1 and not _cache_warm():
        from concurrent.futures import ProcessPoolExecutor

        t = time.perf_counter()
        with ProcessPoolExecutor(2) as ex:
            list(ex.map(_compile_part, ("tracker", "rest")))
        if not quiet:
            print(f"warm: cold cache filled by 2 processes in {time.perf_counter() - t:.1f} s",
                  flush=True)
    t0 = time.process_time()
    for name, planner in WARM_JOBS:
        t = time.process_time()
        # the ring sensor as the tracking service runs it (in process it is off by default)
        run_job(Job(str(SCENARIOS / name), planner, 1,
                    sets=(f"scenario:time_limit={WARM_SECONDS}", "tracking:publish_rings=true")))
        if not quiet:
            print(f"warm: {name} with {planner}: {time.process_time() - t:.1f} s CPU",
                  flush=True)
    from services.tracking.filters import warm as warm_filters
    warm_filters()     # what the episodes may not reach (a merged cluster's members)
    return time.process_time() - t0


def _main(args: argparse.Namespace) -> int:
    cpu = warm(quiet=args.quiet, jobs=args.jobs)
    if not args.quiet:
        print(f"warm: kernels compiled or loaded from the cache in {cpu:.1f} s CPU")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("warm", help="compile the numba kernels ahead of their first use",
                       description=__doc__.split("\n\n")[1],
                       formatter_class=DefaultsHelpFormatter)
    p.add_argument("--quiet", action="store_true", help="print nothing")
    p.add_argument("--jobs", type=int, default=2,
                   help="processes that fill an empty cache side by side (1: this one alone)")
    p.set_defaults(func=_main)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m services.warm")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--jobs", type=int, default=2)
    sys.exit(_main(parser.parse_args()))
