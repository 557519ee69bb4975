"""Sense-to-act latency over Zenoh: a scan published -> the command for that step
received, through the tracking and planning services running as separate processes
(`goanav run tracking`, `goanav run planner`) behind a router in the bench process.

The bench plays the world in lockstep: for step k it publishes clock(k), target, odom(k),
then scan(k) (360 beams, a few obstacles ahead of the robot so that the planner runs GOA),
and waits for cmd(k). Latency = cmd(k) received - scan(k) published (time.perf_counter,
one process). Steps are strictly sequential (no queueing).
"""
from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from shared import messages as m
from shared.bus import ZenohBus
from shared.topics import CLOCK, CMD, ODOM, SCAN, TARGET
from shared.zconfig import build_config, client_settings, router_settings

from .stats import summary

ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _scan(k: int, x: float, y: float, obstacles: list[tuple[float, float, float]]) -> m.LaserScan:
    from services.sensing.core import beam_layout, cast_rays

    lay = beam_layout(360, 360.0)
    c = np.array([[ox, oy] for ox, oy, _ in obstacles], float)
    r = np.array([rr for _, _, rr in obstacles], float)
    ranges = cast_rays(np.array([x, y]), lay.angles(), (c, r), None, 25.0)
    return m.LaserScan(stamp=k * 0.1, seq=k, angle_min=lay.angle_min, angle_max=lay.angle_max,
                       angle_increment=lay.angle_increment, range_min=0.5, range_max=25.0,
                       ranges=[float(v) for v in ranges], pose=m.Pose2D(x=x, y=y))


def run(quick: bool = False) -> dict:
    import zenoh

    n = 100 if quick else 400
    ep = f"tcp/127.0.0.1:{_free_port()}"
    procs = []
    with zenoh.open(build_config(router_settings(ep))):
        try:
            for svc in ("tracking", "planner"):
                procs.append(subprocess.Popen(
                    [sys.executable, "-m", "services.cli", "run", svc, "--router", ep,
                     "--set", "log_level=WARNING"],
                    cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL))
            with ZenohBus(build_config(client_settings(ep)), name="bench-world") as bus:
                got: dict[int, float] = {}
                bus.subscribe(CMD, lambda c: got.setdefault(c.seq, time.perf_counter()), depth=1000)
                obstacles = [(30.0, 31.0, 3.0), (36.0, 28.0, 2.0), (24.0, 38.0, 2.5)]
                target = m.Target(stamp=0.0, seq=0, x=90.0, y=90.0, tolerance=2.0)
                lat = []
                x, y = 10.0, 10.0
                # warm-up: until the services answer step 0
                deadline = time.monotonic() + 30
                k = 0
                while 0 not in got and time.monotonic() < deadline:
                    _step(bus, 0, x, y, target, obstacles)
                    bus.spin(duration=0.3, until=lambda: 0 in got)
                if 0 not in got:
                    return {"error": "no command from the services within 30 s"}
                for k in range(1, n + 1):
                    sent = _step(bus, k, x, y, target, obstacles)
                    end = time.monotonic() + 5
                    bus.spin(until=lambda: k in got or time.monotonic() > end, poll=0.0005)
                    if k in got:
                        lat.append(got[k] - sent)
                    x, y = x + 0.05, y + 0.05
        finally:
            for p in procs:
                p.terminate()
            for p in procs:
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
    return {"scan_to_cmd_ms": summary(np.array(lat), "ms"), "steps_answered": len(lat),
            "steps_sent": n}


def _step(bus, k, x, y, target, obstacles) -> float:
    bus.publish(CLOCK, m.Clock(stamp=k * 0.1, seq=k, dt=0.1, mode="lockstep"))
    bus.publish(TARGET, target.model_copy(update={"stamp": k * 0.1, "seq": k}))
    bus.publish(ODOM, m.Odometry(stamp=k * 0.1, seq=k, x=x, y=y, radius=1.5, max_speed=5.0,
                                 dt=0.1, geofence=m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)))
    scan = _scan(k, x, y, obstacles)
    t = time.perf_counter()
    bus.publish(SCAN, scan)
    return t


if __name__ == "__main__":
    print(run(quick="--quick" in sys.argv))
