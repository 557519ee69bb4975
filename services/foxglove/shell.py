"""View shell: the system's topics in, a Foxglove WebSocket server out (foxglove-sdk).

    goanav view                      # ws://127.0.0.1:8765, robot r1
    goanav view --port 8766 --router tcp/127.0.0.1:7447
    goanav up --scenario deploy/scenarios/static30.yaml --view

Subscribes to truth, odometry, scan, obstacles, plan_debug and cmd (a viewer may read the
truth); converts each message with :class:`services.foxglove.core.ViewCore` and logs the
result on foxglove-sdk channels of its own :class:`foxglove.Context`, served on
``host:port`` (loopback by default). Open it in the Foxglove app with "Open connection"
-> ``ws://127.0.0.1:PORT`` (docs/view.md). Messages that cannot be converted are counted
(Bus handler errors), never fatal.
"""
from __future__ import annotations

import logging
import threading
import time
from typing import Any, ClassVar

from pydantic import Field

from shared.bus import Bus
from shared.log import setup_logging
from shared.node import install_stop_signals, open_bus, run_node
from shared.settings import ServiceSettings
from shared.topics import TOPICS

from .core import CHANNEL_TYPES, HANDLERS, Out, ViewCore, encode, schema_of

log = logging.getLogger("goanav.view")


class Settings(ServiceSettings):
    """Settings of the view service."""

    service: ClassVar[str] = "view"

    host: str = Field("127.0.0.1", description="address the WebSocket server binds to (loopback by default)")
    port: int = Field(8765, ge=0, le=65535, description="WebSocket port (0: any free port, logged)")
    server_name: str = Field("goanav", description="server name shown by the Foxglove app")
    depth: int = Field(8, ge=1, description="pending messages kept per topic (the view shows the newest)")


class FoxgloveSink:
    """foxglove-sdk channels of one Context: every channel of the view from the start
    (so a client sees them advertised before any data), others made on first use."""

    def __init__(self, context: Any):
        import foxglove

        self._fg = foxglove
        self.context = context
        self.channels: dict[str, Any] = {}
        self.logged: dict[str, int] = {}
        for name, kind in CHANNEL_TYPES.items():
            self._channel(name, kind)

    def _channel(self, name: str, msg: Any) -> Any:
        ch = self.channels.get(name)
        if ch is None:
            enc, sname, senc, data = schema_of(msg)
            ch = self._fg.Channel(name, message_encoding=enc, context=self.context,
                                  schema=self._fg.Schema(name=sname, encoding=senc, data=data))
            self.channels[name] = ch
        return ch

    def write(self, outputs: list[Out], log_time_ns: int | None = None) -> None:
        for name, msg in outputs:
            self._channel(name, msg).log(encode(msg), log_time=log_time_ns)
            self.logged[name] = self.logged.get(name, 0) + 1


class ViewNode:
    """Subscribes the view's topics on ``bus`` and logs their conversion to ``sink``."""

    def __init__(self, bus: Bus, sink: Any, core: ViewCore | None = None, depth: int = 8):
        self.bus, self.sink = bus, sink
        self.core = core or ViewCore()
        for name, fn in HANDLERS.items():
            bus.subscribe(TOPICS[name], lambda msg, fn=fn: self.sink.write(fn(self.core, msg)),
                          depth=depth)

    def health_extra(self) -> dict[str, Any]:
        return {"logged": dict(self.sink.logged)}


def start_server(settings: Settings) -> tuple[Any, Any]:
    """(server, context): a foxglove-sdk WebSocket server on its own Context."""
    import foxglove

    ctx = foxglove.Context()
    server = foxglove.start_server(name=settings.server_name, host=settings.host,
                                   port=settings.port, context=ctx)
    return server, ctx


def main(settings: Settings, stop: threading.Event | None = None,
         started: threading.Event | None = None, info: dict | None = None) -> int:
    """Run the view until ``stop`` (or SIGINT / SIGTERM). Exit codes: 0 fine, 1 no Zenoh
    session or the port cannot be bound. ``info`` (tests) receives the bound ``port``."""
    setup_logging("view", settings.log_level)
    stop = stop if stop is not None else threading.Event()
    install_stop_signals(stop)
    try:
        server, ctx = start_server(settings)
    except Exception as exc:  # the sdk raises its own error types (address in use, ...)
        print(f"view: cannot serve on {settings.host}:{settings.port}: {exc}", flush=True)
        return 1
    try:
        bus = open_bus(settings, "view", log)
        if bus is None:
            return 1
        with bus:
            node = ViewNode(bus, FoxgloveSink(ctx), depth=settings.depth)
            log.info("Foxglove WebSocket server on ws://%s:%d (open it in the Foxglove app)",
                     settings.host, server.port)
            if info is not None:
                info["port"] = server.port
            if started is not None:
                started.set()
            run_node(bus, node, stop, tick_period=0.5)
    finally:
        server.stop()
        time.sleep(0.05)
    return 0
