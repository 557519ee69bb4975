"""`goanav run ros2` as its own process: it joins the ROS 2 graph (rmw_zenoh tokens),
answers goanav health, turns a robot's odometry into goanav's, and stops cleanly."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from shared import codec, ros_keys as rk
from shared.topics import ODOM
from shared.zconfig import build_config, client_settings

from ..conftest import ROOT
from . import cdr


def test_goanav_run_ros2_process(router_endpoint, tmp_path):
    import zenoh

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    err = (tmp_path / "ros2.err").open("w")
    p = subprocess.Popen([sys.executable, "-m", "services.cli", "run", "ros2", "--router",
                          router_endpoint, "--set", "domain_id=7", "--set", "node_name=nav"],
                         cwd=ROOT, env=env, stdout=err, stderr=err)
    got: list = []
    with zenoh.open(build_config(client_settings(router_endpoint))) as s:
        try:
            sub = s.declare_subscriber(ODOM.key(), lambda smp: got.append(smp.payload.to_bytes()))
            end, tokens = time.monotonic() + 20.0, []
            while len(tokens) < 7 and time.monotonic() < end and p.poll() is None:
                tokens = [str(r.ok.key_expr) for r in s.liveliness().get(rk.graph_every(7), timeout=1.0)
                          if r.ok is not None]
                time.sleep(0.1)
            assert len(tokens) == 7 and all("/nav" in t for t in tokens), tokens
            key = rk.topic_key(7, "/odom", rk.ODOMETRY, rk.type_hash(rk.ODOMETRY))
            end = time.monotonic() + 10.0
            while not got and time.monotonic() < end:
                s.put(key, cdr.odometry(5.0, 1.5, -2.0, 0.25, 0.1, 0.0))
                time.sleep(0.2)
            odom = codec.decode(ODOM, got[0])
            assert (odom.x, odom.y, odom.unit) == (1.5, -2.0, "m") and abs(odom.theta - 0.25) < 1e-12
            sub.undeclare()
        finally:
            p.send_signal(signal.SIGTERM)
            rc = p.wait(15)
            err.close()
    assert rc == 0, (tmp_path / "ros2.err").read_text()
