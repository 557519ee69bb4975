"""``goanav play``: republish a recording's goanav channels on Zenoh.

    goanav play run.mcap                          # at the recorded pace
    goanav play run.mcap --rate 2                 # twice as fast (0: as fast as possible)
    goanav play run.mcap --replace planner        # leave out what the live planner makes

Messages go out in log-time order, each at ``(log_time - first) / rate`` wall s after the
start, with the payload bytes exactly as recorded, on the recorded topic and robot
(channel metadata). ``--replace`` names processes of the graph (deploy/graph.yaml):
their output topics are left out, except that a topic another process also writes
(events) keeps the messages whose ``source`` is not a replaced service. The Foxglove
channels of a recording are not played (run ``goanav view`` beside it to watch).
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


def play(bus: Bus, path: str, rate: float = 1.0, keep: core.PlayFilter | None = None,
         stop: threading.Event | None = None, clock=time.monotonic, sleep=time.sleep) -> core.Counts:
    """Publish the recording on ``bus``; returns what was played and left out."""
    keep = keep or core.PlayFilter()
    stop = stop or threading.Event()
    counts = core.Counts()
    start, t0 = clock(), None
    for name, robot, key, log_time, payload in read_channels(path):
        if stop.is_set():
            break
        if not keep.keeps(name, payload):
            counts.add(key, "left_out")
            continue
        if t0 is None:
            t0 = log_time
        due = start + core.wall_offsets([t0, log_time], rate)[1]
        while not stop.is_set() and (left := due - clock()) > 0:
            sleep(min(left, 0.1))
        bus.publisher(TOPICS[name], robot).put_bytes(payload)
        counts.add(key)
    return counts


def run(path: str, router: str, rate: float, replace: list[str], graph: str | None = None,
        out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> int:
    """The command: exit 0 after playing, 2 on a bad file or --replace, 1 without a router."""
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
            counts = play(bus, path, rate, keep, stop)
        except ValueError as exc:
            err.write(f"goanav play: {exc}\n")
            return 2
    out.write(json.dumps(counts.as_dict()) + "\n")
    return 0
