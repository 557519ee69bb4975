"""Fixtures of the deployment tests: the secure profile's generator, certificates in a
temporary folder (skipped with a clear message when openssl is missing), services in threads."""
from __future__ import annotations

import importlib.util
import shutil
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from shared.bus import Bus, ZenohBus

ROOT = Path(__file__).resolve().parents[2]
SECURE_PY = ROOT / "deploy" / "secure" / "secure.py"


def load_secure():
    """deploy/secure/secure.py as a module (deploy/ is not a package)."""
    name = "goanav_deploy_secure"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, SECURE_PY)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def secure_dir(tmp_path_factory) -> Path:
    """The CA, certificates, passwords and configs of every identity of deploy/secure/acl.yaml,
    made with openssl in a temporary folder once per test session."""
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not installed: the secure-profile tests need it to make "
                    "test certificates (apt-get install openssl)")
    out = tmp_path_factory.mktemp("secure") / "certs"
    load_secure().make_certs(out, days=2)
    return out


class EchoNode:
    """A minimal service node: counts commands, refuses stale seqs, can be made to fail."""

    def __init__(self, bus: Bus, tick_fails: int = 0, extra_fails: bool = False):
        from shared.bus import Rejected
        from shared.topics import CMD

        self._rejected = Rejected
        self.bus = bus
        self.last_seq = -1
        self.seen = 0
        self.tick_fails = tick_fails
        self.extra_fails = extra_fails
        bus.subscribe(CMD, self.on_cmd)

    def on_cmd(self, msg: Any) -> None:
        if msg.seq <= self.last_seq:
            raise self._rejected("seq_not_newer", f"{msg.seq} <= {self.last_seq}")
        self.last_seq = msg.seq
        self.seen += 1

    def tick(self, now_s: float) -> None:
        if self.tick_fails > 0:
            self.tick_fails -= 1
            raise RuntimeError("tick failed on purpose")

    def health_extra(self) -> dict[str, Any]:
        if self.extra_fails:
            raise ValueError("extra failed on purpose")
        return {"seen": self.seen, "last_seq": self.last_seq}


def run_service(config: Any, name: str, robot: str = "r1", **node_kw: Any):
    """Start ``run_node`` with an EchoNode on a ZenohBus in a thread. Returns (thread,
    stop, box) where box["node"] / box["bus"] appear once the node is built."""
    from shared.node import run_node

    stop = threading.Event()
    box: dict[str, Any] = {}
    ready = threading.Event()

    def target() -> None:
        try:
            with ZenohBus(config, robot=robot, name=name) as bus:
                box["bus"], box["node"] = bus, EchoNode(bus, **node_kw)
                ready.set()
                run_node(bus, box["node"], stop)
        except Exception as exc:  # reported to the test through the box
            box["error"] = exc
        finally:
            ready.set()

    t = threading.Thread(target=target, daemon=True, name=f"svc-{name}")
    t.start()
    ready.wait(15)
    if "error" in box:
        raise box["error"]
    return t, stop, box


def wait_for(pred, timeout_s: float = 5.0, poll_s: float = 0.02) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(poll_s)
    return pred()
