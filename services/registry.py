"""The services goanav knows by name: where their settings and entry point live.

Each service package ``services/<name>/`` has ``shell.py`` with a settings class
``Settings`` (a :class:`shared.settings.ServiceSettings`) and ``main(settings, stop=None)``.
"""
from __future__ import annotations

import importlib
from typing import Any

SERVICES: dict[str, str] = {
    "world": "services.world.shell",
    "sensing": "services.sensing.shell",
    "tracking": "services.tracking.shell",
    "planner": "services.planner.shell",
    "view": "services.foxglove.shell",
    "recorder": "services.recorder.shell",
    "ros2": "services.ros2.shell",
}


def load(name: str) -> Any:
    """The shell module of service ``name``."""
    if name not in SERVICES:
        raise KeyError(f"unknown service {name!r}; known: {', '.join(SERVICES)}")
    return importlib.import_module(SERVICES[name])
