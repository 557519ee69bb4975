"""One-way latency of a laser scan (360 ranges) from one process to another through a
Zenoh router, over the goanav Bus (``ZenohBus``), loopback TCP.

Set-up: a router session in the bench process on a free loopback port; a publisher
client in the bench process; an echo client in a subprocess (``python -m
tests.bench.bench_zenoh --echo ...``). Each ping is sent after the previous echo came
back (no queueing). Two measures of one-way latency:

* ``one_way_us``: receive time in the subprocess minus the send time stamped into the
  message (``time.monotonic_ns``: CLOCK_MONOTONIC is shared by the processes of a machine);
* ``rtt_half_us``: round trip measured in the bench process, halved.

Modes: ``raw``: bytes of the size of an encoded scan, no codec; ``msgpack``: a
``LaserScan`` built (pydantic) and encoded on the sending side, decoded and validated on
the receiving side (and the same again for the echo), as the services do.
The subprocess ends by itself after its message count or its time limit.
"""
from __future__ import annotations

import argparse
import json
import math
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from shared import codec, messages as m
from shared.bus import ZenohBus
from shared.topics import SCAN
from shared.zconfig import build_config, client_settings, router_settings

ROOT = Path(__file__).resolve().parents[2]
PING, PONG = "benchping", "benchpong"   # robot ids: keys come from shared.topics
HEADER = struct.Struct("<qq")           # raw payload: seq, send time (monotonic ns)
BEAMS = 360


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_scan(seq: int, stamp_s: float, ranges: list[float]) -> m.LaserScan:
    inc = 2 * math.pi / BEAMS
    return m.LaserScan(stamp=stamp_s, seq=seq, angle_min=-math.pi,
                       angle_max=-math.pi + (BEAMS - 1) * inc, angle_increment=inc,
                       range_min=0.5, range_max=25.0, ranges=ranges,
                       pose=m.Pose2D(x=50.0, y=50.0, theta=0.0))


def sample_ranges() -> list[float]:
    rng = np.random.default_rng(0)
    r = rng.uniform(1.0, 25.0, BEAMS)
    r[rng.random(BEAMS) < 0.3] = np.inf
    return r.tolist()


# --------------------------------------------------------------------------- echo side
def echo_main(argv: list[str] | None = None) -> int:
    """The subprocess: echo every ping back, record one-way latencies, print them as JSON."""
    p = argparse.ArgumentParser(description="bench_zenoh echo (started by the benchmark)")
    p.add_argument("--echo", action="store_true", help="run as the echo subprocess")
    p.add_argument("--router", required=True, help="router endpoint, tcp/127.0.0.1:PORT")
    p.add_argument("--mode", choices=("raw", "msgpack"), required=True)
    p.add_argument("--count", type=int, required=True, help="exit after echoing seq count-1")
    p.add_argument("--timeout", type=float, default=60.0, help="exit after this many s anyway")
    a = p.parse_args(argv)
    deadline = time.monotonic() + a.timeout
    one_way: dict[int, int] = {}
    done = []
    with ZenohBus(build_config(client_settings(a.router, connect_timeout_ms=10_000)),
                  robot=PONG, name="bench-echo") as bus:
        pub = bus.publisher(SCAN)

        def on_raw(payload: bytes) -> None:
            t1 = time.monotonic_ns()
            seq, t0 = HEADER.unpack_from(payload)
            pub.put_bytes(payload)
            if seq >= 0:
                one_way[seq] = t1 - t0
            if seq == a.count - 1:
                done.append(True)

        def on_scan(msg: m.LaserScan) -> None:
            t1 = time.monotonic_ns()
            pub.put(msg)
            if msg.seq >= 0:
                one_way[msg.seq] = t1 - round(msg.stamp * 1e9)
            if msg.seq == a.count - 1:
                done.append(True)

        bus.subscribe(SCAN, on_raw if a.mode == "raw" else on_scan, robot=PING,
                      raw=a.mode == "raw")
        bus.spin(until=lambda: bool(done) or time.monotonic() > deadline, poll=0.1)
        stats = bus.stats.as_dict()
    print(json.dumps({"one_way_ns": one_way, "finished": bool(done), "bus": stats}))
    return 0


