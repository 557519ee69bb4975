"""goanav bench end to end on the tiny scenario: every file written, lines reproducible
across job counts and alone with --only, bad arguments refused."""
from __future__ import annotations

import csv
import json
import textwrap

import pytest

from services.cli import main as goanav
from services.compose import RESULT_KEYS, run_episode
from services.evaluation import metrics as M
from services.evaluation.runner import (LINE_KEYS, make_jobs, run_job, run_jobs,
                                        strip_timings)

from .conftest import FAST


@pytest.fixture(scope="module")
def bench_out(tmp_path_factory, tiny):
    out = tmp_path_factory.mktemp("bench")
    argv = ["bench", "--scenario", tiny, "--planner", "goa", "--runs", "2", "--seed", "5",
            "--jobs", "2", "--out", str(out), "--no-progress"]
    for s in FAST:
        argv += ["--set", s]
    rc = goanav(argv)
    return rc, out


def _lines(out):
    return [json.loads(x) for x in (out / "episodes.jsonl").read_text().splitlines()]


def test_bench_writes_every_file(bench_out):
    rc, out = bench_out
    assert rc == 0
    rows = _lines(out)
    assert [(r["scenario"], r["planner"], r["seed"]) for r in rows] == [("tiny", "goa", 5), ("tiny", "goa", 6)]
    for r in rows:
        assert list(r)[:len(LINE_KEYS)] == list(LINE_KEYS)
        assert r["outcome"] in ("success", "collision", "timeout", "blocked")
        assert r["shortest_path"] is not None and r["shortest_path"] > r["straight_distance"]
        assert r["ratio_straight"] == pytest.approx(r["path_length"] / r["straight_distance"])
        assert r["ratio_shortest"] == pytest.approx(r["path_length"] / r["shortest_path"])
    with (out / "summary.csv").open() as f:
        summ = list(csv.DictReader(f))
    assert len(summ) == 1 and summ[0]["runs"] == "2" and summ[0]["planner"] == "goa"
    assert float(summ[0]["straight_distance"]) == pytest.approx(22.0)
    report = (out / "report.md").read_text()
    assert "## tiny" in report and "no paper numbers" in report
    assert "goanav bench --scenario" in report
    try:
        import services.evaluation.figures  # noqa: F401
    except ImportError:
        assert "figures is not available" in report
    else:
        assert (out / "figures" / "comparison-tiny.png").stat().st_size > 0
        assert (out / "figures" / "trajectory-tiny-goa.png").stat().st_size > 0
        assert "figures/trajectory-tiny-goa.png" in report


def test_same_seed_same_line_with_one_job_and_two(bench_out, tiny):
    _, out = bench_out
    rows = run_jobs(make_jobs([tiny], ["goa"], 2, 5, FAST), n_jobs=1, progress=False)
    assert [strip_timings(r) for r in rows] == [strip_timings(r) for r in _lines(out)]


def test_only_reproduces_a_line(bench_out, tiny, capsys):
    _, out = bench_out
    want = _lines(out)[1]
    capsys.readouterr()
    argv = ["bench", "--scenario", tiny, "--only", "tiny:goa:6"]
    for s in FAST:
        argv += ["--set", s]
    assert goanav(argv) == 0
    got = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert strip_timings(got) == strip_timings(want)


def test_line_metrics_agree_with_the_trajectory(tiny):
    from services.evaluation.runner import parse_sets

    ep = run_episode(tiny, seed=5, overrides=parse_sets(FAST), keep_truth=True)
    line = run_job(make_jobs([tiny], ["goa"], 1, 5, FAST)[0])
    assert {k: line[k] for k in RESULT_KEYS if not k.startswith("plan_ms")} == \
        {k: ep.result[k] for k in RESULT_KEYS if not k.startswith("plan_ms")}
    assert M.path_length(ep.trajectory) == pytest.approx(line["path_length"], abs=1e-9)
    assert M.smoothness(ep.trajectory) == pytest.approx(line["smoothness"], abs=1e-9)
    # point samples at the steps are never closer than the world's swept clearance
    sc_c = M.clearance_series(ep.truths)
    assert sc_c.min() >= line["min_clearance"] - 1e-9
    sd = line["safety_distance"]
    assert M.unsafe_time(sc_c, 0.1, sd) <= line["unsafe_time"] + 1e-9


