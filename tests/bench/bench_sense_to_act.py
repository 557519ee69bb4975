"""Sense-to-act latency over Zenoh: a scan published -> the command for that step
received, through the tracking and planning services running as separate processes
(`goanav run tracking`, `goanav run planner`) behind a router in a process of its own
(`goanav router`, as `goanav up` runs it; ``GOANAV_BENCH_ROUTER=inline``: a session in
the bench process, as before 2026-12-17).

The bench plays the world in lockstep: for step k it publishes clock(k), target, odom(k),
then scan(k) (360 beams, a few obstacles ahead of the robot so that the planner runs GOA),
and waits for cmd(k). Latency = cmd(k) handled by the bench's Bus - scan(k) about to be
encoded (time.perf_counter, one process). Steps are strictly sequential (no queueing).

Stages: the services run under :mod:`tests.bench.probe_stages`, which timestamps each
stage of the path (receive, queue, msgpack, validation, core, encode, put) on the clock
every process shares (CLOCK_MONOTONIC); ``stages_ms`` gives each stage's p50 / p99 over
the steps, in path order (they add up to the latency).

A hop's floor (``floor_ms``, :mod:`tests.bench.hop_floor`): after every step, one bare
Zenoh put -> callback each way through the same router (plain sessions, no Bus, no codec;
the scan's size out, the command's back), so that the path's hops can be read against
what Zenoh itself costs under the same load. The codec alone (``codec_us``,
:mod:`tests.bench.codec_costs`): encode and decode of the path's messages in one process.

Old against new: with ``GOANAV_BENCH_BASELINE=DIR`` (a checkout of an earlier commit)
the services of DIR and of this checkout run at the same time, as two robots (``old``,
``new``) behind the one router, and every step goes through both in turn (the order
alternating from step to step): a load that comes and goes on the machine falls on both
alike. The bench's own side (the world) is this checkout's for both.

    python -m tests.bench --only sense_to_act --quick
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench --only sense_to_act --quick
    GOANAV_BENCH_BASELINE=DIR python -m tests.bench.bench_sense_to_act --rounds 3
"""
from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import msgpack
import numpy as np

from shared import codec, messages as m
from shared.bus import ZenohBus
from shared.topics import CLOCK, CMD, DEFAULT_ROBOT, OBSTACLES, ODOM, SCAN, TARGET
from shared.trusted_rows import floats
from shared.zconfig import build_config, client_settings, router_settings

from . import probe_stages
from .hop_floor import Floor
from .stats import old_new_runs, summary

ROOT = Path(__file__).resolve().parents[2]
PROBE = Path(probe_stages.__file__).resolve()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _scan(k: int, x: float, y: float, obstacles: list[tuple[float, float, float]]) -> m.LaserScan:
    from services.sensing.core import beam_layout, cast_rays

    lay = beam_layout(360, 360.0)
    c = np.array([[ox, oy] for ox, oy, _ in obstacles], float)
    r = np.array([rr for _, _, rr in obstacles], float)
    ranges = cast_rays(np.array([x, y]), lay.angles(), (c, r), None, 25.0)
    return m.LaserScan(stamp=k * 0.1, seq=k, angle_min=lay.angle_min, angle_max=lay.angle_max,
                       angle_increment=lay.angle_increment, range_min=0.5, range_max=25.0,
                       ranges=floats(np.ascontiguousarray(ranges, float)),   # as sensing does
                       pose=m.Pose2D(x=x, y=y))


