"""The ``goanav`` command line. Each subcommand has ``--help``.

Subcommands are registered by the modules listed in ``_COMMAND_MODULES``: each has
``register(subparsers)`` adding its parsers with ``set_defaults(func=...)``; ``func(args)``
returns the exit code.
"""
from __future__ import annotations

import argparse
import importlib
import sys

_COMMAND_MODULES = [
    "services.run_cli",        # run SERVICE
    "services.world.cli",      # scenario check
    "services.launcher.cli",   # up, status
    "services.viewer.cli",     # snapshot
    "services.tracking.cli",   # eval-tracking, replay
    "services.planner.cli",    # plan-related tools
    "services.status.cli",     # status
    "services.evaluation.cli", # bench (evaluation harness)
    "services.foxglove.cli",   # view (Foxglove live view)
    "services.recorder.cli",   # record, play (MCAP)
]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="goanav",
        description="Online path planning with the grasshopper optimisation algorithm "
                    "(world simulation, sensing, tracking and planning as Zenoh services).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Run 'goanav COMMAND --help' for the options of a command.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for mod in _COMMAND_MODULES:
        try:
            m = importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name and mod.startswith(exc.name):
                continue  # that part is not built yet
            raise
        m.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
