"""Sensing main() over Zenoh: truth in through a router, scans out, garbage survived."""
from __future__ import annotations

import math
import time

import pytest

from services.sensing.shell import Settings, main
from shared.scenario import SensorSpec
from shared.topics import EVENTS, SCAN, TRUTH
from shared.zconfig import client_settings
from tests.conftest import run_in_thread

from .test_core import circle, rect, truth

pytestmark = pytest.mark.zenoh

SCENE = [circle(10, 0, 2, i=0), rect(0, 12, 6, 2, i=1), circle(-5, 0, 1, i=2)]


def wait_for(bus, cond, seconds=10.0):
    bus.spin(duration=seconds, until=cond)
    return cond()


def test_sensing_over_zenoh(router_endpoint, zbus):
    settings = Settings(zenoh=client_settings(router_endpoint), seed=1, report_period_s=0.1,
                        sensor=SensorSpec(beams=360, fov_deg=360, range_min=0.5, range_max=25))
    rc = []
    thread, stop = run_in_thread(lambda stop: rc.append(main(settings, stop=stop)))
    try:
        world, rx = zbus("world"), zbus("tracker")
        scans, events = [], []
        rx.subscribe(SCAN, scans.append)
        rx.subscribe(EVENTS, events.append)
        truth_pub = world.publisher(TRUTH)
        # the service's subscription takes a moment to reach the router: publish until heard
        seq = 0
        deadline = time.monotonic() + 15
        while not scans and time.monotonic() < deadline:
            truth_pub.put(truth(seq=seq, robot=(0.0, 0.0), obstacles=SCENE))
            seq += 1
            rx.spin(duration=0.2, until=lambda: bool(scans))
        assert scans, "no scan received"
        s = scans[-1]
        assert s.ranges[180] == pytest.approx(8.0)     # +x: circle at 10, radius 2
        assert s.ranges[270] == pytest.approx(11.0)    # +y: box face at y = 11
        assert s.ranges[0] == pytest.approx(4.0)       # -x: circle at -5, radius 1
        assert math.isinf(s.ranges[90])                # -y: nothing

        # garbage on the truth key: counted, reported, and the service keeps scanning
        world.publisher(TRUTH).put_bytes(b"\x00not msgpack")
        assert wait_for(rx, lambda: any(e.source == "sensing" for e in events)), "no report"
        ev = [e for e in events if e.source == "sensing"][-1]
        assert ev.kind == "info" and sum(ev.data["malformed"].values()) == 1

        before = len(scans)
        moved = seq + 10
        truth_pub.put(truth(seq=moved, robot=(4.0, 0.0), obstacles=SCENE))
        assert wait_for(rx, lambda: any(x.seq == moved for x in scans[before:]))
        s = next(x for x in scans if x.seq == moved)
        assert (s.pose.x, s.pose.y) == (4.0, 0.0)
        assert s.ranges[180] == pytest.approx(4.0)     # the robot moved 4 towards the circle
        assert s.ranges[0] == pytest.approx(8.0)
    finally:
        stop.set()
        thread.join(timeout=10)
    assert not thread.is_alive() and rc == [0]