def _start(root: Path, ep: str, out: dict[str, str], robot: str) -> list[subprocess.Popen]:
    """The tracking and planner services of checkout ``root`` for ``robot``, under the
    stage probe."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    return [subprocess.Popen(
        [sys.executable, str(PROBE), out[svc], "run", svc, "--router", ep,
         "--set", "log_level=WARNING", "--set", f"robot={robot}"],
        cwd=root, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL) for svc in ("tracking", "planner")]


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.terminate()
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


def _router(ep: str, own_process: bool) -> Any:
    """The router: its own process (``goanav router``, as ``goanav up`` runs it), or a
    session in the bench process. A context manager."""
    if not own_process:
        import zenoh

        return zenoh.open(build_config(router_settings(ep)))
    proc = subprocess.Popen([sys.executable, "-m", "services.cli", "router", "--listen", ep],
                            cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)

    @contextlib.contextmanager
    def running():
        try:
            yield proc
        finally:
            _stop([proc])

    return running()


def episode(roots: dict[str, Path], n: int, router_process: bool = True) -> dict:
    """``n`` lockstep steps through the services of each checkout in ``roots`` (name ->
    checkout), all running at once behind one router, each set as its own robot (the
    name: keys differ, the clock is shared). Each step goes through every set in turn,
    the order alternating from step to step, so that the load of the machine falls alike
    on each. Per name: scan sent and command received times (s) and the events."""
    ep = f"tcp/127.0.0.1:{_free_port()}"
    tmp = tempfile.mkdtemp(prefix="goanav-s2a-")
    out = {name: {svc: os.path.join(tmp, f"{name}-{svc}.json") for svc in ("tracking", "planner")}
           for name in roots}
    probe_stages.install()
    probe_stages.EVENTS.clear()
    sent: dict[str, dict[int, float]] = {name: {} for name in roots}
    got: dict[str, dict[int, float]] = {name: {} for name in roots}
    obstacles = [(30.0, 31.0, 3.0), (36.0, 28.0, 2.0), (24.0, 38.0, 2.5)]
    # a checkout from before packed arrays (shared/packed.py) reads scans as lists only
    lists = {name: not (root / "shared" / "packed.py").exists() for name, root in roots.items()}
    cmd_bytes = len(codec.encode(m.VelocityCommand(stamp=0.1, seq=1, planner="goa")))
    floor = Floor(ep, len(codec.encode(_scan(1, 10.0, 10.0, obstacles))), cmd_bytes)
    with _router(ep, router_process):
        procs = [p for name, root in roots.items() for p in _start(root, ep, out[name], name)]
        try:
            if not floor.start():
                return {"error": "the hop floor's echo did not answer within 60 s"}
            with ZenohBus(build_config(client_settings(ep)), name="bench-world") as bus:
                for name in roots:
                    bus.subscribe(CMD, lambda c, g=got[name]: g.setdefault(c.seq, time.perf_counter()),
                                  robot=name, depth=1000)
                target = m.Target(stamp=0.0, seq=0, x=90.0, y=90.0, tolerance=2.0)
                x, y = 10.0, 10.0
                deadline = time.monotonic() + 300     # start-up (a first run compiles): step 0 answered
                while not all(0 in g for g in got.values()) and time.monotonic() < deadline:
                    _clock(bus, 0)
                    for name in roots:
                        _step(bus, name, 0, x, y, target, obstacles, lists[name])
                    bus.spin(duration=0.3, until=lambda: all(0 in g for g in got.values()))
                if not all(0 in g for g in got.values()):
                    return {"error": "no command from the services within 300 s"}
                names = list(roots)
                for k in range(1, n + 1):
                    _clock(bus, k)
                    for name in (names if k % 2 else names[::-1]):
                        sent[name][k] = _step(bus, name, k, x, y, target, obstacles,
                                              lists[name])
                        end = time.monotonic() + 5
                        g = got[name]
                        bus.spin(until=lambda: k in g or time.monotonic() > end, poll=0.0005)
                    floor.ping(k)                     # the floor, under the same load
                    x, y = x + 0.05, y + 0.05
        finally:
            floor.close()
            _stop(procs)
    runs = {}
    for name in roots:
        events = {"bench": list(probe_stages.EVENTS)}
        for svc, path in out[name].items():
            try:
                with open(path) as f:
                    events[svc] = json.load(f)
            except (OSError, ValueError):
                events[svc] = []
        runs[name] = {"robot": name, "sent": sent[name], "got": got[name], "events": events,
                      "floor": {"out": floor.out, "back": floor.back}}
    return runs


def _clock(bus, k: int) -> None:
    bus.publish(CLOCK, m.Clock(stamp=k * 0.1, seq=k, dt=0.1, mode="lockstep"))


def _step(bus, robot, k, x, y, target, obstacles, lists: bool = False) -> float:
    bus.publish(TARGET, target.model_copy(update={"stamp": k * 0.1, "seq": k}), robot=robot)
    bus.publish(ODOM, m.Odometry(stamp=k * 0.1, seq=k, x=x, y=y, radius=1.5, max_speed=5.0,
                                 dt=0.1, geofence=m.Bounds(xmin=0, xmax=100, ymin=0, ymax=100)),
                robot=robot)
    scan = _scan(k, x, y, obstacles)
    t = time.perf_counter()
    if lists:                  # the codec of before: msgpack walking the message's lists
        probe_stages.mark("encode")
        payload = msgpack.packb(scan, use_bin_type=True, default=codec._plain)
        probe_stages.mark("encoded")
        bus.publisher(SCAN, robot).put_bytes(payload)
    else:
        bus.publish(SCAN, scan, robot=robot)
    return t


# ------------------------------------------------------------------ stage breakdown
class _Line:
    """One process's events, searched forward in time."""

    def __init__(self, events: list) -> None:
        self.ev = sorted((float(t), s, k) for t, s, k in events)
        self.t = np.array([e[0] for e in self.ev])

    def first(self, stage: str, after: float, key: str | None = None) -> float | None:
        i = int(np.searchsorted(self.t, after, side="left"))
        for t, s, k in self.ev[i:]:
            if s == stage and (key is None or k == key):
                return t
        return None


