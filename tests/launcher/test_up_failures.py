"""`goanav up` stops, with one clear line, when a service fails by itself: a lockstep
step would otherwise wait for it (there is no wall-clock deadline)."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.conftest import ROOT, SCENARIOS, free_port

pytestmark = [pytest.mark.zenoh, pytest.mark.slow]   # about 10 s idle: five processes start


def test_a_service_that_fails_at_start_stops_the_lockstep_run(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "services.cli", "up", "--scenario", str(SCENARIOS / "static30.yaml"),
         "--router", f"tcp/127.0.0.1:{free_port()}", "--lockstep", "--headless",
         "--exit-on-done", "--json", "--picture", "none", "--wall-timeout", "240",
         "--set", "planner:planner=no-such-planner"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
        env={**os.environ, "GOANAV_RUN_DIR": str(tmp_path)})
    assert p.returncode == 1, p.stderr[-2000:]
    assert "goanav up: planner exited with code 2; stopping" in p.stderr
    assert "no outcome within" not in p.stderr and p.stdout == ""
    assert "Traceback" not in p.stderr
    assert not list(tmp_path.glob("*.json"))                   # the run file is removed