@pytest.mark.parametrize("argv, needle", [
    (["--scenario", "nope.yaml", "--out", "X"], "no such file"),
    (["--scenario", "TINY", "--planner", "no-such-planner", "--out", "X"], "unknown planner"),
    (["--scenario", "TINY", "--runs", "0", "--out", "X"], "--runs 0"),
    (["--scenario", "TINY", "--jobs", "0", "--out", "X"], "--jobs 0"),
    (["--scenario", "TINY"], "--out DIR is required"),
    (["--out", "X"], "at least one scenario"),
    (["--only", "tiny:goa"], "SCENARIO:PLANNER:SEED"),
    (["--only", "tiny:goa:x"], "SEED must be an integer"),
    (["--only", "no-such-scenario:goa:1"], "no scenario named"),
    (["--scenario", "TINY", "--gif", "a.gif", "--out", "X"], "--gif needs --only"),
    (["--scenario", "TINY", "--set", "swarm_size=3", "--out", "X"], "SERVICE:KEY=VALUE"),
])
def test_bad_arguments_give_a_clear_error(argv, needle, tiny, tmp_path, capsys):
    argv = [tiny if a == "TINY" else str(tmp_path / a) if a == "X" else a for a in argv]
    assert goanav(["bench", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("goanav bench: ") and needle in err
    assert not (tmp_path / "X").exists()


def test_bad_scenario_file_names_the_problem(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\ndt: -1\n")
    assert goanav(["bench", "--scenario", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "bad.yaml" in capsys.readouterr().err


def test_only_with_gif_writes_the_animation_and_the_same_line(bench_out, tiny, tmp_path, capsys,
                                                             monkeypatch):
    figures = pytest.importorskip("services.evaluation.figures")
    # the wiring is what is tested here (frames are tests/evaluation/test_figures.py's)
    monkeypatch.setattr(figures, "GIF_MAX_FRAMES", 4)
    monkeypatch.setattr(figures, "GIF_HOLD_S", 0.0)
    _, out = bench_out
    gif = tmp_path / "ep.gif"
    capsys.readouterr()
    argv = ["bench", "--scenario", tiny, "--only", "tiny:goa:5", "--gif", str(gif)]
    for s in FAST:
        argv += ["--set", s]
    assert goanav(argv) == 0
    got = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert strip_timings(got) == strip_timings(_lines(out)[0])
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")


def test_a_scenario_that_cannot_be_built_is_one_line_not_a_traceback(tmp_path, capsys):
    bad = tmp_path / "crowded.yaml"
    bad.write_text(textwrap.dedent("""\
        name: crowded
        units: cm
        bounds: {xmin: 0, xmax: 10, ymin: 0, ymax: 10}
        dt: 0.1
        time_limit: 5
        goal_tolerance: 0.5
        robot: {start: [1, 1], radius: 0.5, max_speed: 1}
        target: {at: [9, 9]}
        populations:
          - {name: s, count: 40, shapes: {circle: 1.0}, circle_radius: [1.0, 1.0], separation: 3.0}
        """))
    rows = run_jobs(make_jobs([str(bad)], ["goa"], 1, 1, FAST), n_jobs=1, progress=False)
    err = capsys.readouterr().err
    assert rows[0]["outcome"] == "error" and "placed only" in rows[0]["error"]
    assert "Traceback" not in err
    assert [x for x in err.splitlines() if "placed only" in x] == [
        next(x for x in err.splitlines() if x.startswith("goanav bench: crowded.yaml goa seed 1:"))]


def test_an_episode_that_raises_is_kept_as_an_error_line(tiny, monkeypatch, capsys):
    from services.planner import base

    class Broken(base.Planner):
        name = "broken"

        def __init__(self, settings):
            pass

        def plan(self, now, odom, target, obstacles):
            raise RuntimeError("planner exploded")

    base.load_plugins()
    monkeypatch.setitem(base.PLANNERS, "broken-test", Broken)
    jobs = make_jobs([tiny], ["broken-test", "goa"], 1, 5, FAST)
    rows = run_jobs(jobs, n_jobs=1, progress=False)
    assert [r["planner"] for r in rows] == ["broken-test", "goa"]
    assert rows[0]["outcome"] == "error" and "planner exploded" in rows[0]["error"]
    assert "Traceback" in capsys.readouterr().err       # a fault of the code: the trace
    assert rows[0]["scenario"] == "tiny" and rows[0]["seed"] == 5
    assert rows[1]["outcome"] != "error"
    s = {x["planner"]: x for x in M.summarise(rows)}
    assert s["broken-test"]["errors"] == 1 and s["broken-test"]["success_rate"] == 0.0
