"""``goanav warm``: the episodes it runs exist and reach both planners' kernels."""
from __future__ import annotations

import subprocess
import sys

from services import warm
from services.planner.base import PLANNERS, load_plugins


def test_warm_jobs_are_runnable_scenarios_and_planners():
    from shared.scenario import load_scenario

    load_plugins()
    planners = {p for _, p in warm.WARM_JOBS}
    assert {"goa", "goa-mpc"} <= planners
    units = set()
    for name, planner in warm.WARM_JOBS:
        sc = load_scenario(warm.SCENARIOS / name)
        units.add(sc.units)
        assert planner in PLANNERS
        assert sc.time_limit > warm.WARM_SECONDS
    assert {"cm", "m"} <= units   # both scales' settings reach the kernels


def test_warm_is_a_goanav_command():
    out = subprocess.run([sys.executable, "-m", "services.cli", "warm", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "numba" in out.stdout
