"""Work added while a sweep runs (the figures of a finished scenario): groups complete once,
with their lines in job order (kept lines too), side tasks run on the sweep's own workers
or here, and the episodes' lines do not change."""
from __future__ import annotations

import json
import os

import pytest

from services.evaluation.runner import make_jobs, strip_timings
from services.evaluation.sweep import SideTasks, run_sweep

from .conftest import FAST


def _pid_and(x):
    return os.getpid(), x


def _fails(x):
    raise ValueError(f"no figure for {x}")


def _sweep(tiny, tmp_path, n_jobs, name, resume=False, jobs=None):
    jobs = jobs or make_jobs([tiny], ["goa", "apf"], 2, 5, FAST, perception="truth")
    side, groups, got = SideTasks(), [], []

    def on_group(key, lines):
        groups.append((key, [(r["planner"], r["seed"]) for r in lines]))
        side.add(_pid_and, key[1], done=got.append)     # as the figures do, per group

    rows = run_sweep(jobs, tmp_path / name, n_jobs, resume=resume,
                     group=lambda j: (j.scenario_file, j.planner), on_group=on_group, side=side)
    return rows, groups, [f.result() for f in got]


@pytest.mark.parametrize("n_jobs", [1, 2])
def test_each_group_once_in_job_order_and_its_side_task_run(tiny, tmp_path, n_jobs):
    rows, groups, results = _sweep(tiny, tmp_path, n_jobs, "e.jsonl")
    assert sorted(groups) == [((tiny, "apf"), [("apf", 5), ("apf", 6)]),
                              ((tiny, "goa"), [("goa", 5), ("goa", 6)])]
    assert sorted(x for _, x in results) == ["apf", "goa"]
    pids = {pid for pid, _ in results}
    assert (pids == {os.getpid()}) == (n_jobs == 1)      # on the pool: the sweep's workers
    assert [(r["planner"], r["seed"]) for r in rows] == [("goa", 5), ("goa", 6),
                                                          ("apf", 5), ("apf", 6)]
    assert all(r["outcome"] != "error" for r in rows)


def test_side_tasks_leave_the_lines_as_they_are(tiny, tmp_path):
    plain = run_sweep(make_jobs([tiny], ["goa", "apf"], 2, 5, FAST, perception="truth"),
                      tmp_path / "plain.jsonl", 2)
    rows, _, _ = _sweep(tiny, tmp_path, 2, "side.jsonl")
    assert [strip_timings(r) for r in rows] == [strip_timings(r) for r in plain]
    file_rows = [json.loads(x) for x in (tmp_path / "side.jsonl").read_text().splitlines()]
    assert [strip_timings(r) for r in file_rows] == [strip_timings(r) for r in plain]


def test_kept_groups_are_given_at_once_and_a_partial_one_when_complete(tiny, tmp_path):
    jobs = make_jobs([tiny], ["goa", "apf"], 2, 5, FAST, perception="truth")
    run_sweep(jobs[:3], tmp_path / "r.jsonl", 1)          # goa complete, straight half
    rows, groups, results = _sweep(tiny, tmp_path, 2, "r.jsonl", resume=True, jobs=jobs)
    assert groups == [((tiny, "goa"), [("goa", 5), ("goa", 6)]),
                      ((tiny, "apf"), [("apf", 5), ("apf", 6)])]
    assert sorted(x for _, x in results) == ["apf", "goa"]
    assert len(rows) == 4


def test_a_side_task_that_raises_is_handed_over_not_raised(tiny, tmp_path):
    side, got = SideTasks(), []
    jobs = make_jobs([tiny], ["apf"], 2, 5, FAST, perception="truth")
    run_sweep(jobs, tmp_path / "x.jsonl", 2, group=lambda j: j.planner,
              on_group=lambda k, lines: side.add(_fails, k, done=got.append), side=side)
    assert len(got) == 1 and isinstance(got[0].exception(), ValueError)
    here = SideTasks()
    here.add(_fails, "here", done=got.append)
    here.run_here()
    assert "no figure for here" in str(got[1].exception())


def test_no_more_workers_than_asked_nor_than_jobs(tiny, tmp_path, monkeypatch):
    from services.evaluation import sweep

    seen, real = [], sweep.ProcessPoolExecutor

    def spy(max_workers, **kw):
        seen.append(max_workers)
        return real(max_workers=max_workers, **kw)

    monkeypatch.setattr(sweep, "ProcessPoolExecutor", spy)
    jobs = make_jobs([tiny], ["goa"], 3, 5, FAST, perception="truth")
    run_sweep(jobs, tmp_path / "a.jsonl", 2)
    run_sweep(jobs[:2], tmp_path / "b.jsonl", 8)
    run_sweep(jobs[:2], tmp_path / "c.jsonl", 2, side=SideTasks())   # tasks may come
    assert seen == [2, 2, 2]
