"""A minimal Foxglove WebSocket protocol client for tests (the `websockets` package):
handshake with the SDK's subprotocol, read the advertised channels, subscribe, and decode
binary message frames (opcode 1: subscription id u32, log time u64, payload), protobuf
payloads with the FileDescriptorSet the server advertised."""
from __future__ import annotations

import base64
import json
import struct
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def protobuf_class(schema_name: str, fds_bytes: bytes) -> type:
    """The message class of ``schema_name`` from a serialised FileDescriptorSet."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(fds_bytes)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def decoder(channel: dict[str, Any]):
    """bytes -> decoded message (protobuf object or JSON dict) for an advertised channel."""
    if channel["encoding"] == "json":
        return lambda b: json.loads(b)
    cls = protobuf_class(channel["schemaName"], base64.b64decode(channel["schema"]))
    return cls.FromString


async def collect(url: str, topics: set[str], want: int, timeout_s: float,
                  on_subscribed=None) -> tuple[str, dict[str, list[Any]]]:
    """Connect, subscribe to ``topics`` once advertised, gather decoded messages until each
    topic has ``want`` of them or ``timeout_s`` passes. Returns (subprotocol, messages)."""
    import asyncio

    import websockets

    got: dict[str, list[Any]] = {t: [] for t in topics}
    subs: dict[int, tuple[str, Any]] = {}
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None) as ws:
        loop = asyncio.get_running_loop()
        end = loop.time() + timeout_s
        while loop.time() < end and not all(len(v) >= want for v in got.values()):
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.01, end - loop.time()))
            except asyncio.TimeoutError:
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    new = []
                    for ch in msg["channels"]:
                        if ch["topic"] in topics and ch["topic"] not in [t for t, _ in subs.values()]:
                            sid = len(subs) + 1
                            subs[sid] = (ch["topic"], decoder(ch))
                            new.append({"id": sid, "channelId": ch["id"]})
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                        if on_subscribed is not None and len(subs) == len(topics):
                            on_subscribed()
                continue
            if frame[0] == 1:
                sid, _log_time = struct.unpack_from("<IQ", frame, 1)
                topic, dec = subs[sid]
                got[topic].append(dec(frame[13:]))
        return ws.subprotocol, got