# (stage name, process, event, topic of its key or None) in path order; each stage ends at its event, found
# as the first such event after the previous stage's end. A hop runs from the end of the
# msgpack encoding to the receiver's Zenoh callback: it includes the publisher's put call
# up to the send (a put call may return after the receiver has the sample: put_calls).
PATH = [("scan encode (bench)", "bench", "encoded", None),
        ("hop scan -> tracking", "tracking", "rx", SCAN),
        ("tracking queue wait", "tracking", "dispatch", SCAN),
        ("tracking msgpack", "tracking", "unpacked", None),
        ("tracking validate", "tracking", "decoded", None),
        ("tracking shell before step", "tracking", "step", None),
        ("tracker step (core)", "tracking", "stepped", None),
        ("tracking before encode", "tracking", "encode", None),
        ("obstacles encode", "tracking", "encoded", None),
        ("hop obstacles -> planner", "planner", "rx", OBSTACLES),
        ("planner queue wait", "planner", "dispatch", OBSTACLES),
        ("planner msgpack", "planner", "unpacked", None),
        ("planner validate", "planner", "decoded", None),
        ("planner shell before plan", "planner", "plan", None),
        ("plan (core)", "planner", "planned", None),
        ("planner shell before guard", "planner", "guard", None),
        ("command guard (for_base)", "planner", "guarded", None),
        ("planner shell after guard", "planner", "encode", None),
        ("cmd encode", "planner", "encoded", None),
        ("hop cmd -> bench", "bench", "rx", CMD),
        ("bench queue + decode", "bench", "cmd", None)]


CORES = ("tracker step (core)", "plan (core)")
PATH_ONLY = "message path (total - the two cores)"


def stages(run: dict) -> dict[str, list[float]]:
    """Per stage, its duration in each step whose every stage was found (s)."""
    robot = run.get("robot", DEFAULT_ROBOT)
    ev = dict(run["events"])
    ev["bench"] = ev["bench"] + [[t, "cmd", ""] for t in run["got"].values()]
    lines = {p: _Line(e) for p, e in ev.items()}
    out: dict[str, list[float]] = {name: [] for name, *_ in PATH}
    out[PATH_ONLY] = []
    for k, t0 in run["sent"].items():
        if k not in run["got"]:
            continue
        t, row = t0, []
        for name, proc, stage, topic in PATH:
            nxt = lines[proc].first(stage, t, None if topic is None else topic.key(robot))
            if nxt is None or nxt > run["got"][k]:
                break
            row.append(nxt - t)
            t = nxt
        if len(row) == len(PATH):
            for (name, *_), d in zip(PATH, row):
                out[name].append(d)
            out[PATH_ONLY].append(sum(row) - sum(d for (name, *_), d in zip(PATH, row)
                                                  if name in CORES))
    return out


def side_work(run: dict) -> dict[str, list[float]]:
    """Off the path, per step: each put call (encoded -> put returned) and each other
    handler run (dispatch -> handled, topics other than scan / obstacles) in the step, s."""
    robot = run.get("robot", DEFAULT_ROBOT)
    path_keys = {SCAN.key(robot), OBSTACLES.key(robot)}
    out: dict[str, list[float]] = {}
    for proc, events in run["events"].items():
        # the bench's events of the other robots' steps are theirs
        ev = sorted((float(t), s, k) for t, s, k in events
                    if k.count("/") < 2 or k.split("/")[1] == robot)
        enc = disp = None
        for t, s, k in ev:
            if s == "encoded":
                enc = t
            elif s == "put" and enc is not None:
                out.setdefault(f"{proc}: put call {k.rsplit('/', 1)[-1]}", []).append(t - enc)
                enc = None
            elif s == "dispatch":
                disp = (t, k)
            elif s == "handled" and disp is not None and disp[1] == k and k not in path_keys:
                out.setdefault(f"{proc}: handler {k.rsplit('/', 1)[-1]}", []).append(t - disp[0])
                disp = None
    return out


