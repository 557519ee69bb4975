"""Stage timestamps of the sense-to-act path, for the bench only (never in production).

``python -m tests.bench.probe_stages OUT.json run tracking --router ...`` runs a service
(the ``goanav`` command line after OUT.json) with its Bus, codec and core wrapped so that
every stage of a message's way through the process is timestamped, and writes the events
to OUT.json when the service stops. :func:`install` does the same in the calling process
(the bench's own world side).

Timestamps are ``time.perf_counter()``: CLOCK_MONOTONIC on Linux, one clock for every
process of the machine, so events of several processes can be put on one time line.

Events are ``[t, stage, key]`` with stage one of
``rx`` (the Zenoh callback enqueues a payload; its thread then holds the GIL),
``dispatch`` (the service thread takes it from the queue),
``unpacked`` (msgpack done), ``decoded`` (model validation done),
``handled`` (the handler returned), ``encode`` / ``encoded`` / ``put`` (a publication:
start, msgpack done, handed to Zenoh), ``step`` / ``stepped`` (the tracker's core),
``plan`` / ``planned`` (the planner's core), ``guard`` / ``guarded`` (its command guard).
"""
from __future__ import annotations

import json
import sys
import time
from typing import Any

EVENTS: list[tuple[float, str, str]] = []
_now = time.perf_counter


def _mark(stage: str, key: str = "") -> None:
    EVENTS.append((_now(), stage, key))


mark = _mark    # for a bench that encodes by hand (the earlier codec's form)


def install(service: str | None = None) -> None:
    """Wrap the Bus and the codec of this process, and the core of ``service``
    (tracking, planner; None: no core) (idempotent)."""
    from shared import bus as _bus
    from shared import codec as _codec

    if getattr(_bus.Bus, "_probed", False):
        return
    _bus.Bus._probed = True

    enqueue, dispatch = _bus.Bus._enqueue, _bus.Bus._dispatch

    def _enqueue(self, sub, payload):
        _mark("rx", sub.key)
        enqueue(self, sub, payload)

    def _dispatch(self, sub, payload):
        _mark("dispatch", sub.key)
        dispatch(self, sub, payload)
        _mark("handled", sub.key)

    _bus.Bus._enqueue, _bus.Bus._dispatch = _enqueue, _dispatch

    class _Msgpack:                      # codec's msgpack, with the unpack timed
        def __getattr__(self, name: str) -> Any:
            return getattr(_msgpack, name)

        @staticmethod
        def unpackb(*a: Any, **kw: Any) -> Any:
            out = _msgpack.unpackb(*a, **kw)
            _mark("unpacked")
            return out

    import msgpack as _msgpack
    _codec.msgpack = _Msgpack()
    decode = _codec.decode

    def _decode(topic, payload):
        msg = decode(topic, payload)
        _mark("decoded", topic.name)
        return msg

    _codec.decode = _decode
    put_bytes = _bus.Publisher.put_bytes
    encode = _codec.encode

    def _encode(msg):
        _mark("encode")
        out = encode(msg)
        _mark("encoded")
        return out

    def _put_bytes(self, payload, attachment=None):
        put_bytes(self, payload, attachment)
        _mark("put", self.key)

    _codec.encode = _encode
    _bus.Publisher.put_bytes = _put_bytes
    if service == "tracking":
        _wrap_tracker()
    elif service == "planner":
        _wrap_planner()


def _wrap_tracker() -> None:
    """Time the tracker's step."""
    from services.tracking import core as tcore

    step = tcore.TrackingCore.step

    def _step(self, scan):
        _mark("step")
        try:
            return step(self, scan)
        finally:
            _mark("stepped")

    tcore.TrackingCore.step = _step


def _wrap_planner() -> None:
    """Time the planner's plan (every planner the shell makes) and the command guard
    (``for_base``, as the shell calls it)."""
    from services.planner import shell as pshell

    for_base = pshell.for_base

    def _for_base(*a, **kw):
        _mark("guard")
        try:
            return for_base(*a, **kw)
        finally:
            _mark("guarded")

    pshell.for_base = _for_base

    make = pshell.make_planner

    def _make(name, settings):
        planner = make(name, settings)
        plan = planner.plan

        def timed(*a, **kw):
            _mark("plan")
            try:
                return plan(*a, **kw)
            finally:
                _mark("planned")

        planner.plan = timed
        return planner

    pshell.make_planner = _make


def dump(path: str) -> None:
    with open(path, "w") as f:
        json.dump(EVENTS, f)


def main(argv: list[str]) -> int:
    out, rest = argv[0], argv[1:]
    install(next((s for s in ("tracking", "planner") if s in rest), None))
    from services.cli import main as cli_main

    try:
        return cli_main(rest)
    finally:
        dump(out)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
