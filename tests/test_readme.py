"""The README's scan-publisher example is complete and runnable: executed as written (in
a fresh interpreter, pointed at a test router), its scan arrives and decodes."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
from pathlib import Path

from shared import messages as m
from shared.topics import SCAN

README = Path(__file__).resolve().parents[1] / "README.md"


def snippet(name: str) -> str:
    text = README.read_text()
    found = re.search(r"<!-- snippet:" + re.escape(name) + r"\b.*?-->\s*```python\n(.*?)```",
                      text, re.S)
    assert found, f"README has no snippet {name!r}"
    return found.group(1)


def test_the_scan_publisher_snippet_runs_and_its_scan_is_decoded(zbus, router_endpoint):
    code = snippet("scan-publisher")
    assert "zenoh.open(" in code, "the example opens its own session"
    bus = zbus("readme-test")
    got: list[m.LaserScan] = []
    arrived = threading.Event()

    def on_scan(msg: m.LaserScan) -> None:
        got.append(msg)
        arrived.set()

    bus.subscribe(SCAN, on_scan)
    env = {**os.environ, "GOANAV_ROUTER": router_endpoint}
    # a put can reach the router before the subscriber's interest has: retry a few times
    for _ in range(5):
        proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                              text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr
        bus.spin(0.5, until=arrived.is_set)
        if arrived.is_set():
            break
    assert got, "the README's scan never arrived"
    scan = got[0]
    assert scan.seq == 125 and scan.unit == "m" and len(scan.ranges) == 5
    assert scan.ranges[2] == float("inf")
