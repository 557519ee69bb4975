"""--drive / --set scenario:KEY=VALUE: a scenario file rewritten when it is loaded (a
holonomic file run with a unicycle robot), and the report section beside the holonomic."""
from __future__ import annotations

import pytest

from services.cli import main as goanav
from services.evaluation.report import drive_of, drive_section
from services.evaluation.report import main as report_main
from services.evaluation.report import write_rows
from services.evaluation.runner import Job, job_scenario, run_job, with_overrides
from shared.scenario import load_scenario
from shared.settings import SettingsError

from .conftest import FAST

UNI = "scenario:robot.drive=unicycle"


def test_a_holonomic_file_loads_with_a_unicycle_robot(tiny):
    sc = load_scenario(tiny)
    assert sc.robot.drive == "holonomic"
    uni = with_overrides(sc, {"robot": {"drive": "unicycle", "start_heading_deg": 90}})
    assert uni.robot.drive == "unicycle" and uni.robot.start_heading_deg == 90
    assert uni.robot.start == sc.robot.start and uni.name == sc.name          # the rest kept
    assert uni.resolve(3).obstacles == sc.resolve(3).obstacles
    assert job_scenario(Job(tiny, "goa", 1, (UNI,))).robot.drive == "unicycle"
    assert job_scenario(Job(tiny, "goa", 1, ())).robot.drive == "holonomic"
    with pytest.raises(SettingsError, match="robot.drive"):
        with_overrides(sc, {"robot": {"drive": "tank"}})


def test_a_unicycle_run_differs_and_says_so(tiny):
    short = FAST + ("scenario:time_limit=1.5",)                 # 15 steps: enough to tell
    holo = run_job(Job(tiny, "goa", 2, short))
    uni = run_job(Job(tiny, "goa", 2, short + (UNI, "scenario:robot.start_heading_deg=90")))
    assert holo["drive"] == "holonomic" and uni["drive"] == "unicycle"
    assert UNI in uni["sets"] and holo["outcome"] == uni["outcome"] == "timeout"
    assert uni["path_length"] < holo["path_length"]            # it must turn before it goes


def test_bench_drive_refuses_bad_combinations(tiny, capsys, tmp_path):
    rc = goanav(["bench", "--only", "tiny:goa:1", "--scenario", tiny, "--drive", "unicycle",
                 "--via-zenoh"])
    assert rc == 2 and "--via-zenoh" in capsys.readouterr().err
    rc = goanav(["bench", "--only", "tiny:goa:1", "--scenario", tiny, "--set",
                 "scenario:robot.max_speed=-1"])
    err = capsys.readouterr().err
    assert rc == 2 and "robot.max_speed" in err and "Traceback" not in err


def _line(scen, planner, seed, outcome="success", L=150.0, t=40.0, drive=None, sets=()):
    r = dict(scenario=scen, planner=planner, seed=seed, outcome=outcome, path_length=L,
             arrival_time=t if outcome == "success" else None, straight_distance=120.0,
             sets=list(sets))
    if drive:
        r["drive"] = drive
    return r


def test_drive_section_puts_the_drives_side_by_side():
    holo = [_line("static30", "goa", 1, L=150.0, t=40.0), _line("static30", "goa", 2, L=152.0, t=42.0),
            _line("comparison", "pso", 1, "collision")]
    uni = [_line("static30", "goa", 1, L=165.0, t=50.0, drive="unicycle"),
           _line("static30", "goa", 2, "collision", drive="unicycle"),
           _line("comparison", "pso", 1, L=200.0, t=60.0, sets=[UNI]),
           _line("static30", "goa", 3, L=1.0, drive="holonomic")]          # not this drive: left out
    assert drive_of(uni[2]) == "unicycle" and drive_of(holo[0]) == "holonomic"
    md = "\n".join(drive_section(holo, uni, "unicycle"))
    assert "unicycle beside holonomic" in md
    s30 = next(ln for ln in md.splitlines() if ln.startswith("| static30 | goa |"))
    assert "| 2 / 2 |" in s30 and "100 % / 50 %" in s30 and "| 0 / 1 |" in s30
    assert "151.00 / 165.00" in s30 and "41.00 / 50.00" in s30 and "+9.3 %" in s30
    cmp_ = next(ln for ln in md.splitlines() if ln.startswith("| comparison | pso |"))
    assert "0 % / 100 %" in cmp_ and "– / 200.00" in cmp_


def test_report_cli_writes_the_drive_section(tmp_path):
    for sub, rows in (("h/table2", [_line("static30", "goa", 1)]),
                      ("h/table3", [_line("comparison", "goa", 1, L=210.0)]),
                      ("u/table2", [_line("static30", "goa", 1, L=160.0, drive="unicycle")]),
                      ("u/table3", [_line("comparison", "goa", 1, "timeout", drive="unicycle")])):
        (tmp_path / sub).mkdir(parents=True)
        write_rows(rows, tmp_path / sub / "episodes.jsonl")
    out = tmp_path / "drive.md"
    assert report_main(["--table2", str(tmp_path / "h/table2"), "--table3", str(tmp_path / "h/table3"),
                        "--drive", f"unicycle={tmp_path / 'u'}", "--drive-only",
                        "--out", str(out)]) == 0
    md = out.read_text()
    assert "## Differential drive: unicycle" in md and "Table 2" not in md
    assert "| static30 | goa | 1 / 1 | 100 % / 100 % |" in md
    assert "| comparison | goa | 1 / 1 | 100 % / 0 % | 0 / 0 | 0 / 1 |" in md
    assert report_main(["--table2", str(tmp_path / "h/table2"), "--table3", str(tmp_path / "h/table3"),
                        "--drive", "nodir", "--out", str(out)]) == 2


def test_drive_figures_one_per_planner_set(tmp_path):
    from services.evaluation.report import drive_figures

    holo = [_line("static30", "goa", 1), _line("dynamic45", "goa", 1),
            _line("comparison", "goa", 1), _line("comparison", "pso", 1)]
    uni = [dict(r, drive="unicycle", path_length=r["path_length"] + 5) for r in holo]
    files = drive_figures(holo, uni, "unicycle", tmp_path)
    assert [f.name for f in files] == ["drive-unicycle-static30.png", "drive-unicycle-comparison.png"]
    assert all(f.stat().st_size > 0 for f in files)
