"""The process graph file and the supervisor that starts and stops processes."""
from __future__ import annotations

import io
import os
import sys
import textwrap
import time

import pytest

from services.launcher.graph import GraphError, load_graph
from services.launcher.supervisor import Supervisor


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is not alive for our purposes
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_default_graph_has_every_service_and_all_inputs_produced():
    g = load_graph()
    assert {p.service for p in g.processes if p.enabled} == {"world", "sensing", "tracking", "planner"}
    assert {p.name for p in g.processes if not p.enabled} == {"view", "record", "ros2"}  # goanav up --view / --record
    assert g.router.listen == "tcp/127.0.0.1:7447"
    produced = {t for p in g.processes for t in p.outputs}
    assert {t for p in g.processes for t in p.inputs} <= produced
    # the planner never reads ground truth
    planner = next(p for p in g.processes if p.service == "planner")
    assert "truth" not in planner.inputs


@pytest.mark.parametrize("body,needle", [
    ("processes:\n  - {name: a, service: nosuch}\n", "unknown service"),
    ("processes:\n  - {name: a, service: planner, inputs: [nosuch]}\n", "unknown topics"),
    ("processes:\n  - {name: a, service: planner, inputs: [scan]}\n", "no process writes it"),
    ("processes:\n  - {name: a, service: world, colour: red}\n", "colour"),
])
def test_bad_graph_files_name_the_file_and_the_problem(tmp_path, body, needle):
    f = tmp_path / "g.yaml"
    f.write_text(body)
    with pytest.raises(GraphError) as info:
        load_graph(f)
    assert str(f) in str(info.value) and needle in str(info.value)


def test_supervisor_prefixes_lines_and_stops_everything():
    out = io.StringIO()
    sup = Supervisor(out=out)
    code = textwrap.dedent("""
        import signal, sys, time
        print('hello from child', flush=True)
        time.sleep(60)
    """)
    stubborn = textwrap.dedent("""
        import signal, time
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        print('ignoring SIGTERM', flush=True)
        time.sleep(60)
    """)
    a = sup.start("alpha", [sys.executable, "-c", code])
    b = sup.start("beta", [sys.executable, "-c", stubborn])
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not ("hello" in out.getvalue() and "ignoring" in out.getvalue()):
        time.sleep(0.05)
    codes = sup.stop(timeout_s=1.0)
    assert "[alpha    ] hello from child" in out.getvalue()
    assert "[beta     ] ignoring SIGTERM" in out.getvalue()
    assert codes["alpha"] == -15 and codes["beta"] == -9
    assert not _alive(a.proc.pid) and not _alive(b.proc.pid)
