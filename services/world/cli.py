"""``goanav scenario check FILE...`` and ``goanav scenario show FILE [--seed N]``."""
from __future__ import annotations

import argparse
import json
import sys

from shared.scenario import ScenarioError, load_scenario


def _check(args: argparse.Namespace) -> int:
    bad = 0
    for path in args.files:
        try:
            sc = load_scenario(path)
            world = sc.resolve(args.seed)
        except ScenarioError as exc:
            print(f"FAIL {exc}", file=sys.stderr)
            bad += 1
            continue
        print(f"OK   {path}: {world.summary()}")
    return 2 if bad else 0


def _show(args: argparse.Namespace) -> int:
    try:
        world = load_scenario(args.file).resolve(args.seed)
    except ScenarioError as exc:
        print(exc, file=sys.stderr)
        return 2
    doc = {
        "scenario": world.scenario.name,
        "seed": world.seed,
        "straight_distance": world.straight_distance,
        "robot": world.scenario.robot.model_dump(mode="json"),
        "target": world.target.model_dump(mode="json"),
        "obstacles": [o.model_dump(mode="json") for o in world.obstacles],
    }
    try:
        print(json.dumps(doc, indent=None if args.compact else 2))
    except BrokenPipeError:  # e.g. piped into head
        pass
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scenario", help="check or show scenario files",
                       description="Validate scenario files (YAML) or print one resolved "
                       "for a seed. Lengths in the scenario's unit, times in s; see docs/world.md.")
    ssub = p.add_subparsers(dest="scenario_command", metavar="SUBCOMMAND", required=True)
    c = ssub.add_parser("check", help="validate scenario files",
                        description="Validate each FILE (fields, units, overlaps) and place its "
                        "random obstacles for the seed. Prints OK with a one-line summary or "
                        "the error (file: field.path: message). Exit code 2 if any is bad.")
    c.add_argument("files", nargs="+", metavar="FILE", help="scenario YAML file(s)")
    c.add_argument("--seed", type=int, default=None,
                   help="seed for the random placement (default: each file's seed)")
    c.set_defaults(func=_check)
    s = ssub.add_parser("show", help="print a scenario resolved for a seed, as JSON",
                        description="Print the concrete obstacles (populations placed, random "
                        "speeds drawn; angles in rad) and the target motion of FILE for a seed.")
    s.add_argument("file", metavar="FILE", help="scenario YAML file")
    s.add_argument("--seed", type=int, default=None, help="run seed (default: the file's seed)")
    s.add_argument("--compact", action="store_true", help="one line of JSON")
    s.set_defaults(func=_show)
