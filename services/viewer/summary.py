"""The episode line for people: a short, rounded summary with units; the full detail
goes to a JSON file (and ``--json`` prints it for scripts).

    >>> human_line({"outcome": "success", "path_length": 123.04, "arrival_time": 24.8,
    ...             "straight_distance": 121.79, "min_clearance": 0.61, "unit": "cm",
    ...             "steps": 248, "unsafe_time": 0.0, "safety_distance": 1.5},
    ...            scenario="static30", seed=1)
    'static30 seed 1: success in 24.8 s, path 123 cm (1.01 x straight 121.8 cm), closest 0.61 cm, unsafe 0.0 s (< 1.5 cm)'
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping

GLOSSARY = {
    "outcome": "success (within the goal tolerance), collision, timeout (time limit) or "
               "blocked (no progress possible)",
    "path_length": "length of the path the robot drove, length unit",
    "arrival_time": "simulation time at success, s",
    "straight_distance": "straight-line distance from start to target, length unit",
    "min_clearance": "smallest gap between the robot disc and any obstacle over the run "
                     "(swept motion), length unit; below 0 is a collision",
    "unsafe_time": "simulation seconds during which that gap was below safety_distance",
    "safety_distance": "the gap counted as unsafe, length unit (default: one robot radius)",
}


def _num(x: Any, digits: int) -> str:
    """Fixed decimals (times)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{float(x):.{digits}f}"


def _sig(x: Any, digits: int = 3) -> str:
    """Significant digits (lengths: the same figures in cm and in m)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{float(x):.{digits}g}"


def human_line(res: Mapping[str, Any], scenario: str = "", seed: int | None = None) -> str:
    """One line a person reads: outcome, time, path against the straight line, the
    closest approach and the unsafe time, each with its unit."""
    unit = res.get("unit") or ""
    u = f" {unit}" if unit else ""
    head = " ".join(x for x in (scenario, f"seed {seed}" if seed is not None else "") if x)
    outcome = str(res.get("outcome", "?"))
    when = (f" in {_num(res.get('arrival_time'), 1)} s" if outcome == "success"
            else f" at {_num(res.get('time'), 1)} s" if res.get("time") is not None else "")
    path, straight = res.get("path_length"), res.get("straight_distance")
    ratio = (f" ({float(path) / float(straight):.2f} x straight {_sig(straight, 4)}{u})"
             if path is not None and straight else "")
    parts = [f"{outcome}{when}", f"path {_sig(path, 4)}{u}{ratio}",
             f"closest {_sig(res.get('min_clearance'))}{u}"]
    if res.get("unsafe_time") is not None:
        sd = res.get("safety_distance")
        parts.append(f"unsafe {_num(res.get('unsafe_time'), 1)} s"
                     + (f" (< {_sig(sd)}{u})" if sd is not None else ""))
    return (f"{head}: " if head else "") + ", ".join(parts)


def write_detail(path: str | Path, res: Mapping[str, Any], **context: Any) -> Path:
    """The full episode line (and context such as scenario, seed, planner) as JSON, with
    the glossary of its main keys."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {**context, **res, "glossary": GLOSSARY}
    path.write_text(json.dumps(doc, indent=2, sort_keys=False, default=str) + "\n")
    return path
