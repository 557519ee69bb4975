"""Sweeps: deep --set merge, lines written as episodes finish, --resume, true perception."""
from __future__ import annotations

import json

import pytest

from services.cli import main as goanav
from services.evaluation.runner import (Job, job_key, line_key, make_jobs, parse_sets, run_job,
                                        strip_timings)
from services.evaluation.sweep import read_done, run_sweep

from .conftest import FAST


def test_set_items_merge_deeply_and_the_later_wins():
    got = parse_sets(["planner:options.a=1", "planner:options.b=2", "planner:swarm_size=20",
                      "planner:options.a=3", "tracking:preset=m"])
    assert got == {"planner": {"options": {"a": 3, "b": 2}, "swarm_size": 20},
                   "tracking": {"preset": "m"}}


def _file_lines(path):
    return [json.loads(x) for x in path.read_text().splitlines() if x.strip()]


def test_each_line_is_in_the_file_when_its_episode_ends_and_resume_runs_the_rest(tiny, tmp_path):
    jobs = make_jobs([tiny], ["goa"], 3, 5, FAST, perception="truth")   # truth: quick episodes
    path = tmp_path / "episodes.jsonl"
    seen: list[int] = []

    def stop_after_two(i, line):
        assert len(_file_lines(path)) == len(seen) + 1     # already written and flushed
        seen.append(i)
        if len(seen) == 2:
            raise KeyboardInterrupt                        # the user stops the sweep

    with pytest.raises(KeyboardInterrupt):
        run_sweep(jobs, path, n_jobs=1, on_line=stop_after_two)
    kept = _file_lines(path)
    assert [r["seed"] for r in kept] == [5, 6]
    with path.open("a") as f:
        f.write('{"scenario": "tiny", "planner": "goa", "se')   # a line cut short by the stop
    ran: list[int] = []
    rows = run_sweep(jobs, path, n_jobs=1, resume=True, on_line=lambda i, _: ran.append(i))
    assert ran == [2]                                      # only the missing episode
    assert [r["seed"] for r in _file_lines(path)] == [5, 6, 7]
    assert [line_key(r) for r in rows] == [job_key(j) for j in jobs]
    assert strip_timings(rows[2]) == strip_timings(run_job(jobs[2]))


def test_resume_keys_on_sets_and_perception_and_reruns_errors(tiny, tmp_path):
    path = tmp_path / "episodes.jsonl"
    base = Job(tiny, "goa", 5, FAST, "truth")
    other_sets = Job(tiny, "goa", 5, FAST + ("planner:iterations=3",), "truth")
    tracked = Job(tiny, "goa", 5, FAST)
    run_sweep([base], path, n_jobs=1)
    lines = _file_lines(path)
    lines.append({**lines[0], "seed": 6, "outcome": "error"})      # failed before: run again
    path.write_text("".join(json.dumps(x) + "\n" for x in lines))
    assert [line_key(r) for r in read_done(path)] == [job_key(base)]
    ran: list[int] = []
    run_sweep([base, other_sets, tracked, Job(tiny, "goa", 6, FAST, "truth")], path, n_jobs=1,
              resume=True, on_line=lambda i, _: ran.append(i))
    assert ran == [1, 2, 3]
    rows = _file_lines(path)
    assert [r["perception"] for r in rows] == ["truth", "truth", "tracked", "truth"]
    assert rows[1]["sets"] == list(FAST) + ["planner:iterations=3"]
    assert rows[3]["outcome"] != "error"


def test_bench_cli_resume_and_truth_say_so(tiny, tmp_path, capsys):
    out = tmp_path / "b"
    argv = ["bench", "--scenario", tiny, "--runs", "1", "--seed", "5", "--jobs", "1",
            "--out", str(out), "--no-progress", "--no-figures", "--perception", "truth"]
    for s in FAST:
        argv += ["--set", s]
    assert goanav(argv) == 0
    assert _file_lines(out / "episodes.jsonl")[0]["perception"] == "truth"
    assert "Perception: TRUTH" in (out / "report.md").read_text()
    assert goanav(argv + ["--resume"]) == 0
    assert "1 episode(s) already in" in capsys.readouterr().err
    assert goanav(argv + ["--via-zenoh"]) == 2
    assert "--perception truth runs in process only" in capsys.readouterr().err
