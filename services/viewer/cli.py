"""``goanav snapshot``: a picture of the running system (world, robot, target, scan)."""
from __future__ import annotations

import argparse
import sys
import time

from shared.bus import ZenohBus
from shared.run import RunGate
from shared.topics import OBSTACLES, PLAN_DEBUG, SCAN, TRUTH
from shared.zconfig import build_config, client_settings


def snapshot(router: str, out: str, robot: str = "r1", timeout_s: float = 5.0,
             run: str = "", scenario: str = "") -> int:
    """A picture of run ``run`` (default: the first run seen) on ``router``."""
    latest: dict[str, object] = {}
    gate = RunGate(run)
    with ZenohBus(build_config(client_settings(router)), robot=robot, name="snapshot") as bus:
        for topic in (TRUTH, SCAN, OBSTACLES, PLAN_DEBUG):
            bus.subscribe(topic, gate.guard(lambda msg, n=topic.name: latest.__setitem__(n, msg)),
                          depth=1)
        deadline = time.monotonic() + timeout_s
        # wait for the world, then a little more for a scan from the same time
        bus.spin(until=lambda: "truth" in latest and "scan" in latest or time.monotonic() > deadline)
        bus.spin(duration=0.2)
    if "truth" not in latest:
        print(f"goanav snapshot: no world state on {TRUTH.key()} within {timeout_s:g} s "
              f"(is the system running and the router at {router}?)", file=sys.stderr)
        return 1
    from .draw import save_picture

    truth = latest["truth"]
    seed = getattr(truth, "seed", None)
    head = ", ".join(x for x in (scenario, f"seed {seed}" if seed is not None else "") if x)
    path = save_picture(out, truth=truth, scan=latest.get("scan"), obstacles=latest.get("obstacles"),
                        debug=latest.get("plan_debug"),
                        title=(f"{head}: " if head else "") + f"t = {truth.stamp:.1f} s, step {truth.seq}")
    print(path)
    return 0


def _cmd(args: argparse.Namespace) -> int:
    router, run, scenario = args.router, "", ""
    if router is None:
        from pathlib import Path

        from services.launcher.runfile import discover_router

        router, info = discover_router("goanav snapshot", sys.stderr)
        run = info.run if info is not None else ""
        scenario = Path(info.scenario).stem if info is not None and info.scenario else ""
    return snapshot(router, args.out, args.robot, args.timeout, run, scenario)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("snapshot", help="write a picture of the running world",
                       description="Connect to the router, wait for the world state and the "
                       "newest scan, and write a PNG of the world, the robot, the target, the "
                       "scan, the tracked obstacles and the planner's swarm.")
    p.add_argument("--out", default="snapshot.png", help="PNG file to write (default snapshot.png)")
    p.add_argument("--router", help="router endpoint (default: the newest live run's, from "
                   "its run file, else tcp/127.0.0.1:7447)")
    p.add_argument("--robot", default="r1", help="robot id")
    p.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for data")
    p.set_defaults(func=_cmd)
