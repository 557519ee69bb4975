"""`goanav up --view` / `--record FILE` start the graph's optional processes; the
commands have their help and refuse bad input in one line."""
from __future__ import annotations

import subprocess
import sys

from services.cli import main
from services.launcher.up import launch_plan
from tests.conftest import ROOT, SCENARIOS


def _names(plan):
    return [n for n, _ in plan.processes]


def test_optional_processes_only_when_asked():
    sc = str(SCENARIOS / "static30.yaml")
    assert "view" not in _names(launch_plan(sc, 1)) and "record" not in _names(launch_plan(sc, 1))
    plan = launch_plan(sc, 1, enable=("view", "record"), extra_settings={"record": {"out": "/tmp/x.mcap"}})
    argv = dict(plan.processes)
    assert argv["view"][3:5] == ["run", "view"]
    assert argv["record"][3:5] == ["run", "recorder"] and "out=/tmp/x.mcap" in argv["record"]


def test_up_dry_run_with_view_and_record(tmp_path):
    out = subprocess.run([sys.executable, "-m", "services.cli", "up", "--scenario",
                          str(SCENARIOS / "static30.yaml"), "--dry-run", "--view", "--record",
                          str(tmp_path / "run.mcap")], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert any(" run view " in f" {ln} " for ln in lines)
    assert any(" run recorder " in ln and f"out={tmp_path / 'run.mcap'}" in ln for ln in lines)


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["play", str(tmp_path / "missing.mcap")]) == 2
    assert main(["play", str(ROOT / "README.md")]) == 2
    assert main(["play", str(ROOT / "README.md"), "--replace", "mapper"]) == 2
    assert main(["record", "--out", str(tmp_path / "x.mcap"), "--topics", "lidar"]) == 2
    assert main(["record", "--out", str(tmp_path / "no" / "x.mcap")]) == 2
    (tmp_path / "old.mcap").write_bytes(b"")
    assert main(["up", "--scenario", str(SCENARIOS / "static30.yaml"), "--record", str(tmp_path / "old.mcap")]) == 2
    err = capsys.readouterr()
    lines = [ln for ln in (err.err + err.out).splitlines() if ln.strip()]
    assert len(lines) == 6 and all("Traceback" not in ln for ln in lines)
    assert any("old.mcap" in ln and "exists" in ln for ln in lines)
    for word in ("missing.mcap", "mapper", "lidar", "does not exist"):
        assert any(word in ln for ln in lines), word
