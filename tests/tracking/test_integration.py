"""World + sensing + tracking over Zenoh (a router in this process, loopback), lockstep.

The test plays the planner: on obstacles(seq=k) it compares them with truth(seq=k) and
sends cmd(seq=k) (the robot holds still), so the world steps on.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.sensing.shell import Settings as SensingSettings, main as sensing_main
from services.tracking.shell import Settings as TrackingSettings, main as tracking_main
from services.world.shell import Settings as WorldSettings, main as world_main
from shared.messages import VelocityCommand
from shared.topics import CMD, OBSTACLES, RINGS, TRUTH
from shared.zconfig import client_settings

from ..conftest import SCENARIOS, run_in_thread

STEPS = 60


@pytest.mark.zenoh
def test_world_sensing_tracking_over_zenoh(router_endpoint, zbus):
    z = client_settings(router_endpoint)
    scenario = str(SCENARIOS / "dynamic45.yaml")  # all 45 move; the robot holds still
    services = [
        (world_main, WorldSettings(scenario=scenario, clock_mode="lockstep", zenoh=z, seed=1)),
        (sensing_main, SensingSettings(scenario=scenario, zenoh=z, seed=1,
                                       sensor={"noise_std": 0.01})),
        (tracking_main, TrackingSettings(zenoh=z)),
    ]
    runs = []
    try:
        for fn, st in services:
            rc: list[int] = []
            th, stop = run_in_thread(lambda stop, fn=fn, st=st, rc=rc: rc.append(fn(st, stop=stop)))
            runs.append((th, stop, rc))
        me = zbus("planner")
        truths: dict[int, object] = {}
        lists: dict[int, object] = {}
        rings = []
        me.subscribe(TRUTH, lambda m: truths.setdefault(m.seq, m))
        me.subscribe(OBSTACLES, lambda m: lists.setdefault(m.seq, m))
        me.subscribe(RINGS, rings.append)
        sent = set()

        def drive() -> bool:
            for k in sorted(lists):
                if k not in sent:
                    me.publish(CMD, VelocityCommand(stamp=lists[k].stamp, seq=k, vx=0.0, vy=0.0))
                    sent.add(k)
            return len(sent) >= STEPS

        me.spin(duration=60.0, until=drive)
    finally:
        for th, stop, _ in runs:
            stop.set()
        for th, _, _ in runs:
            th.join(timeout=15)
    assert all(not th.is_alive() for th, _, _ in runs), "a service did not stop"
    assert [rc for _, _, rc in runs] == [[0], [0], [0]]
    assert len(sent) >= STEPS, f"only {len(sent)} steps went round"
    assert set(range(STEPS)) <= set(lists), "an obstacle list per step"
    assert rings and len(rings[-1].radii) == 4
    last = max(k for k in lists if k in truths)
    assert lists[last].sensor_pose.x == truths[last].robot.x and lists[last].range_max == 25.0
    # over the second half: confirmed tracks sit on true obstacles, moving ones mostly
    # classified moving (all 45 move in this scenario)
    on, right, total = 0, 0, 0
    for k in range(STEPS // 2, STEPS):
        ol, truth = lists[k], truths[k]
        assert ol.seq == truth.seq == k and ol.stamp == truth.stamp
        tp = np.array([[o.x, o.y] for o in truth.obstacles])
        rad = np.array([o.radius or 0.5 * math.hypot(o.width, o.height) for o in truth.obstacles])
        for o in ol.obstacles:
            d = np.hypot(*(tp - [o.x, o.y]).T) - rad
            i = int(np.argmin(d))
            total += 1
            on += d[i] < 2.0
            right += d[i] < 2.0 and (o.motion == "moving") == truth.obstacles[i].moving
    assert total >= 2 * (STEPS // 2), "about two tracks in view or more"
    assert on >= 0.8 * total and right >= 0.7 * total, (on, right, total)
