"""``goanav warm``: the episodes it runs exist and reach both planners' kernels."""
from __future__ import annotations

import subprocess
import sys

import pytest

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


@pytest.mark.slow
def test_warm_reaches_the_world_sensing_and_guard_kernels():
    """The warm episodes compile (or load) the world's, the laser's and the command
    guard's kernels with the argument types an episode uses; importing those modules
    loads no numba."""
    probe = ("import sys\nimport services.world.core, services.sensing.core, "
             "services.planner.guard, services.planner.obstacles\nprint('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.split() == ["False"], out.stderr
    warm.warm(quiet=True)
    from services.planner import guard_kernel, obstacles_kernel, setup_kernels
    from services.sensing import raycast_kernel
    from services.world import motion_kernel, swept_kernel

    for kernel in (guard_kernel.clearance_at,            # (clearance: compiled inside it)
                   obstacles_kernel.segment_points, obstacles_kernel.movers_from_table,
                   setup_kernels.from_table, setup_kernels.surface, setup_kernels.closing,
                   setup_kernels.prepared, setup_kernels.prepared_cycle,
                   raycast_kernel.nearest_box_hits, motion_kernel.positions, swept_kernel.swept):
        assert kernel.signatures, kernel


def test_an_empty_cache_is_told_from_a_filled_one(tmp_path, monkeypatch):
    """``goanav warm`` fills an empty cache with two processes at once, and reruns only
    the episodes on one that holds kernels' indexes already."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not warm._cache_warm()
    (tmp_path / "services" / "tracking").mkdir(parents=True)
    (tmp_path / "services" / "tracking" / "track_kernel.step-1.py311.nbi").write_bytes(b"")
    assert warm._cache_warm()
