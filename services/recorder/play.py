"""``goanav play``: republish a recording's goanav channels on Zenoh.

    goanav play run.mcap                          # at the recorded pace
    goanav play run.mcap --rate 2                 # twice as fast (0: as fast as possible)
    goanav play run.mcap --replace planner        # leave out what the live planner makes
    goanav play run.mcap --replace planner --lockstep   # step by step with the live planner

Messages go out in log-time order, each at ``(log_time - first) / rate`` wall s after the
start, with the payload bytes exactly as recorded, on the recorded topic and robot
(channel metadata). ``--replace`` names processes of the graph (deploy/graph.yaml):
their output topics are left out, except that a topic another process also writes
(events) keeps the messages whose ``source`` is not a replaced service. The Foxglove
channels of a recording are not played (run ``goanav view`` beside it to watch).

``--lockstep`` paces by world steps instead of the wall clock: before the first message
of step k+1 (by seq) it waits until the live replacement has published its outputs of
step k (the left-out topics' seq), so the live service sees its inputs as in a lockstep
run, however fast or slow it is.
"""
from __future__ import annotations

import json
import sys
import threading
import time
from typing import Any, Iterable, TextIO

from shared.bus import Bus
from shared.topics import TOPICS

from . import core


def read_channels(path: str) -> Any:
    """An iterator of (topic name, robot, key, log_time ns, payload) over the goanav
    channels of ``path``, in log-time order; ValueError naming the file if unreadable."""
    from mcap.reader import make_reader

    try:
        f = open(path, "rb")
    except OSError as exc:
        raise ValueError(f"{path}: {exc.strerror or exc}") from None

    def gen():
        with f:
            try:
                reader = make_reader(f)
                for _schema, ch, msg in reader.iter_messages(log_time_order=True):
                    name = ch.metadata.get(core.META_TOPIC)
                    if ch.message_encoding != core.MESSAGE_ENCODING or name not in TOPICS:
                        continue
                    yield name, ch.metadata.get(core.META_ROBOT) or "r1", ch.topic, msg.log_time, msg.data
            except Exception as exc:  # mcap raises several types on a bad file
                raise ValueError(f"{path}: not a readable MCAP file ({type(exc).__name__}: {exc})") from None

    return gen()


def graph_filter(replace: Iterable[str], graph_path: str | None = None) -> core.PlayFilter:
    """The PlayFilter of ``replace`` against the process graph."""
    from services.launcher.graph import load_graph

    graph = load_graph(graph_path) if graph_path else load_graph()
    procs = [p for p in graph.processes if p.outputs]
    return core.play_filter({p.name: p.outputs for p in procs}, replace,
                            {p.name: p.service for p in procs})


def step_gate(bus: Bus, path: str, keep: core.PlayFilter) -> core.StepGate:
    """The StepGate of ``path`` for the topics ``keep`` leaves out whole; subscribes to
    them on ``bus`` to see the live service's outputs."""
    recorded: dict[str, list[int]] = {}
    robots: dict[str, tuple[str, str]] = {}
    for name, robot, key, _t, payload in read_channels(path):
        if name in keep.drop_topics:
            seq = core.seq_of(payload)
            if seq is not None and seq >= 0:
                recorded.setdefault(key, []).append(seq)
                robots[key] = (name, robot)
    gate = core.StepGate(recorded)
    for key, (name, robot) in robots.items():
        bus.subscribe(TOPICS[name], lambda b, key=key: gate.on_live(key, core.seq_of(b)),
                      robot=robot, raw=True, depth=100_000)
    return gate


def play(bus: Bus, path: str, rate: float = 1.0, keep: core.PlayFilter | None = None,
         stop: threading.Event | None = None, lockstep: bool = False, step_timeout_s: float = 10.0,
         clock=time.monotonic, sleep=time.sleep) -> core.Counts:
    """Publish the recording on ``bus``; returns what was played and left out (and, in
    lockstep, the steps whose live outputs did not come in time: ``timeouts``).

    ``lockstep``: no wall pacing; before the first message of each world step (by seq:
    the recorded order of the keys within a step is the recorder's, not the publishers'),
    wait (spinning ``bus``, at most ``step_timeout_s``) until the live replacements have
    made the left-out outputs of the steps before it, so that they see their inputs step
    by step as in a lockstep run."""
    keep = keep or core.PlayFilter()
    stop = stop or threading.Event()
    counts = core.Counts()
    gate = step_gate(bus, path, keep) if lockstep else None
    start, t0, step = clock(), None, -1

    def wait_for(step: int | None) -> None:
        end = clock() + step_timeout_s
        bus.spin(until=lambda: stop.is_set() or not gate.missing(step) or clock() > end)
        if gate.missing(step):
            counts.timeouts += 1

    for name, robot, key, log_time, payload in read_channels(path):
        if stop.is_set():
            break
        if not keep.keeps(name, payload):
            counts.add(key, "left_out")
            continue
        if gate is not None:
            seq = core.seq_of(payload)
            if seq is not None and seq > step:       # the first message of a new step
                wait_for(seq)
                step = seq
        else:
            t0 = log_time if t0 is None else t0
            due = start + core.wall_offsets([t0, log_time], rate)[1]
            while not stop.is_set() and (left := due - clock()) > 0:
                sleep(min(left, 0.1))
        bus.publisher(TOPICS[name], robot).put_bytes(payload)
        counts.add(key)
    if gate is not None and not stop.is_set():
        wait_for(None)
    return counts


def run(path: str, router: str, rate: float, replace: list[str], graph: str | None = None,
        lockstep: bool = False, out: TextIO | None = None, err: TextIO | None = None) -> int:
    """The command: exit 0 after playing, 2 on a bad file or --replace, 1 without a router."""
    out, err = out or sys.stdout, err or sys.stderr
    from shared.bus import ZenohBus
    from shared.node import install_stop_signals
    from shared.zconfig import build_config, client_settings

    try:
        keep = graph_filter(replace, graph)
        next(iter(read_channels(path)), None)  # fail early on a bad file
    except ValueError as exc:
        err.write(f"goanav play: {exc}\n")
        return 2
    stop = threading.Event()
    install_stop_signals(stop)
    try:
        bus = ZenohBus(build_config(client_settings(router)), name="play")
    except Exception as exc:  # zenoh raises its own error types
        err.write(f"goanav play: cannot connect to the router at {router}: {exc}\n")
        return 1
    with bus:
        try:
            counts = play(bus, path, rate, keep, stop, lockstep=lockstep)
        except ValueError as exc:
            err.write(f"goanav play: {exc}\n")
            return 2
    out.write(json.dumps(counts.as_dict()) + "\n")
    return 0
