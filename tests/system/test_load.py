"""Load: scans at ten times the nominal rate into the real services over Zenoh.

The world (realtime), tracking and planner run as separate processes (`goanav run ...`)
behind a router in the test process; the test plays the sensing service: for the
newest world truth it builds a scan with :class:`services.sensing.core.SensingCore` and
publishes ``factor`` scans per world step (``seq`` 1, 2, 3, ... increasing, stamps
increasing by ``dt / factor``), by default back to back at the start of each step (a
burst: the worst case for "newest only"), or evenly spread (``burst=False``).

What must hold (checked by :func:`check`, figures from :func:`run_load`):

* the tracker works on the newest scan and drops the stale: its health reply (the
  ``goanav status`` query, :func:`shared.health.query_status`) counts ``stale_dropped >
  0`` on the scan key, every scan received is handled or dropped, and the last scan
  offered is the last one it tracks (an obstacle list with that seq comes out);
* the planner keeps its inputs accounted for (received = handled + dropped + rejected)
  and raises no handler error;
* memory stays bounded: the tracker's VmRSS (``/proc/PID/status``) at the end minus after
  the warm-up is below ``RSS_BOUND_MB``;
* commands keep flowing: cmd messages seen on the cmd topic during the load are at least
  half of the nominal control rate (1 / dt) times the duration;
* no service died (every process still runs, every liveliness token is there).

No timing is asserted beyond that flow (the figures are printed, and measured in
``tests/bench/bench_load.py``). Runs in about 20-25 s.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from services.sensing.core import SensingCore
from services.sensing.shell import load_sensor_section
from shared import messages as m
from shared.bus import ZenohBus
from shared.health import query_status
from shared.topics import CMD, OBSTACLES, ODOM, SCAN, TRUTH
from shared.zconfig import build_config, client_settings

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "deploy" / "scenarios" / "static30.yaml"
SERVICES = ("world", "tracking", "planner")
RSS_BOUND_MB = 50.0
MIN_CMD_FRACTION = 0.5


def rss_mb(pid: int) -> float:
    """Resident set size of process ``pid`` (VmRSS in /proc/PID/status), MB (2**20 B)."""
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for pid {pid}")


def _start(name: str, router: str, scenario: Path, seed: int, log) -> subprocess.Popen:
    args = [sys.executable, "-m", "services.cli", "run", name, "--router", router,
            "--set", "log_level=WARNING"]
    if name == "world":
        args += ["--scenario", str(scenario), "--seed", str(seed)]     # realtime by default
    return subprocess.Popen(args, cwd=ROOT, stdin=subprocess.DEVNULL, stdout=log, stderr=log)


class _Receiver:
    """Records (seq, perf_counter s at handling) of cmd, obstacles and odom on its own
    bus, spun by its own thread."""

    def __init__(self, router: str):
        self.bus = ZenohBus(build_config(client_settings(router)), name="load-observer")
        self.cmd: list[tuple[int, float]] = []
        self.obstacles: list[tuple[int, float]] = []
        self.odom: list[tuple[int, float, float]] = []       # seq, t, dt
        self.bus.subscribe(CMD, lambda c: self.cmd.append((c.seq, time.perf_counter())),
                           depth=100_000)
        self.bus.subscribe(OBSTACLES, lambda o: self.obstacles.append(
            (o.seq, time.perf_counter())), depth=100_000)
        self.bus.subscribe(ODOM, lambda o: self.odom.append((o.seq, time.perf_counter(), o.dt)),
                           depth=100_000)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.bus.spin, kwargs={"until": self.stop.is_set},
                                       daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        self.bus.close()


def _wait(pred, timeout_s: float, poll_s: float = 0.05) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(poll_s)
    return pred()


def _latency_ms(sent: dict[int, float], got: list[tuple[int, float]]) -> np.ndarray:
    first: dict[int, float] = {}
    for seq, t in got:
        first.setdefault(seq, t)
    return np.array([(first[s] - sent[s]) * 1e3 for s in first if s in sent])


def _pct(a: np.ndarray, q: float) -> float | None:
    return float(np.percentile(a, q)) if len(a) else None


def run_load(router: str, duration_s: float = 10.0, factor: int = 10, warmup_s: float = 2.0,
             burst: bool = True, scenario: Path = SCENARIO, seed: int = 1,
             start_timeout_s: float = 60.0) -> dict[str, Any]:
    """Start the services on ``router``, warm up for ``warmup_s`` s, then publish scans at
    ``factor`` times the nominal rate for ``duration_s`` s; returns the figures (see the
    module doc). Every process is stopped before it returns."""
    log = tempfile.TemporaryFile(mode="w+")
    procs = {name: _start(name, router, scenario, seed, log) for name in SERVICES}
    rx = None
    try:
        rx = _Receiver(router)
        with ZenohBus(build_config(client_settings(router)), name="load-sensing") as bus:
            newest: list[m.WorldTruth] = []
            bus.subscribe(TRUTH, lambda t: newest.__setitem__(slice(None), [t]), depth=1)
            pub = bus.publisher(SCAN)

            def alive() -> set[str]:
                return {r.service for r in query_status(bus.session, "r1", 1.0) if r.alive}

            ready = _wait(lambda: set(SERVICES) <= alive(), start_timeout_s, 0.2)
            if not ready:
                raise RuntimeError(f"services not ready after {start_timeout_s} s: {alive()}")
            bus.spin(duration=start_timeout_s, until=lambda: bool(newest))
            if not newest:
                raise RuntimeError("no world truth")
            core = SensingCore(load_sensor_section(scenario), seed=seed)
            base: m.LaserScan | None = None
            sent: dict[int, float] = {}
            seq, stamp = 0, -1.0
            dt = 0.1
            t0 = time.monotonic()
            marks: dict[str, Any] = {}
            offered_load = 0
            k = 0
            while True:
                now = time.monotonic()
                if not marks and now - t0 >= warmup_s:
                    marks = {"seq": seq, "at": time.perf_counter(), "cmd": len(rx.cmd),
                             "obstacles": len(rx.obstacles),
                             "rss": rss_mb(procs["tracking"].pid)}
                if now - t0 >= warmup_s + duration_s:
                    break
                bus.drain()
                truth = newest[-1]
                if rx.odom:
                    dt = rx.odom[-1][2]
                base = core.scan(truth) or base          # None: the same truth as before
                n_now = factor if burst else 1
                for _ in range(n_now):
                    seq += 1
                    stamp = max(truth.stamp, stamp + dt / factor)
                    msg = base.model_copy(update={"seq": seq, "stamp": stamp})
                    sent[seq] = time.perf_counter()
                    pub.put(msg)
                    if marks:
                        offered_load += 1
                k += 1
                # next slot: one world period per burst, dt / factor between even scans
                slot = dt if burst else dt / factor
                time.sleep(max(0.0, t0 + k * slot - time.monotonic()))
            end_at = time.perf_counter()
            rss_end = rss_mb(procs["tracking"].pid)
            cmds_load = sum(1 for _, t in rx.cmd if marks["at"] <= t <= end_at)
            obstacles_load = sum(1 for _, t in rx.obstacles if marks["at"] <= t <= end_at)
            # the newest scan is the last one tracked
            newest_tracked = _wait(lambda: any(s == seq for s, _ in rx.obstacles[-50:]), 5.0)
            rows = {r.service: r for r in query_status(bus.session, "r1", 2.0)}
            dead = {n: p.poll() for n, p in procs.items() if p.poll() is not None}
    finally:
        if rx is not None:
            rx.close()
        for p in procs.values():
            if p.poll() is None:
                p.terminate()
        for p in procs.values():
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
    log.seek(0)
    stderr_tail = log.read()[-3000:]
    log.close()

    def topic(service: str, key: str) -> dict[str, Any]:
        h = rows.get(service).health if rows.get(service) else None
        return h.topics[key].model_dump() if h and key in h.topics else {}

    health = {s: (rows[s].health.model_dump(include={"stale_dropped", "rejected", "malformed",
                                                    "handler_errors", "tick_errors",
                                                    "messages_in", "messages_out"})
                  if s in rows and rows[s].health else None) for s in SERVICES}
    lat_obs = _latency_ms(sent, rx.obstacles)
    lat_cmd = _latency_ms({s: t for s, t, _ in rx.odom}, rx.cmd)
    nominal_hz = 1.0 / dt
    return {
        "duration_s": duration_s, "factor": factor, "burst": burst, "nominal_hz": nominal_hz,
        "scans_offered": offered_load, "scans_offered_total": seq, "last_seq_offered": seq,
        "newest_tracked": newest_tracked,
        "obstacles_out_during_load": obstacles_load,
        "tracker_scan": topic("tracking", SCAN.key("r1")),
        "planner_obstacles": topic("planner", OBSTACLES.key("r1")),
        "planner_odom": topic("planner", ODOM.key("r1")),
        "health": health,
        "alive": sorted(s for s, r in rows.items() if r.alive),
        "cmds_during_load": cmds_load, "cmd_rate_hz": cmds_load / duration_s,
        "tracker_rss_after_warmup_mb": marks["rss"], "tracker_rss_end_mb": rss_end,
        "tracker_rss_growth_mb": rss_end - marks["rss"],
        "scan_to_obstacles_ms": {"p50": _pct(lat_obs, 50), "p99": _pct(lat_obs, 99),
                                 "n": len(lat_obs)},
        "odom_to_cmd_ms": {"p50": _pct(lat_cmd, 50), "p99": _pct(lat_cmd, 99),
                           "n": len(lat_cmd)},
        "dead": dead, "stderr_tail": stderr_tail,
    }


def check(f: dict[str, Any]) -> None:
    """The load behaviour asserted by the test (see the module doc)."""
    why = f"figures: { {k: v for k, v in f.items() if k != 'stderr_tail'} }\n{f['stderr_tail']}"
    assert not f["dead"], why
    assert set(SERVICES) <= set(f["alive"]), why
    trk = f["tracker_scan"]
    assert trk and trk["received"] > 0, why
    assert trk["stale_dropped"] > 0, why                                # the stale is dropped
    assert trk["handler_errors"] == 0 and not trk["malformed"], why
    # each scan received was handled or dropped (one may be pending when the reply is made)
    assert 0 <= trk["received"] - trk["handled"] - trk["stale_dropped"] <= 1, why
    assert trk["received"] <= f["scans_offered_total"], why
    assert f["newest_tracked"], why                                     # the newest is tracked
    pl = f["planner_obstacles"]
    assert pl and pl["received"] > 0 and pl["handler_errors"] == 0, why
    assert 0 <= pl["received"] - pl["handled"] - pl["stale_dropped"] - sum(
        pl["rejected"].values()) <= 16, why
    total = sum((h["stale_dropped"] + sum(h["rejected"].values())) for h in
                (f["health"]["tracking"], f["health"]["planner"]))
    assert total > 0, why
    assert f["tracker_rss_growth_mb"] < RSS_BOUND_MB, why
    assert f["cmds_during_load"] >= MIN_CMD_FRACTION * f["nominal_hz"] * f["duration_s"], why


@pytest.mark.zenoh
@pytest.mark.timeout(120)
def test_ten_times_the_scan_rate_keeps_the_newest_bounded_memory_and_commands(router_endpoint):
    figures = run_load(router_endpoint, duration_s=10.0, factor=10, warmup_s=2.0)
    print({k: v for k, v in figures.items() if k != "stderr_tail"})
    check(figures)
