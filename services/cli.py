"""The ``goanav`` command line. Each subcommand has ``--help``.

Subcommands are registered by the modules listed in ``_COMMAND_MODULES``: each has
``register(subparsers)`` adding its parsers with ``set_defaults(func=...)``; ``func(args)``
returns the exit code.

Start-up is lazy: ``goanav COMMAND ...`` imports only the module of COMMAND (listed in
``_COMMANDS``; a command not listed there makes every module load, as before), and
``goanav --help`` imports none. A new command gets a line in ``_COMMANDS``.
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
    "services.warm",           # warm (compile the kernels)
]

_COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("services.run_cli", "start one service alone"),
    "scenario": ("services.world.cli", "check or show scenario files"),
    "up": ("services.launcher.cli", "run the router and every service (the whole system)"),
    "router": ("services.launcher.cli", "run a Zenoh router (loopback by default)"),
    "snapshot": ("services.viewer.cli", "write a picture of the running world"),
    "eval-tracking": ("services.tracking.cli", "score the tracker against ground truth (no Zenoh)"),
    "replay": ("services.tracking.cli", "publish a ROS bag's laser scans on goanav/<robot>/scan"),
    "goa-demo": ("services.planner.cli", "run GOA on a test function, print the best value"),
    "status": ("services.status.cli", "list the live services and their health"),
    "bench": ("services.evaluation.cli",
              "evaluate planners on scenarios over seeded runs (the paper's tables)"),
    "view": ("services.foxglove.cli", "live view of a running system in Foxglove (WebSocket)"),
    "record": ("services.recorder.cli", "record every topic of a running system to MCAP"),
    "play": ("services.recorder.cli", "republish an MCAP recording on Zenoh"),
    "warm": ("services.warm", "compile the numba kernels ahead of their first use"),
}
"""command -> (module that registers it, one-line help shown by ``goanav --help``)."""


def build_parser(modules: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser with the commands of ``modules`` (default: every module) registered in
    full, and every other command of ``_COMMANDS`` as a name with its help line."""
    p = argparse.ArgumentParser(
        prog="goanav",
        description="Online path planning with the grasshopper optimisation algorithm "
                    "(world simulation, sensing, tracking and planning as Zenoh services).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Run 'goanav COMMAND --help' for the options of a command.",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for mod in _COMMAND_MODULES if modules is None else modules:
        try:
            m = importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name and mod.startswith(exc.name):
                continue  # that part is not built yet
            raise
        m.register(sub)
    for name, (_, text) in _COMMANDS.items():
        if name not in sub.choices:
            sub.add_parser(name, help=text)
    return p


def _parser_for(argv: list[str]) -> argparse.ArgumentParser:
    """Only the module of the command in ``argv`` (none for bare options such as --help;
    every module for a command not in ``_COMMANDS``)."""
    cmd = next((a for a in argv if not a.startswith("-")), None)
    if cmd is None:
        return build_parser([])
    return build_parser([_COMMANDS[cmd][0]] if cmd in _COMMANDS else None)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    from shared.kernel_cache import ensure_fresh
    ensure_fresh()                        # no stale compiled kernel after a source edit
    parser = _parser_for(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
