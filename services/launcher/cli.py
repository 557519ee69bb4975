"""``goanav up`` and ``goanav router``."""
from __future__ import annotations

import argparse
import sys
import threading

from shared.node import install_stop_signals
from shared.settings import SettingsError, merge_settings, parse_set
from shared.zconfig import DEFAULT_ROUTER, build_config, router_settings

from .graph import GraphError


def _up(args: argparse.Namespace) -> int:
    from .up import up

    if args.pace is not None and not 0.0 <= args.pace <= 1000.0:
        print(f"goanav up: --pace {args.pace:g}: expected 0 (as fast as possible) .. 1000",
              file=sys.stderr)
        return 2
    extra: dict[str, dict] = {}
    for item in args.set:
        name, sep, kv = item.partition(":")
        if not sep:
            print(f"goanav up: --set {item!r}: expected PROCESS:KEY=VALUE", file=sys.stderr)
            return 2
        try:
            extra[name] = merge_settings(extra.get(name, {}), parse_set([kv]))
        except SettingsError as exc:
            print(f"goanav up: {exc}", file=sys.stderr)
            return 2
    try:
        enable = _optional_processes(args, extra)
    except GraphError as exc:
        print(f"goanav up: {exc}", file=sys.stderr)
        return 2
    try:
        if args.dry_run:
            return _dry_run(args, extra)
        return up(args.scenario, graph_path=args.graph, router=args.router, seed=args.seed,
                  lockstep=args.lockstep, headless=True, exit_on_done=args.exit_on_done,
                  picture=args.picture, wall_timeout_s=args.wall_timeout, extra_settings=extra,
                  hosts_path=args.hosts, host=args.host, pace=args.pace, run=args.run,
                  json_line=args.json, enable=enable)
    except GraphError as exc:
        print(f"goanav up: {exc}", file=sys.stderr)
        return 2


def _optional_processes(args: argparse.Namespace, extra: dict[str, dict]) -> tuple[str, ...]:
    """--view and --record FILE: the graph's optional ``view`` / ``record`` processes."""
    import os

    enable = []
    if args.view:
        enable.append("view")
    if args.record:
        path = os.path.abspath(args.record)
        if os.path.exists(path) and not args.dry_run and not extra.get("record", {}).get("overwrite"):
            raise GraphError(f"--record {args.record}: the file exists (--set record:overwrite=true to replace it)")
        enable.append("record")
        extra.setdefault("record", {}).setdefault("out", path)
    return tuple(enable)


def _dry_run(args: argparse.Namespace, extra: dict[str, dict]) -> int:
    """Print the command lines ``goanav up`` would start here, one a line (shell-quoted)."""
    import shlex

    from shared.scenario import ScenarioError, load_scenario

    from .up import launch_plan

    seed = args.seed
    if seed is None:
        try:
            seed = load_scenario(args.scenario).seed
        except ScenarioError as exc:
            print(f"goanav up: {exc}", file=sys.stderr)
            return 2
    plan = launch_plan(args.scenario, seed, graph_path=args.graph, router=args.router,
                       lockstep=args.lockstep or args.pace is not None, extra_settings=extra,
                       hosts_path=args.hosts, host=args.host, run=args.run or "",
                       pace=args.pace, enable=_optional_processes(args, extra))
    print(f"# router endpoint: {plan.router}" + ("" if plan.router_argv else
                                                   " (the router runs on another host)"))
    for argv in ([plan.router_argv] if plan.router_argv else []) + [a for _, a in plan.processes]:
        print(shlex.join(argv))
    return 0


