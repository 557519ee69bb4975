"""``goanav run SERVICE``: start one service alone (for swapping it, or on another host)."""
from __future__ import annotations

import argparse
import sys

from shared.settings import SettingsError, load_settings, parse_set

from . import registry


def add_settings_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="settings file (YAML); a file with one "
                   "section per service takes this service's section")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                   help="override one setting (dotted keys, YAML values), e.g. "
                        "--set zenoh.connect='[\"tcp/127.0.0.1:7447\"]'; repeatable")
    p.add_argument("--router", metavar="ENDPOINT",
                   help="router endpoint to connect to, e.g. tcp/127.0.0.1:7447 "
                        "(same as --set zenoh.connect=[ENDPOINT])")
    p.add_argument("--robot", help="robot id in key expressions (default r1)")


def settings_from_args(cls, args: argparse.Namespace, **extra):
    flags = parse_set(args.set)
    if getattr(args, "router", None):
        flags.setdefault("zenoh", {})["connect"] = [args.router]
    if getattr(args, "robot", None):
        flags["robot"] = args.robot
    for k, v in extra.items():
        if v is not None:
            flags[k] = v
    return load_settings(cls, args.config, flags)


def find_run_router(settings, tool: str) -> None:
    """No router given (no --router, zenoh.connect setting or GOANAV_ZENOH__CONNECT): use
    the newest live run's (its run file, services/launcher/runfile.py), else the default."""
    if "connect" in settings.zenoh.model_fields_set or settings.zenoh.profile != "plain":
        return
    from .launcher.runfile import discover_router

    router, info = discover_router(tool, sys.stderr)
    if info is not None:
        settings.zenoh.connect = [router]


def _run(args: argparse.Namespace) -> int:
    mod = registry.load(args.service)
    extra = {}
    fields = mod.Settings.model_fields
    for name in ("scenario", "seed"):
        val = getattr(args, name, None)
        if val is not None:
            if name not in fields:
                print(f"goanav run {args.service}: --{name} does not apply to this service",
                      file=sys.stderr)
                return 2
            extra[name] = val
    if args.lockstep:
        extra["clock_mode"] = "lockstep"
    try:
        settings = settings_from_args(mod.Settings, args, **extra)
    except SettingsError as exc:
        print(f"goanav run {args.service}: {exc}", file=sys.stderr)
        return 2
    find_run_router(settings, f"goanav run {args.service}")
    return int(mod.main(settings) or 0)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="start one service alone",
                       description="Start one service as its own process. It connects to "
                       "the Zenoh router given by --router / settings (default: the "
                       "newest live run's, from its run file, else tcp/127.0.0.1:7447). "
                       "Settings layer: file, then --set flags, then "
                       "environment (GOANAV_<FIELD>, GOANAV_<SERVICE>_<FIELD>).")
    p.add_argument("service", choices=sorted(registry.SERVICES), help="which service")
    p.add_argument("--scenario", metavar="FILE", help="scenario file (world, sensing)")
    p.add_argument("--seed", type=int, help="seed for every random draw of this service")
    p.add_argument("--lockstep", action="store_true", help="world: lockstep clock")
    add_settings_args(p)
    p.set_defaults(func=_run)
