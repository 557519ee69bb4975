"""--via-zenoh: one episode through the real services (goanav up --lockstep, separate
processes) gives the same line as the composed cores, except the plan_ms timings."""
from __future__ import annotations

import json

import pytest

from services.cli import main as goanav
from services.evaluation.runner import Job, run_job, run_job_zenoh, strip_timings

from .conftest import FAST

pytestmark = pytest.mark.zenoh


def test_one_episode_same_line_both_ways(tiny):
    job = Job(tiny, "goa", 3, FAST)
    local = run_job(job)
    zen = run_job_zenoh(job, wall_timeout_s=240)
    assert zen["steps"] > 10 and zen["outcome"] == local["outcome"]
    assert zen["plan_ms_p50"] is not None
    assert strip_timings(zen) == strip_timings(local), zen["transport"]


def test_bench_via_zenoh_writes_the_line(tiny, tmp_path, capsys):
    argv = ["bench", "--scenario", tiny, "--only", "tiny:goa:4", "--via-zenoh"]
    for s in FAST:
        argv += ["--set", s]
    assert goanav(argv) == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert line["transport"]["clock_mode"] == "lockstep"
    assert strip_timings(line) == strip_timings(run_job(Job(tiny, "goa", 4, FAST))), line["transport"]


def test_up_command_is_lockstep_and_user_sets_come_last(tiny):
    from services.evaluation.runner import up_command

    argv = up_command(Job(tiny, "pso", 2, ("planner:planner=ga",)), 7447)
    assert argv[argv.index("--seed") + 1] == "2" and "--lockstep" in argv
    sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
    assert sets[0] == "planner:planner=pso"
    assert sets[-1] == "planner:planner=ga"                  # the user's, after ours
    assert not any("lockstep_" in x for x in sets)           # no wall-clock waits to widen
