"""`goanav snapshot` draws the running world: world and sensing over Zenoh in threads."""
from __future__ import annotations

import threading

import pytest

from services import registry
from services.viewer.cli import snapshot
from tests.conftest import SCENARIOS

from .pipeline import settings_for

pytestmark = pytest.mark.zenoh


def test_snapshot_writes_a_picture_of_the_world(router_endpoint, tmp_path):
    stop = threading.Event()
    scenario = str(SCENARIOS / "static30.yaml")
    threads = []
    for name in ("world", "sensing"):
        s = settings_for(name, router_endpoint, scenario, 1)
        t = threading.Thread(target=registry.load(name).main, args=(s,), kwargs={"stop": stop},
                             daemon=True)
        t.start()
        threads.append(t)
    try:
        out = tmp_path / "snap.png"
        assert snapshot(router_endpoint, str(out), timeout_s=20.0) == 0
        data = out.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    finally:
        stop.set()
        for t in threads:
            t.join(timeout=15)
    assert not any(t.is_alive() for t in threads)


def test_snapshot_without_a_world_says_so(router_endpoint, tmp_path, capsys):
    assert snapshot(router_endpoint, str(tmp_path / "x.png"), timeout_s=0.5) == 1
    assert "no world state" in capsys.readouterr().err
