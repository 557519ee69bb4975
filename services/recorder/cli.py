"""``goanav record`` and ``goanav play``: MCAP recordings of every topic."""
from __future__ import annotations

import argparse
import sys

from shared.settings import SettingsError
from shared.zconfig import DEFAULT_ROUTER

from ..run_cli import add_settings_args, settings_from_args


def _names(text: str | None) -> list[str]:
    return [t.strip() for t in (text or "").split(",") if t.strip()]


def _record(args: argparse.Namespace) -> int:
    from .shell import Settings, main

    extra = {"out": args.out, "topics": _names(args.topics) or None,
             "view": False if args.no_view else None, "overwrite": True if args.force else None}
    try:
        settings = settings_from_args(Settings, args, **extra)
    except SettingsError as exc:
        print(f"goanav record: {exc}", file=sys.stderr)
        return 2
    return main(settings)


def _play(args: argparse.Namespace) -> int:
    from .play import run

    if not args.rate >= 0:
        print(f"goanav play: --rate {args.rate}: must be >= 0 (0: as fast as possible)", file=sys.stderr)
        return 2
    return run(args.file, args.router, args.rate, _names(args.replace), args.graph, args.lockstep)


def register(sub: argparse._SubParsersAction) -> None:
    r = sub.add_parser("record", help="record every topic to an MCAP file",
                       description="Subscribe to every topic of the registry (or --topics) and "
                       "write the msgpack payloads as they travelled to MCAP, one channel per key "
                       "with the JSON Schema of its message, receive time (log_time) and the "
                       "message's simulation stamp (publish_time), plus the Foxglove-schema "
                       "channels of the live view. Stops and finishes the file on Ctrl-C / "
                       "SIGTERM (docs/recording.md).")
    r.add_argument("--out", required=True, metavar="FILE.mcap", help="file to write")
    r.add_argument("--topics", metavar="NAME,...", help="registry topic names (default: all)")
    r.add_argument("--no-view", action="store_true", help="without the Foxglove-schema channels")
    r.add_argument("--force", action="store_true", help="overwrite an existing file")
    add_settings_args(r)
    r.set_defaults(func=_record)

    p = sub.add_parser("play", help="republish an MCAP recording on Zenoh",
                       description="Publish the goanav channels of a recording in log-time order "
                       "at --rate times the recorded pace, leaving out what the live services "
                       "named in --replace produce (their output topics in the graph; on a topic "
                       "another process also writes, their messages by source). Prints one JSON "
                       "line with the counts per key (docs/recording.md).")
    p.add_argument("file", metavar="FILE.mcap", help="recording to play")
    p.add_argument("--rate", type=float, default=1.0, help="pace factor (default 1; 0: as fast as possible)")
    p.add_argument("--replace", metavar="SERVICE,...", help="processes whose outputs are left out, e.g. tracking,planner")
    p.add_argument("--lockstep", action="store_true",
                   help="pace by world steps: wait for the live replacements' outputs of step k before step k+1 (ignores --rate)")
    p.add_argument("--router", default=DEFAULT_ROUTER, help=f"router endpoint (default {DEFAULT_ROUTER})")
    p.add_argument("--graph", metavar="FILE", help="process graph (default deploy/graph.yaml)")
    p.set_defaults(func=_play)
