"""A scan publisher written without goanav (only zenoh and msgpack, in its own process)
is accepted by the real tracking service: the README's layout is enough."""
from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time

import pytest

from services import registry
from shared.bus import ZenohBus
from shared.topics import OBSTACLES
from shared.zconfig import build_config, client_settings

pytestmark = pytest.mark.zenoh

FOREIGN = textwrap.dedent('''
    import math, sys, time
    import msgpack, zenoh
    router = sys.argv[1]
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", '["%s"]' % router)
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    n = 360
    inc = 2 * math.pi / n
    # a circle of radius 2 centred 10 ahead of a sensor at the origin
    ranges = []
    for i in range(n):
        a = -math.pi + i * inc
        b = 10 * math.cos(a)
        disc = b * b - (100 - 4)
        ranges.append(b - math.sqrt(disc) if disc >= 0 and b > 0 else float("inf"))
    with zenoh.open(conf) as s:
        pub = s.declare_publisher("goanav/r1/scan", congestion_control=zenoh.CongestionControl.BLOCK)
        time.sleep(0.5)
        for k in range(1, 31):
            pub.put(msgpack.packb({
                "stamp": 0.1 * k, "seq": k, "frame_id": "laser",
                "angle_min": -math.pi, "angle_max": -math.pi + (n - 1) * inc,
                "angle_increment": inc, "range_min": 0.1, "range_max": 25.0,
                "ranges": ranges, "pose": {"x": 0.0, "y": 0.0, "theta": 0.0}}))
            time.sleep(0.05)
''')


def test_hand_built_scans_from_another_process_are_tracked(router_endpoint):
    stop = threading.Event()
    s = registry.load("tracking").Settings(zenoh=client_settings(router_endpoint).model_dump())
    t = threading.Thread(target=registry.load("tracking").main, args=(s,), kwargs={"stop": stop},
                         daemon=True)
    t.start()
    got = []
    try:
        with ZenohBus(build_config(client_settings(router_endpoint)), name="observer") as bus:
            bus.subscribe(OBSTACLES, got.append, depth=1000)
            time.sleep(0.5)
            p = subprocess.run([sys.executable, "-c", FOREIGN, router_endpoint], timeout=60,
                               capture_output=True, text=True)
            assert p.returncode == 0, p.stderr
            bus.spin(duration=5.0, until=lambda: any(o.seq == 30 for o in got))
    finally:
        stop.set()
        t.join(timeout=15)
    assert got, "the tracker published nothing for the foreign scans"
    last = max(got, key=lambda o: o.seq)
    assert last.seq == 30
    near = [o for o in last.obstacles if abs(o.x - 10.0) < 1.5 and abs(o.y) < 1.5]
    assert near, f"no track at the circle (10, 0): {last.obstacles}"
    assert near[0].motion == "static"
