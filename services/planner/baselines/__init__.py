"""Baseline planners, each a plug-in registered under its logical name (see
services.planner.base). They receive exactly what GOA receives (odometry, target, tracked
obstacles) and nothing of the ground truth. Their parameters are read from
``options.<name>`` of the planner settings; docs/baselines.md describes each one and the
paper it follows."""
from __future__ import annotations

import importlib

MODULES = ("swarm", "apf", "neuro_fuzzy", "dstar_lite", "rrt_star", "dwa", "orca")
"""Submodules that register planners (a module not written yet is skipped)."""

for _m in MODULES:
    try:
        importlib.import_module(f"{__name__}.{_m}")
    except ModuleNotFoundError as _exc:          # only a missing submodule is skipped
        if _exc.name != f"{__name__}.{_m}":
            raise
