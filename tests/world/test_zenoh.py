"""The world service over a real Zenoh router (in this process, loopback)."""
from __future__ import annotations

import time

import pytest

from services.world.shell import Settings, main
from shared.messages import VelocityCommand
from shared.topics import CLOCK, CMD, EVENTS, ODOM, TRUTH
from shared.zconfig import client_settings

from ..conftest import SCENARIOS, run_in_thread


@pytest.mark.zenoh
def test_world_main_publishes_on_the_router_and_stops_cleanly(router_endpoint, zbus):
    settings = Settings(scenario=str(SCENARIOS / "static30.yaml"), clock_mode="lockstep",
                        zenoh=client_settings(router_endpoint), seed=2)
    result = []
    thread, stop = run_in_thread(lambda stop: result.append(main(settings, stop=stop)))
    try:
        planner = zbus("planner")
        got = {"clock": [], "truth": [], "odom": [], "events": []}
        planner.subscribe(CLOCK, got["clock"].append)
        planner.subscribe(TRUTH, got["truth"].append)
        planner.subscribe(ODOM, got["odom"].append)
        planner.subscribe(EVENTS, got["events"].append)
        # step 0 is re-published every 0.5 s until a command comes: start order is free
        planner.spin(duration=10.0, until=lambda: all(got[k] for k in ("clock", "truth", "odom")))
        assert got["clock"] and got["truth"] and got["odom"], "nothing from the world"
        assert got["clock"][0].mode == "lockstep" and got["odom"][0].seq == 0
        assert len(got["truth"][0].obstacles) == 30
        planner.publish(CMD, VelocityCommand(stamp=0.0, seq=0, vx=3.0, vy=4.0))
        planner.spin(duration=10.0, until=lambda: any(o.seq == 1 for o in got["odom"]))
        od = [o for o in got["odom"] if o.seq == 1]
        assert od and od[0].x == pytest.approx(10.3) and od[0].y == pytest.approx(8.4)
    finally:
        stop.set()
        thread.join(timeout=15)
    assert not thread.is_alive(), "world main did not stop"
    assert result == [0]
