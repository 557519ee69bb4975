"""A worker's native crash: its dump is kept and printed, the test reruns once alone, and
only a crash (never an ordinary failure, never a second crash) gets that rerun."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests import crashes

ROOT = Path(__file__).resolve().parents[1]

SUITE = '''
import os
from pathlib import Path

def test_crash(request):
    flag = Path(__file__).with_name("crashed-once")
    if MODE == "always" or not flag.exists():
        flag.write_text("1")
        os.abort()                       # a native crash: SIGABRT, no Python traceback

def test_plain():
    assert not FAIL
'''


def run_suite(tmp: Path, mode: str, fail: bool) -> tuple[int, Path]:
    """The little suite above in one xdist worker; (exit code, its JUnit report)."""
    (tmp / "test_native.py").write_text(f"MODE = {mode!r}\nFAIL = {fail!r}\n" + SUITE)
    report = tmp / "junit.xml"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "GOANAV_CRASH_DIR": str(tmp / "dumps")}
    env.pop("PYTEST_XDIST_WORKER", None)
    rc = subprocess.call([sys.executable, "-m", "pytest", "-q", "-n", "1", "-p", "tests.crashes",
                          "-p", "no:cacheprovider", "--junitxml", str(report), "test_native.py"],
                         cwd=tmp, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return rc, report


@pytest.fixture
def dumps(tmp_path, monkeypatch):
    monkeypatch.setattr(crashes, "CRASH_DIR", tmp_path / "dumps")
    return tmp_path / "dumps"


def test_a_crash_keeps_its_dump_and_passes_on_its_one_rerun(tmp_path, dumps, capsys):
    rc, report = run_suite(tmp_path, "once", fail=False)
    assert rc == 1
    assert crashes.failures(report) == (["test_native.py::test_crash"], 0)
    (name, text), = crashes.crash_dumps()
    assert name.startswith("gw0-") and "Fatal Python error: Aborted" in text
    assert "test_crash" in text                      # the Python stack at the signal
    assert crashes.main([str(report)], rootdir=tmp_path) == 0
    out = capsys.readouterr().out
    assert f"native crash dump {dumps}/gw0-" in out and "rerunning them once" in out


def report_of(tmp: Path, *failures: str) -> Path:
    """A JUnit report by hand: one test case per failure message."""
    cases = "".join(f'<testcase classname="t" name="n{i}"><failure message="{msg}">x</failure>'
                    f'</testcase>' for i, msg in enumerate(failures))
    path = tmp / "hand.xml"
    path.write_text(f"<testsuites><testsuite>{cases}</testsuite></testsuites>")
    return path


CRASH = "worker 'gw1' crashed while running 'test_native.py::test_crash'"


def test_an_ordinary_failure_beside_a_crash_is_not_rerun(tmp_path, dumps, capsys):
    report = report_of(tmp_path, CRASH, "assert 1 == 2")
    assert crashes.failures(report) == (["test_native.py::test_crash"], 1)
    assert crashes.main([str(report)], rootdir=tmp_path) == 1
    assert "rerunning" not in capsys.readouterr().out


def test_a_second_crash_fails(tmp_path, dumps):
    (tmp_path / "test_native.py").write_text("MODE = 'always'\nFAIL = False\n" + SUITE)
    report = report_of(tmp_path, CRASH)
    assert crashes.main([str(report)], rootdir=tmp_path) != 0


def test_no_report_or_no_crash_is_a_failure(tmp_path, dumps):
    assert crashes.main([str(tmp_path / "missing.xml")]) == 1
    report = report_of(tmp_path, "assert 1 == 2")
    assert crashes.failures(report) == ([], 1)
    assert crashes.main([str(report)]) == 1