def _router(args: argparse.Namespace) -> int:
    import zenoh

    stop = threading.Event()
    install_stop_signals(stop)
    try:
        session = zenoh.open(build_config(router_settings(args.listen)))
    except Exception as exc:  # zenoh raises its own error type
        why = "the address is already in use" if "in use" in str(exc) else str(exc).split(" at ")[0]
        print(f"goanav router: cannot listen on {args.listen}: {why}", file=sys.stderr)
        return 2
    with session:
        print(f"router listening on {args.listen}", flush=True)
        while not stop.wait(0.5):
            pass
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "up", help="run the router and every service (the whole system)",
        description="Start a Zenoh router and every process of the graph file (default "
        "deploy/graph.yaml) as its own process, prefix their log lines with their name, show "
        "a live status line, and stop them all on Ctrl-C or SIGTERM. With --exit-on-done it "
        "stops when the episode ends and prints one JSON line with the outcome and metrics "
        "(outcome, path_length, arrival_time, straight_distance, min_clearance, steps, "
        "plan_ms_p50, plan_ms_p99; lengths in the scenario's unit, times in simulation s). "
        "A picture of the run is written at the end. Across machines: --host NAME on each "
        "machine starts that host's share of deploy/distributed/hosts.yaml (docs/distributed.md).")
    p.add_argument("--scenario", required=True, metavar="FILE", help="scenario file (YAML)")
    p.add_argument("--seed", type=int, help="run seed (default: the scenario's)")
    p.add_argument("--lockstep", action="store_true",
                   help="lockstep clock: deterministic for a scenario and seed, as fast as the "
                        "pipeline unless --pace")
    p.add_argument("--pace", type=float, metavar="FACTOR",
                   help="lockstep paced to the wall clock: at most FACTOR simulation s per "
                        "wall s (1: live-looking; 0: as fast as the pipeline); implies "
                        "--lockstep, same result whatever the pace")
    p.add_argument("--run", metavar="ID",
                   help="run id given to every service (default: a fresh one; with --host "
                        "give the same on every host, or none: the services bind to the world's)")
    p.add_argument("--headless", action="store_true",
                   help="accepted for scripts and servers; goanav up never opens a window (its "
                        "views: the status line, the picture at the end, goanav snapshot)")
    p.add_argument("--exit-on-done", action="store_true",
                   help="stop when the episode ends: print its summary line (outcome, time, "
                        "path, closest approach, with units), write the full line as JSON and "
                        "a picture to out/")
    p.add_argument("--json", action="store_true",
                   help="print the full episode line as one JSON object (for scripts) instead "
                        "of the summary")
    p.add_argument("--graph", metavar="FILE", help="process graph (default deploy/graph.yaml)")
    p.add_argument("--router", metavar="ENDPOINT",
                   help=f"router endpoint to listen on and connect to; refused when taken "
                        f"(default: the graph's, {DEFAULT_ROUTER}, when free, else a free "
                        f"loopback port; with --host from the hosts file: "
                        f"tcp/<router host's address>:<port>)")
    p.add_argument("--hosts", metavar="FILE",
                   help="distributed profile: which host runs the router and which processes "
                        "(default deploy/distributed/hosts.yaml when --host is given)")
    p.add_argument("--host", metavar="NAME",
                   help="start only this host's share of the distributed profile: its "
                        "processes, and the router if it runs here; the others connect to "
                        "the router's address (connect timeout and retry from the profile)")
    p.add_argument("--dry-run", action="store_true",
                   help="print the command lines that would be started here and exit")
    p.add_argument("--picture", metavar="FILE.png",
                   help="where to write the picture of the run (default out/run-SCENARIO-seedN.png; 'none' for no picture)")
    p.add_argument("--wall-timeout", type=float, metavar="S", help="give up after S wall seconds")
    p.add_argument("--set", action="append", default=[], metavar="PROCESS:KEY=VALUE",
                   help="override one setting of one process, e.g. --set planner:swarm_size=50")
    p.add_argument("--view", action="store_true",
                   help="also start the Foxglove live view on ws://127.0.0.1:8765 (--set view:port=N; docs/view.md)")
    p.add_argument("--record", metavar="FILE.mcap",
                   help="also record every topic to FILE.mcap (docs/recording.md)")
    p.set_defaults(func=_up)

    r = sub.add_parser("router", help="run a Zenoh router (loopback by default)",
                       description="A Zenoh router in a plain Python process, multicast "
                       "scouting and gossip off. Stops on SIGINT / SIGTERM.")
    r.add_argument("--listen", default=DEFAULT_ROUTER, help=f"endpoint (default {DEFAULT_ROUTER})")
    r.set_defaults(func=_router)
