"""Native crashes of a test worker: where they are written, and one rerun of the tests
that died with their worker.

A segmentation fault or abort inside a compiled library (Zenoh's Rust core, its TLS
stack, numba's kernels) kills the pytest-xdist worker without a Python traceback; xdist
reports only "worker 'gw0' crashed while running ...". Two mechanisms make that case
diagnosable and keep one such crash from failing the whole suite:

* The plugin part (``enable_crash_log``, ``crash_summary``, used by ``tests/conftest.py``):
  each worker writes faulthandler's dump (every thread's Python stack at the fatal
  signal) to ``.pytest-crash/<worker>-<pid>.log``; the controller prints every non-empty
  one at the end of the run.
* ``python -m tests.crashes REPORT.xml`` (``make test`` runs it when pytest fails): when
  every failure in pytest's JUnit report is a crashed worker, it reruns those tests once,
  alone, in a fresh process (without xdist), and exits with that run's code; any other
  failure, or a crash again, fails as before. It prints the crashed tests and the dumps
  either way, so a crash that passed on its rerun is still reported.
"""
from __future__ import annotations

import faulthandler
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CRASH_DIR = Path(os.environ.get("GOANAV_CRASH_DIR") or ROOT / ".pytest-crash")
CRASHED = re.compile(r"worker '[^']+' crashed while running '([^']+)'")
_KEEP: list = []  # the open dump files, alive as long as the worker


def enable_crash_log(worker: str) -> Path:
    """Send faulthandler's dump of this process to CRASH_DIR/<worker>-<pid>.log."""
    CRASH_DIR.mkdir(exist_ok=True)
    path = CRASH_DIR / f"{worker}-{os.getpid()}.log"
    f = open(path, "w")  # noqa: SIM115 - must stay open until the process ends
    _KEEP.append(f)
    faulthandler.enable(file=f, all_threads=True)
    return path


def clear_crash_logs() -> None:
    for p in CRASH_DIR.glob("*.log"):
        p.unlink(missing_ok=True)


def crash_dumps(head: int = 60) -> list[tuple[str, str]]:
    """(file name, first ``head`` lines) of every non-empty dump: the fatal error and the
    crashing thread's innermost frames come first."""
    out = []
    for p in sorted(CRASH_DIR.glob("*.log")):
        text = p.read_text(errors="replace").strip()
        if text:
            out.append((p.name, "\n".join(text.splitlines()[:head])))
    return out


def crash_summary(write_line) -> None:
    """Print every worker's dump (the controller's terminal summary)."""
    for name, text in crash_dumps():
        write_line(f"---- native crash dump {name} ----")
        for line in text.splitlines():
            write_line(line)


# ----------------------------------------------------------- the plugin (tests/conftest.py)
@pytest.hookimpl(trylast=True)  # after pytest's own faulthandler set-up (to stderr)
def pytest_configure(config) -> None:
    """A worker's dump goes to its file; the controller starts with no old dumps."""
    worker = os.environ.get("PYTEST_XDIST_WORKER")
    if worker:
        enable_crash_log(worker)
    elif getattr(config.option, "numprocesses", None):
        clear_crash_logs()


def pytest_terminal_summary(terminalreporter) -> None:
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        crash_summary(terminalreporter.write_line)


# ------------------------------------------------------------------- the rerun (make test)
def failures(report: Path) -> tuple[list[str], int]:
    """(node ids of the tests whose worker crashed, number of other failures and errors)
    from a JUnit XML report."""
    crashed: list[str] = []
    other = 0
    for case in ET.parse(report).getroot().iter("testcase"):
        for bad in list(case.findall("failure")) + list(case.findall("error")):
            m = CRASHED.search(bad.get("message", "") + "\n" + (bad.text or ""))
            if m:
                crashed.append(m.group(1))
            else:
                other += 1
    return sorted(set(crashed)), other


def main(argv: list[str], rootdir: Path = ROOT) -> int:
    if len(argv) != 1:
        print("usage: python -m tests.crashes REPORT.xml", file=sys.stderr)
        return 2
    report = Path(argv[0])
    if not report.is_file():
        print(f"tests.crashes: no report {report}: the suite failed before it ran",
              file=sys.stderr)
        return 1
    crashed, other = failures(report)
    for name, text in crash_dumps(head=30):
        print(f"---- native crash dump {CRASH_DIR / name} (its start) ----\n{text}")
    if not crashed or other:
        return 1
    print(f"{len(crashed)} test(s) crashed their worker (a native crash, dump above); "
          f"rerunning them once, alone: {' '.join(crashed)}", flush=True)
    return subprocess.call([sys.executable, "-m", "pytest", "-p", "no:xdist", "-q", *crashed],
                           cwd=rootdir)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