def figures(runs: list[dict]) -> dict:
    lat = [r["got"][k] - r["sent"][k] for r in runs for k in r["sent"] if k in r["got"]]
    st: dict[str, list[float]] = {}
    for r in runs:
        for name, ds in stages(r).items():
            st.setdefault(name, []).extend(ds)
    side: dict[str, list[float]] = {}
    for r in runs:
        for name, ds in side_work(r).items():
            side.setdefault(name, []).extend(ds)
    sent = sum(len(r["sent"]) for r in runs)
    floor = {f"bare zenoh hop, {n} ({w})": summary(np.array(
        [d for r in runs for d in r.get("floor", {}).get(side, [])]), "ms")
        for side, n, w in (("out", "scan size", "bench -> echo"),
                           ("back", "command size", "echo -> bench"))}
    return {"scan_to_cmd_ms": summary(np.array(lat), "ms"), "steps_answered": len(lat),
            "steps_sent": sent, "floor_ms": floor,
            "stages_ms": {name: summary(np.array(ds), "ms") for name, ds in st.items()},
            "side_ms": {name: summary(np.array(ds), "ms") for name, ds in sorted(side.items())}}


def run(quick: bool = False, rounds: int | None = None) -> dict:
    n = 100 if quick else 400
    base = os.environ.get("GOANAV_BENCH_BASELINE")
    own = os.environ.get("GOANAV_BENCH_ROUTER", "process") != "inline"
    calls = 300 if quick else 2000
    if not base:
        r = episode({DEFAULT_ROBOT: ROOT}, n, own)
        if "error" in r:
            return r
        from .codec_costs import costs
        return {**figures([r[DEFAULT_ROBOT]]), "codec_us": costs(calls)}
    trees = {"old": Path(base).resolve(), "new": ROOT}
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for _ in range(rounds or (1 if quick else 2)):
        r = episode(trees, n, own)
        if "error" in r:
            return r
        for name in trees:
            runs[name].append(r[name])
    out = {name: figures(rs) for name, rs in runs.items()}
    o, w = out["old"]["scan_to_cmd_ms"], out["new"]["scan_to_cmd_ms"]
    out["ratio_old_over_new"] = {"p50": o["p50"] / w["p50"], "p99": o["p99"] / w["p99"]}
    got = old_new_runs((ROOT / "tests" / "bench" / "codec_costs.py").read_text(), [str(calls)])
    for name, rs in got.items():                  # medians over the alternating rounds
        out[name]["codec_us"] = {msg: {f: float(np.median([r[msg][f] for r in rs]))
                                       for f in rs[0][msg]} for msg in rs[0]}
    return out


def print_stages(fig: dict) -> None:
    rows = fig.get("stages_ms", {})
    print(f"{'stage':34s} {'p50 ms':>8s} {'p99 ms':>8s}")
    for name, s in rows.items():
        print(f"{name:34s} {s['p50']:8.3f} {s['p99']:8.3f}")
    lat = fig["scan_to_cmd_ms"]
    print(f"{'scan -> cmd (total)':34s} {lat['p50']:8.3f} {lat['p99']:8.3f}")
    print("a hop's floor, the same run:")
    for name, s in fig.get("floor_ms", {}).items():
        print(f"  {name:44s} {s['p50']:8.3f} {s['p99']:8.3f}  (n={s['n']})")
    print("off the path:")
    for name, s in fig.get("side_ms", {}).items():
        print(f"  {name:32s} {s['p50']:8.3f} {s['p99']:8.3f}  (n={s['n']})")
    print(f"codec in one process (p50 us): {'bytes':>7s} {'encode':>8s} {'decode':>8s}")
    for name, c in fig.get("codec_us", {}).items():
        print(f"  {name:44s} {c['bytes']:7.0f} {c['encode_us']:8.1f} {c['decode_us']:8.1f}")


if __name__ == "__main__":
    rounds = int(sys.argv[sys.argv.index("--rounds") + 1]) if "--rounds" in sys.argv else None
    res = run(quick="--quick" in sys.argv, rounds=rounds)
    if "error" in res:
        print(res)
    for name in ("old", "new") if "old" in res else ("",):
        fig = res[name] if name else res
        if "scan_to_cmd_ms" in fig:
            print(f"== {name or 'this checkout'}")
            print_stages(fig)
    if "ratio_old_over_new" in res:
        print("ratio old/new:", res["ratio_old_over_new"])