# --------------------------------------------------------------------------- bench side
def measure(endpoint: str, mode: str, n: int, warmup: int) -> dict:
    total = n + warmup
    ranges = sample_ranges()
    size = len(codec.encode(make_scan(0, 0.0, ranges)))
    filler = bytes(size - HEADER.size)
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.bench.bench_zenoh", "--echo", "--router", endpoint,
         "--mode", mode, "--count", str(total), "--timeout", str(30 + total * 0.05)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    rtt = np.full(total, np.nan)
    lost = 0
    try:
        with ZenohBus(build_config(client_settings(endpoint)), robot=PING, name="bench") as bus:
            pub = bus.publisher(SCAN)
            got: dict[int, int] = {}

            def on_raw(payload: bytes) -> None:
                got[HEADER.unpack_from(payload)[0]] = time.monotonic_ns()

            def on_scan(msg: m.LaserScan) -> None:
                got[msg.seq] = time.monotonic_ns()

            bus.subscribe(SCAN, on_raw if mode == "raw" else on_scan, robot=PONG,
                          raw=mode == "raw")

            def send(seq: int) -> int:
                t0 = time.monotonic_ns()
                if mode == "raw":
                    pub.put_bytes(HEADER.pack(seq, t0) + filler)
                else:
                    pub.put(make_scan(seq, t0 * 1e-9, ranges))
                return t0

            # hello pings (seq -1) until the echo is up and its subscription is routed
            until = time.monotonic() + 30
            while -1 not in got:
                if time.monotonic() > until or proc.poll() is not None:
                    raise RuntimeError(f"echo subprocess not answering: {proc.poll()=}")
                send(-1)
                bus.spin(duration=0.1, until=lambda: -1 in got)
            for seq in range(total):
                t0 = send(seq)
                bus.spin(duration=2.0, until=lambda: seq in got)
                if seq in got:
                    rtt[seq] = got[seq] - t0
                else:
                    lost += 1
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"echo subprocess exited {proc.returncode}: {err.strip()[-2000:]}")
    echo = json.loads(out.strip().splitlines()[-1])
    ow = np.array([v for k, v in echo["one_way_ns"].items() if int(k) >= warmup], float)
    half = rtt[warmup:] / 2
    from .stats import summary

    return {"payload_bytes": size, "lost": lost,
            "one_way_us": summary(ow * 1e-9, "us"),
            "rtt_half_us": summary(half[np.isfinite(half)] * 1e-9, "us")}


# --------------------------------------------------------------------------- codec alone
def sample_obstacles(tracks: int = 30, points: int = 300) -> m.ObstacleList:
    """An obstacle list of a busy scene: ``tracks`` tracks, ``points`` static returns."""
    rng = np.random.default_rng(1)
    obs = [m.TrackedObstacle(id=i, x=float(x), y=float(y), vx=0.3, vy=-0.1,
                             pos_cov=[0.01, 0.0, 0.0, 0.01], vel_cov=[0.1, 0.0, 0.0, 0.1],
                             radius=0.3, motion="moving", age=5, hits=5)
           for i, (x, y) in enumerate(rng.uniform(0, 20, (tracks, 2)))]
    pts = rng.uniform(0, 20, (points, 2))
    return m.ObstacleList(stamp=1.0, seq=10, sensor_pose=m.Pose2D(x=1.0, y=2.0),
                          range_max=25.0, fov=[-math.pi, math.pi], obstacles=obs,
                          static_points=pts.tolist(), static_sigma=0.02,
                          static_segments=np.hstack([pts[:-1], pts[1:]]).tolist())


def codec_costs(n: int) -> dict:
    """In one process: ``codec.encode``, the earlier encoding (msgpack of ``model_dump``:
    the same bytes) and ``codec.decode`` (msgpack + validation) per message, us."""
    import msgpack

    from shared.topics import CMD, OBSTACLES

    from .stats import summary, time_calls

    wide = np.random.default_rng(2).uniform(1.0, 25.0, 720).tolist()
    inc = 2 * math.pi / 720
    scan720 = m.LaserScan(stamp=1.0, seq=1, angle_min=-math.pi, angle_max=-math.pi + 719 * inc,
                          angle_increment=inc, range_min=0.5, range_max=25.0, ranges=wide,
                          pose=m.Pose2D(x=1.0, y=2.0))
    samples = {"scan_360": (SCAN, make_scan(1, 1.0, sample_ranges())), "scan_720": (SCAN, scan720),
               "obstacles_30_tracks_300_points": (OBSTACLES, sample_obstacles()),
               "cmd": (CMD, m.VelocityCommand(stamp=1.0, seq=1, vx=1.0, vy=0.5, planner="goa"))}
    out = {}
    for name, (topic, msg) in samples.items():
        payload = codec.encode(msg)
        out[name] = {
            "bytes": len(payload),
            "encode_us": summary(time_calls(lambda: codec.encode(msg), n), "us"),
            "encode_via_model_dump_us": summary(time_calls(lambda: msgpack.packb(
                msg.model_dump(mode="python"), use_bin_type=True), n), "us"),
            "decode_validate_us": summary(time_calls(lambda: codec.decode(topic, payload), n), "us")}
    return out


def run(quick: bool) -> dict:
    n, warmup = (300, 50) if quick else (3000, 200)
    import zenoh

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(build_config(router_settings(endpoint)))
    try:
        raw = measure(endpoint, "raw", n, warmup)
        coded = measure(endpoint, "msgpack", n, warmup)
    finally:
        router.close()
    return {"raw": raw, "msgpack": coded, "codec": codec_costs(n),
            "codec_cost_us": {"value": coded["one_way_us"]["p50"] - raw["one_way_us"]["p50"],
                              "unit": "us"}}


if __name__ == "__main__":
    sys.exit(echo_main())
