"""Shared fixtures: free loopback ports, an in-process Zenoh router, client buses."""
from __future__ import annotations

import os
import socket
import threading
from pathlib import Path

import pytest

from shared.bus import MemoryHub, ZenohBus
from shared.zconfig import build_config, client_settings, router_settings
from tests.crashes import pytest_configure, pytest_terminal_summary  # noqa: F401 (hooks)

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "deploy" / "scenarios"
# short.yaml: an ordinary ~12 s static episode for the tests that run the whole system
SHORT = ROOT / "tests" / "data" / "short.yaml"
# quick.yaml: a ~6 s static episode for the whole-system tests that run in realtime
QUICK = ROOT / "tests" / "data" / "quick.yaml"


def pytest_sessionstart(session) -> None:
    """Drop numba's cached kernels when a kernel source changed (shared/kernel_cache.py),
    once, in the controller before any worker starts."""
    if not hasattr(session.config, "workerinput"):
        from shared.kernel_cache import ensure_fresh
        ensure_fresh()
HANDOUTS = ROOT.parent / "shared"  # ../shared beside the checkout: paper, notes, data
DATA = Path(os.environ.get("GOANAV_DATA") or HANDOUTS / "data")
"""The real laser recordings (leg_tracker_demo, leg_tracker_training): ../shared/data
beside the checkout, or where GOANAV_DATA points. Read from there, never copied."""


# The files that start the whole system (processes, realtime episodes), ahead of the rest
# (`pytest -n 2 --durations=0`, the whole suite on 2 cores at load 7-10: 101, 45, 54, 56, 25
# and 67 s in this order): they run first, so that under `-n 2 --dist loadfile` the short
# files fill in around them instead of one long file running alone at the end. The two
# realtime files lead (they wait on the wall clock rather than load the cores);
# test_isolation, whose CPU hogs load the machine on purpose, comes after test_load, whose
# command flow they would slow. Every other file keeps its place after these.
HEAVY_FIRST = (
    "tests/system/test_faults.py",           # 4 realtime episodes with a kill and restart
    "tests/deploy/test_netns.py",            # one of them realtime (the planner host's cut)
    "tests/system/test_end_to_end.py",
    "tests/evaluation/test_via_zenoh.py",
    "tests/system/test_load.py",
    "tests/system/test_isolation.py",
)


def pytest_collection_modifyitems(config, items) -> None:
    """HEAVY_FIRST's files first, in that order; the rest as collected (stable)."""
    rank = {f: i for i, f in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::", 1)[0], len(rank)))


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config, log):
    """xdist's loadfile would hand out the files with the most tests first
    (``--loadscope-reorder``, its default): keep the collection order instead."""
    config.option.loadscopereorder = False
    return None                                     # xdist's own scheduler, so configured


def data_path(*parts: str) -> Path:
    """A file or folder of the recordings; skips the test, saying where it looked and
    which variable points elsewhere, when it is not there."""
    path = DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"recording {path} not found: set GOANAV_DATA to the folder that holds "
                    f"{parts[0]}/ (default ../shared/data beside the checkout)")
    return path


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def hub() -> MemoryHub:
    return MemoryHub()


@pytest.fixture
def router_endpoint():
    """A Zenoh router session in this process on a free loopback port; yields its endpoint."""
    import zenoh

    ep = f"tcp/127.0.0.1:{free_port()}"
    session = zenoh.open(build_config(router_settings(ep)))
    try:
        yield ep
    finally:
        session.close()


@pytest.fixture
def zbus(router_endpoint):
    """Factory of ZenohBus clients on the test router; all are closed at the end."""
    made: list[ZenohBus] = []

    def make(name: str = "test", robot: str = "r1") -> ZenohBus:
        b = ZenohBus(build_config(client_settings(router_endpoint)), robot=robot, name=name)
        made.append(b)
        return b

    try:
        yield make
    finally:
        for b in made:
            b.close()


def run_in_thread(target, *args, **kwargs) -> tuple[threading.Thread, threading.Event]:
    """Run ``target(*args, stop=event, **kwargs)`` in a daemon thread; returns (thread, stop)."""
    stop = threading.Event()
    t = threading.Thread(target=target, args=args, kwargs={**kwargs, "stop": stop}, daemon=True)
    t.start()
    return t, stop
