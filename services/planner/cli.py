"""``goanav goa-demo``: run the GOA optimiser on a standard test function.

    goanav goa-demo --function sphere --dim 2 --seed 0
    goanav goa-demo --function rastrigin --dim 2 --iterations 300 --variant reference
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from services.helpfmt import DefaultsHelpFormatter
from . import goa


def _demo(args: argparse.Namespace) -> int:
    f, half = goa.FUNCTIONS[args.function]
    half = args.half_width if args.half_width is not None else half
    lb, ub = -half * np.ones(args.dim), half * np.ones(args.dim)
    t0 = time.perf_counter()
    res = goa.goa_minimise(f, lb, ub, n_agents=args.agents, iterations=args.iterations,
                           seed=args.seed, variant=args.variant)
    ms = (time.perf_counter() - t0) * 1e3
    print(f"best value {res.best_f:.6g}")
    if args.verbose:
        print(f"best x {np.array2string(res.best_x, precision=6)}")
        print(f"{res.iterations} iterations x {args.agents} agents, {res.n_evals} evaluations, "
              f"{ms:.1f} ms ({ms / max(res.iterations, 1):.3f} ms per iteration); "
              f"variant {res.variant} {res.options}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("goa-demo", help="run GOA on a test function, print the best value",
                       description="Minimise a standard test function with the grasshopper "
                       "optimisation algorithm (services.planner.goa) and print the best "
                       "value found. Box: [-w, w]^dim with the function's usual w.",
                       formatter_class=DefaultsHelpFormatter)
    p.add_argument("--function", choices=sorted(goa.FUNCTIONS), default="sphere",
                   help="test function (minimum 0)")
    p.add_argument("--dim", type=int, default=2, help="dimensions D")
    p.add_argument("--agents", type=int, default=100, help="grasshoppers N")
    p.add_argument("--iterations", type=int, default=200, help="position updates L")
    p.add_argument("--seed", type=int, default=0, help="seed of the initial population")
    p.add_argument("--variant", choices=sorted(goa.VARIANTS), default=goa.DEFAULT_VARIANT,
                   help="reference = the authors' MATLAB code; paper = the paper's text")
    p.add_argument("--half-width", type=float, default=None,
                   help="half width w of the search box (default: the function's usual)")
    p.add_argument("-v", "--verbose", action="store_true", help="also print x, timing, options")
    p.set_defaults(func=_demo)
