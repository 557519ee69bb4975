"""``goanav view``: the live view, a Foxglove WebSocket server attached to a running system."""
from __future__ import annotations

import argparse
import sys

from shared.settings import SettingsError

from ..run_cli import add_settings_args, settings_from_args


def _view(args: argparse.Namespace) -> int:
    from .shell import Settings, main

    try:
        settings = settings_from_args(Settings, args, port=args.port, host=args.host)
    except SettingsError as exc:
        print(f"goanav view: {exc}", file=sys.stderr)
        return 2
    return main(settings)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="live view: a Foxglove WebSocket server (open it in Foxglove)",
                       description="Subscribe to the running system and serve it to the Foxglove "
                       "app over the Foxglove WebSocket protocol (foxglove-sdk) in well-known "
                       "schemas: the arena, true obstacles (faint), the laser scan with its frame "
                       "transforms, tracks, the robot and its path, the target, the planner's "
                       "swarm and choice, plots of speed, clearance and plan time. In Foxglove: "
                       "Open connection -> ws://127.0.0.1:PORT; layout deploy/foxglove-layout.json "
                       "(docs/view.md). Stops on Ctrl-C.")
    p.add_argument("--port", type=int, help="WebSocket port (default 8765; 0: any free port)")
    p.add_argument("--host", help="address to bind (default 127.0.0.1)")
    add_settings_args(p)
    p.set_defaults(func=_view)
