"""Recorder shell: every topic of the registry into one MCAP file (the ``mcap`` library).

    goanav record --out run.mcap [--topics scan,odom] [--no-view]
    goanav up --scenario deploy/scenarios/static30.yaml --lockstep --record run.mcap

Subscribes raw (undecoded) to each topic's key, so the payloads are written exactly as
they travelled, one MCAP channel per key (message encoding ``msgpack``, the JSON Schema of
the topic's model, see :mod:`services.recorder.core`). With ``view`` (the default) the
Foxglove-schema channels of the live view (:mod:`services.foxglove.core`) are written
beside them, so the file opens in Foxglove's 3D panel ready. A payload the view cannot
decode is still recorded raw, and counted. The file is finished (summary, index) on
SIGINT / SIGTERM or ``stop``.
"""
from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import IO, Any, ClassVar

from pydantic import Field

from shared import codec
from shared.bus import Bus
from shared.log import setup_logging
from shared.node import install_stop_signals, open_bus, run_node
from shared.settings import ServiceSettings
from shared.topics import Topic

from . import core

log = logging.getLogger("goanav.recorder")


class Settings(ServiceSettings):
    """Settings of the recorder service."""

    service: ClassVar[str] = "recorder"

    out: str = Field("run.mcap", description="MCAP file to write")
    topics: list[str] = Field(default_factory=list, description="registry topic names to record (empty: every topic)")
    view: bool = Field(True, description="also write the Foxglove-schema channels of the live view")
    overwrite: bool = Field(False, description="replace an existing file")


class McapOut:
    """An MCAP writer with schemas and channels registered on first use."""

    def __init__(self, stream: IO[bytes]):
        from mcap.writer import Writer

        self.stream = stream
        self.writer = Writer(stream)
        self.writer.start(profile="", library="goanav")
        self._schemas: dict[tuple[str, str], int] = {}
        self._channels: dict[str, int] = {}

    def channel(self, topic: str, message_encoding: str, schema: tuple[str, str, bytes],
                metadata: dict[str, str] | None = None) -> int:
        if topic not in self._channels:
            name, enc, data = schema
            sid = self._schemas.get((name, enc))
            if sid is None:
                sid = self.writer.register_schema(name=name, encoding=enc, data=data)
                self._schemas[(name, enc)] = sid
            self._channels[topic] = self.writer.register_channel(
                topic=topic, message_encoding=message_encoding, schema_id=sid, metadata=metadata or {})
        return self._channels[topic]

    def write(self, channel_id: int, payload: bytes, log_time: int, publish_time: int, seq: int = 0) -> None:
        self.writer.add_message(channel_id=channel_id, log_time=log_time, data=payload,
                                publish_time=publish_time, sequence=seq & 0xFFFFFFFF)

    def close(self) -> None:
        self.writer.finish()
        self.stream.close()


class RecorderNode:
    """Raw subscriptions to ``topics``; each payload goes to ``out`` (and, with ``view``,
    through the view's core to its Foxglove channels). ``clock_ns``: wall time, ns."""

    def __init__(self, bus: Bus, out: McapOut, topics: list[Topic], view: bool = True,
                 clock_ns=time.time_ns):
        self.bus, self.out, self.clock_ns = bus, out, clock_ns
        self.counts = core.Counts()
        self.view = None
        if view:
            from services.foxglove.core import HANDLERS, ViewCore

            self.view, self._handlers = ViewCore(), HANDLERS
        for t in topics:
            key = t.key(bus.robot)
            cid = out.channel(key, core.MESSAGE_ENCODING,
                              (core.schema_name(t), core.SCHEMA_ENCODING, core.schema_data(t)),
                              core.channel_metadata(t, bus.robot))
            bus.subscribe(t, lambda b, t=t, key=key, cid=cid: self.on_payload(t, key, cid, b),
                          raw=True, depth=1_000_000)

    def on_payload(self, topic: Topic, key: str, cid: int, payload: bytes) -> None:
        now = self.clock_ns()
        stamp = core.stamp_ns(payload)
        seq = self.counts.by_key.get(key, 0)
        self.out.write(cid, payload, now, now if stamp is None else stamp, seq)
        self.counts.add(key)
        if self.view is not None and topic.name in self._handlers:
            try:
                msg = codec.decode(topic, payload)
            except codec.DecodeError:
                self.counts.add(key, "left_out")   # recorded raw, not shown
                return
            self._write_view(self._handlers[topic.name](self.view, msg), now,
                             now if stamp is None else stamp)

    def _write_view(self, outputs: list, log_time: int, publish_time: int) -> None:
        """The view's messages made from one goanav message, with its times."""
        from services.foxglove.core import encode, schema_of

        for name, msg in outputs:
            enc, sname, senc, data = schema_of(msg)
            cid = self.out.channel(name, enc, (sname, senc, data))
            self.out.write(cid, encode(msg), log_time, publish_time)
            self.counts.add(name)

    def health_extra(self) -> dict[str, Any]:
        return self.counts.as_dict()


def open_out(settings: Settings) -> McapOut:
    """The MCAP file of ``settings.out``; ValueError naming the problem."""
    path = Path(settings.out)
    if path.exists() and not settings.overwrite:
        raise ValueError(f"{path}: exists (--set overwrite=true to replace it)")
    if not path.parent.is_dir():
        raise ValueError(f"{path}: directory {path.parent} does not exist")
    return McapOut(open(path, "wb"))


def main(settings: Settings, stop: threading.Event | None = None,
         started: threading.Event | None = None) -> int:
    """Record until ``stop`` (or SIGINT / SIGTERM). Exit codes: 0 fine, 1 no Zenoh
    session, 2 bad settings (unknown topic, file exists, no such directory)."""
    setup_logging("recorder", settings.log_level)
    try:
        topics = core.select_topics(settings.topics)
        out = open_out(settings)
    except (ValueError, OSError) as exc:
        print(f"recorder: {exc}", flush=True)
        return 2
    stop = stop if stop is not None else threading.Event()
    install_stop_signals(stop)
    try:
        bus = open_bus(settings, "recorder", log)
        if bus is None:
            return 1
        with bus:
            node = RecorderNode(bus, out, topics, view=settings.view)
            log.info("recording %d topics to %s", len(topics), settings.out)
            if started is not None:
                started.set()
            run_node(bus, node, stop, tick_period=0.5)
            bus.drain()
        log.info("recorded %d messages to %s", node.counts.as_dict()["total"], settings.out)
    finally:
        out.close()
    return 0
