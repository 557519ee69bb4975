"""Hosts in Linux network namespaces for the distributed tests, and a truth recorder.

:class:`Topology` makes one namespace per host plus a fourth, the "switch", holding a
bridge; each host has ``eth0`` (its address, /24) on a veth whose other end is a port of
that bridge, and ``lo`` up. The veths are made directly inside the namespaces, so nothing
ever appears in the machine's own namespace; :meth:`Topology.close` stops every process
started in the hosts and deletes every namespace (which removes the veths and the bridge).
Names carry the test process's pid and a counter: ``goanav-test-<pid>-<n>-<host>``;
:func:`sweep_stale` deletes those of test processes that died without cleaning up.

:meth:`Topology.cut` / :meth:`Topology.restore` take a host's bridge port down / up (a
pulled cable: the host's link loses carrier and every packet to or from it is dropped).

The recorder, run inside a namespace (a subscriber on that host's side)::

    python -m tests.deploy.netns record --router tcp/10.231.0.1:7447 --out FILE

writes one JSON line per world truth (``t``: CLOCK_MONOTONIC wall s, which namespaces
share with the test; ``stamp`` sim s, ``seq``, robot ``x``/``y`` length unit and
``vx``/``vy`` length unit/s), per velocity command as it reaches this host (``cmd``: its
seq, ``vx``, ``vy``, ``status``) and per event (``event``: kind, ``source``, ``data``), and
stops after the world's outcome event or on SIGTERM.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

_COUNTER = itertools.count()
PREFIX = "goanav-test-"  # every namespace made here is goanav-test-<pid>-...


class NetnsError(RuntimeError):
    pass


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    p = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)
    if check and p.returncode != 0:
        raise NetnsError(f"ip {' '.join(args)}: {p.stderr.strip() or p.returncode}")
    return p


def unavailable() -> str | None:
    """Why network namespaces with veths and a bridge cannot be made here, or None."""
    if not sys.platform.startswith("linux"):
        return "network namespaces need Linux"
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    if shutil.which("ip") is None:
        return "the `ip` command (iproute2) is not installed"
    probe = f"{PREFIX}{os.getpid()}-probe{next(_COUNTER)}"
    made = []
    try:
        for ns in (probe + "a", probe + "b"):
            _ip("netns", "add", ns)
            made.append(ns)
        _ip("-n", made[1], "link", "add", "br0", "type", "bridge")
        _ip("link", "add", "name", "eth0", "netns", made[0], "type", "veth", "peer", "name",
            "p0", "netns", made[1])
    except (NetnsError, OSError, subprocess.SubprocessError) as exc:
        return f"cannot make network namespaces, veths and a bridge here: {exc}"
    finally:
        for ns in made:
            _ip("netns", "del", ns, check=False)
    return None


def ours() -> list[str]:
    """Namespaces of this test process that still exist (for the leak check)."""
    listing = _ip("netns", "list", check=False).stdout.split("\n")
    mine = f"{PREFIX}{os.getpid()}-"
    return [line.split()[0] for line in listing if line.startswith(mine)]


def sweep_stale() -> list[str]:
    """Delete the empty namespaces of earlier test processes that no longer run (killed
    before their cleanup). Returns their names."""
    gone = []
    for line in _ip("netns", "list", check=False).stdout.splitlines():
        name = line.split()[0] if line.split() else ""
        pid = name[len(PREFIX):].split("-", 1)[0]
        if not name.startswith(PREFIX) or not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
            continue  # its owner still runs
        except ProcessLookupError:
            pass
        except PermissionError:
            continue
        if Topology.pids(name):
            continue  # not ours to stop: leave it
        if _ip("netns", "del", name, check=False).returncode == 0:
            gone.append(name)
    return gone


class Topology:
    """Hosts ``{name: address}`` on one bridge (``prefix_len`` bits of network)."""

    def __init__(self, hosts: dict[str, str], prefix_len: int = 24):
        tag = f"{PREFIX}{os.getpid()}-{next(_COUNTER)}"
        self.hosts = dict(hosts)
        self.prefix_len = prefix_len
        self.ns = {h: f"{tag}-{h}" for h in hosts}
        self.port = {h: f"p{i}" for i, h in enumerate(hosts)}   # bridge port in the switch
        self.switch = f"{tag}-sw"
        self.procs: list[subprocess.Popen] = []
        self._made: list[str] = []

    # -- building and removing ---------------------------------------------------------
    def create(self) -> "Topology":
        try:
            self._add_ns(self.switch)
            _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
            _ip("-n", self.switch, "link", "set", "br0", "up")
            for h, addr in self.hosts.items():
                ns, port = self.ns[h], self.port[h]
                self._add_ns(ns)
                _ip("link", "add", "name", "eth0", "netns", ns, "type", "veth", "peer", "name",
                    port, "netns", self.switch)
                _ip("-n", self.switch, "link", "set", port, "master", "br0")
                _ip("-n", self.switch, "link", "set", port, "up")
                _ip("-n", ns, "addr", "add", f"{addr}/{self.prefix_len}", "dev", "eth0")
                _ip("-n", ns, "link", "set", "eth0", "up")
        except BaseException:
            self.close()
            raise
        return self

    def _add_ns(self, ns: str) -> None:
        _ip("netns", "add", ns)
        self._made.append(ns)
        _ip("-n", ns, "link", "set", "lo", "up")

    def close(self) -> list[str]:
        """Stop every process started here (SIGTERM, then SIGKILL), kill whatever else
        still runs in our namespaces (by pid), delete the namespaces. Returns problems."""
        problems: list[str] = []
        for p in self.procs:
            _signal_group(p, signal.SIGTERM)
        deadline = time.monotonic() + 10.0
        for p in self.procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal_group(p, signal.SIGKILL)
                p.wait(timeout=5)
                problems.append(f"pid {p.pid} needed SIGKILL")
        for ns in self._made:
            for pid in self.pids(ns):  # processes of ours left inside the namespace
                problems.append(f"pid {pid} still in {ns}: killed")
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        for ns in reversed(self._made):
            for _ in range(50):
                r = _ip("netns", "del", ns, check=False)
                if r.returncode == 0 or "No such file" in r.stderr:
                    break
                time.sleep(0.1)
            else:
                problems.append(f"cannot delete {ns}: {r.stderr.strip()}")
        self._made.clear()
        return problems

    def __enter__(self) -> "Topology":
        return self.create()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- using ----------------------------------------------------------------------
    @staticmethod
    def pids(ns: str) -> list[int]:
        r = _ip("netns", "pids", ns, check=False)
        return [int(x) for x in r.stdout.split()] if r.returncode == 0 else []

    def popen(self, host: str, argv: list[str], **kw: Any) -> subprocess.Popen:
        """``ip netns exec <host's namespace> argv...`` in its own process group."""
        env = {**os.environ, "PYTHONUNBUFFERED": "1", **kw.pop("env", {})}
        p = subprocess.Popen(["ip", "netns", "exec", self.ns[host], *argv], env=env,
                             stdin=subprocess.DEVNULL, start_new_session=True, **kw)
        self.procs.append(p)
        return p

    def run(self, host: str, argv: list[str]) -> subprocess.CompletedProcess:
        return subprocess.run(["ip", "netns", "exec", self.ns[host], *argv],
                              capture_output=True, text=True, timeout=30)

    def cut(self, host: str) -> None:
        """The host's cable is pulled: its bridge port goes down."""
        _ip("-n", self.switch, "link", "set", self.port[host], "down")

    def restore(self, host: str) -> None:
        _ip("-n", self.switch, "link", "set", self.port[host], "up")


