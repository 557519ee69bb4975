"""Run the goanav benchmarks and print their figures (nothing is asserted).

    python -m tests.bench                    # every tests/bench/bench_*.py module
    python -m tests.bench --quick            # fewer repetitions
    python -m tests.bench --only raycast     # one module (repeatable; bench_ prefix optional)
    python -m tests.bench --json out.json    # also write the figures as JSON
"""
from __future__ import annotations

import argparse
import datetime as _dt
import importlib
import importlib.metadata
import json
import math
import os
import pkgutil
import platform
import sys
import time
import traceback
from typing import Any

import numpy as np

import tests.bench as _pkg

SUFFIX_UNITS = {"_us": "us", "_ms": "ms", "_ns": "ns", "_s": "s", "_hz": "Hz",
                "_bytes": "bytes", "_pct": "%"}


def discover() -> list[str]:
    """Names (without the ``bench_`` prefix) of the benchmark modules, sorted."""
    return sorted(m.name[len("bench_"):] for m in pkgutil.iter_modules(_pkg.__path__)
                  if m.name.startswith("bench_"))


def machine() -> dict[str, Any]:
    def version(dist: str) -> str:
        try:
            return importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            return "-"

    return {"cpus": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "zenoh": version("eclipse-zenoh"),
            "pydantic": version("pydantic"), "platform": platform.platform(),
            "machine": platform.machine(),
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}


def unit_of(name: str) -> str:
    for suffix, unit in SUFFIX_UNITS.items():
        if name.endswith(suffix):
            return unit
    return ""


def rows(figures: Any, prefix: str = "") -> list[tuple[str, Any, str]]:
    """Flatten a module's figures into (figure, value, unit) rows."""
    out: list[tuple[str, Any, str]] = []
    if not isinstance(figures, dict):
        return [(prefix or "result", figures, "")]
    for key, val in figures.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(val, dict) and "p50" in val:
            unit = str(val.get("unit", unit_of(name)))
            for k in ("p50", "p99", "mean"):
                if k in val:
                    out.append((f"{name}.{k}", val[k], unit))
            if "n" in val:
                out.append((f"{name}.n", val["n"], ""))
        elif isinstance(val, dict) and "value" in val:
            out.append((name, val["value"], str(val.get("unit", unit_of(name)))))
        elif isinstance(val, dict):
            out.extend(rows(val, name))
        else:
            out.append((name, val, unit_of(name)))
    return out


def fmt(v: Any) -> str:
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            return str(v)
        return f"{v:.4g}" if abs(v) < 1e5 else f"{v:.0f}"
    return str(v)


def jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if math.isfinite(x) else str(x)   # JSON has no inf / NaN
    if isinstance(x, (str, int, bool)) or x is None:
        return x
    return str(x)


def run_module(name: str, quick: bool) -> tuple[dict[str, Any] | None, str, float]:
    """(figures, error text, seconds taken) of one benchmark module."""
    t0 = time.perf_counter()
    try:
        mod = importlib.import_module(f"{_pkg.__name__}.bench_{name}")
        figures = mod.run(quick)
        if not isinstance(figures, dict):
            raise TypeError(f"run() returned {type(figures).__name__}, expected a dict")
        return figures, "", time.perf_counter() - t0
    except (Exception, SystemExit):
        return None, traceback.format_exc(), time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.bench", description=(
        "Run goanav benchmarks (tests/bench/bench_*.py), print a table of figures "
        "(median p50, p99 ...) and optionally write them as JSON. Nothing is asserted."))
    p.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    p.add_argument("--only", metavar="NAME", action="append", default=[],
                   help="run only this module (e.g. raycast or bench_raycast); repeatable, "
                        "or comma-separated")
    p.add_argument("--json", metavar="FILE", help="also write machine, date and figures to FILE")
    p.add_argument("--list", action="store_true", help="list the benchmark modules and exit")
    args = p.parse_args(argv)

    names = discover()
    if args.list:
        print("\n".join(names))
        return 0
    if args.only:
        wanted = [w.strip().removeprefix("bench_") for item in args.only for w in item.split(",")
                  if w.strip()]
        unknown = [w for w in wanted if w not in names]
        if unknown:
            print(f"unknown benchmark(s): {', '.join(unknown)}; known: {', '.join(names)}",
                  file=sys.stderr)
            return 2
        names = [n for n in names if n in wanted]

    info = machine()
    print(f"goanav benchmarks{' (quick)' if args.quick else ''}, {info['date']}")
    print(f"machine: {info['cpus']} cpus, {info['machine']}, {info['platform']}; python "
          f"{info['python']}, numpy {info['numpy']}, zenoh {info['zenoh']}, pydantic "
          f"{info['pydantic']}")
    results: dict[str, Any] = {}
    failed: list[str] = []
    table: list[tuple[str, str, str, str]] = []
    for name in names:
        print(f"running {name} ...", flush=True)
        figures, error, took = run_module(name, args.quick)
        if figures is None:
            failed.append(name)
            results[name] = {"error": error.strip().splitlines()[-1], "traceback": error}
            print(f"  {name} FAILED after {took:.1f} s:\n{error}", file=sys.stderr, flush=True)
            table.append((name, "ERROR", error.strip().splitlines()[-1], ""))
            continue
        results[name] = figures
        for fig, val, unit in rows(figures):
            table.append((name, fig, fmt(val), unit))
        print(f"  done in {took:.1f} s", flush=True)

    if table:
        head = ("benchmark", "figure", "value", "unit")
        w = [max(len(r[i]) for r in [head, *table]) for i in range(4)]
        line = "  ".join("-" * x for x in w)
        print()
        print("  ".join(h.ljust(w[i]) for i, h in enumerate(head)))
        print(line)
        for r in table:
            print(f"{r[0].ljust(w[0])}  {r[1].ljust(w[1])}  {r[2].rjust(w[2])}  {r[3]}")
    if failed:
        print(f"\n{len(failed)} benchmark(s) failed: {', '.join(failed)}", file=sys.stderr)
    if args.json:
        doc = {"machine": info, "quick": args.quick, "results": results, "failed": failed}
        with open(args.json, "w") as f:
            json.dump(jsonable(doc), f, indent=2)
        print(f"\nwrote {args.json}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