def _signal_group(p: subprocess.Popen, sig: int) -> None:
    if p.poll() is not None:
        return
    try:
        os.killpg(p.pid, sig)
    except ProcessLookupError:
        pass


# ---------------------------------------------------------------------- the recorder
def read_records(path: str | Path) -> list[dict[str, Any]]:
    """The recorder's complete lines so far."""
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        return []
    out = []
    for line in text.splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            break  # a line being written
    return out


def record(router: str, out: str, robot: str = "r1", timeout_s: float = 300.0,
           connect_timeout_ms: int = 60_000) -> int:
    from shared.bus import ZenohBus
    from shared.node import install_stop_signals
    from shared.topics import CMD, EVENTS, TRUTH
    from shared.zconfig import build_config, client_settings

    stop = threading.Event()
    install_stop_signals(stop)
    done: list[float] = []
    with open(out, "w", buffering=1) as f, ZenohBus(
            build_config(client_settings(router, connect_timeout_ms=connect_timeout_ms)),
            robot=robot, name="recorder") as bus:
        def on_truth(msg: Any) -> None:
            r = msg.robot
            f.write(json.dumps({"t": time.monotonic(), "stamp": msg.stamp, "seq": msg.seq,
                                "x": r.x, "y": r.y, "vx": r.vx, "vy": r.vy,
                                "status": msg.status}) + "\n")

        def on_event(msg: Any) -> None:
            f.write(json.dumps({"t": time.monotonic(), "event": msg.kind, "source": msg.source,
                                "data": msg.data}) + "\n")
            if msg.source == "world" and msg.kind in ("success", "collision", "timeout", "blocked"):
                done.append(time.monotonic())

        def on_cmd(msg: Any) -> None:
            f.write(json.dumps({"t": time.monotonic(), "cmd": msg.seq, "vx": msg.vx, "vy": msg.vy,
                                "status": msg.status}) + "\n")

        bus.subscribe(TRUTH, on_truth, depth=100_000)
        bus.subscribe(CMD, on_cmd, depth=100_000)
        bus.subscribe(EVENTS, on_event, depth=1000)
        f.write(json.dumps({"t": time.monotonic(), "event": "recorder_ready", "source": "recorder",
                            "data": {"router": router}}) + "\n")
        end = time.monotonic() + timeout_s
        while not stop.is_set() and time.monotonic() < end:
            bus.spin(duration=0.05)
            if done and time.monotonic() - done[0] > 0.5:
                break
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tests.deploy.netns",
                                description="helpers of tests/deploy/test_netns.py")
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="write world truth and events as JSON lines "
                       "(t = CLOCK_MONOTONIC wall s) until the outcome or SIGTERM")
    r.add_argument("--router", required=True, help="router endpoint, e.g. tcp/10.231.0.1:7447")
    r.add_argument("--out", required=True, help="JSON-lines file to write")
    r.add_argument("--robot", default="r1", help="robot id (default r1)")
    r.add_argument("--timeout", type=float, default=300.0, help="stop after this many wall s")
    args = p.parse_args(argv)
    return record(args.router, args.out, args.robot, args.timeout)


if __name__ == "__main__":
    sys.exit(main())
