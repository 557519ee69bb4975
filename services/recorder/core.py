"""Recording and playing goanav topics in MCAP: the pure parts (no I/O, no clock).

A recording holds one MCAP channel per recorded key (``goanav/r1/scan``, ...): message
encoding ``msgpack`` (the payloads exactly as they travelled), a ``jsonschema`` schema
(the JSON Schema of the topic's pydantic model) and channel metadata naming the registry
topic, the robot and the schema version. Each message's ``log_time`` is the wall time
(ns since the Unix epoch) at which the recorder received it; its ``publish_time`` is the
message's own ``stamp`` (simulation time, ns): the time of the data at its publisher.
Beside them, the Foxglove-schema channels of the view (``/world``, ``/scan``, ...).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import msgpack

from shared.topics import TOPICS, Topic

MESSAGE_ENCODING = "msgpack"
SCHEMA_ENCODING = "jsonschema"
META_TOPIC = "goanav_topic"       # channel metadata: registry topic name
META_ROBOT = "robot"
META_VERSION = "schema_version"


class PlayError(ValueError):
    """A recording or a --replace that cannot be played (names what is wrong)."""


def schema_name(topic: Topic) -> str:
    return f"goanav.{topic.model.__name__}"


def schema_data(topic: Topic) -> bytes:
    """The JSON Schema of the topic's model, as bytes."""
    schema = topic.model.model_json_schema()
    schema.setdefault("title", topic.model.__name__)
    return json.dumps(schema, sort_keys=True).encode()


def channel_metadata(topic: Topic, robot: str) -> dict[str, str]:
    return {META_TOPIC: topic.name, META_ROBOT: robot, META_VERSION: str(topic.schema_version)}


def select_topics(names: Iterable[str] | None) -> list[Topic]:
    """The registry topics named (every topic when ``names`` is empty or None);
    ValueError naming an unknown one."""
    names = [n for n in (names or []) if n]
    if not names:
        return list(TOPICS.values())
    bad = [n for n in names if n not in TOPICS]
    if bad:
        raise ValueError(f"unknown topics {bad} (known: {', '.join(TOPICS)})")
    return [TOPICS[n] for n in dict.fromkeys(names)]


def stamp_ns(payload: bytes) -> int | None:
    """The ``stamp`` (simulation s) of a msgpack message as ns; None when unreadable."""
    try:
        obj = msgpack.unpackb(payload, raw=False)
        t = float(obj["stamp"])
    except Exception:
        return None
    return int(round(t * 1e9)) if math.isfinite(t) and t >= 0 else None


def seq_of(payload: bytes) -> int | None:
    """The ``seq`` (world step) of a msgpack message, or None."""
    try:
        obj = msgpack.unpackb(payload, raw=False)
        seq = obj.get("seq") if isinstance(obj, dict) else None
    except Exception:
        return None
    return seq if isinstance(seq, int) and not isinstance(seq, bool) else None


def source_of(payload: bytes) -> str | None:
    """The ``source`` field of a msgpack message (events), or None."""
    try:
        obj = msgpack.unpackb(payload, raw=False)
        src = obj.get("source") if isinstance(obj, dict) else None
    except Exception:
        return None
    return src if isinstance(src, str) else None


# ------------------------------------------------------------------ play
@dataclass(frozen=True)
class PlayFilter:
    """What ``goanav play --replace`` leaves out: whole topics produced only by replaced
    services, and on topics shared with other producers (events) the messages whose
    ``source`` is a replaced service."""

    drop_topics: frozenset[str] = frozenset()
    drop_sources: frozenset[str] = frozenset()
    shared_topics: frozenset[str] = frozenset()

    def keeps(self, topic: str, payload: bytes) -> bool:
        if topic in self.drop_topics:
            return False
        if topic in self.shared_topics and self.drop_sources:
            return source_of(payload) not in self.drop_sources
        return True


def play_filter(outputs: Mapping[str, Iterable[str]], replace: Iterable[str],
                aliases: Mapping[str, str] | None = None) -> PlayFilter:
    """The filter for ``replace`` (process names of the graph, or their service names).

    ``outputs``: process name -> topics it writes (deploy/graph.yaml); ``aliases``: process
    name -> service name. PlayError naming an unknown service."""
    aliases = dict(aliases or {})
    by_name = {**{svc: proc for proc, svc in aliases.items()}, **{p: p for p in outputs}}
    chosen = []
    for name in (r.strip() for r in replace):
        if not name:
            continue
        if name not in by_name:
            raise PlayError(f"--replace: unknown service {name!r} (known: {', '.join(sorted(by_name))})")
        chosen.append(by_name[name])
    replaced = {t for p in chosen for t in outputs[p]}
    kept = {t for p, ts in outputs.items() if p not in chosen for t in ts}
    sources = {p for p in chosen} | {aliases.get(p, p) for p in chosen}
    return PlayFilter(drop_topics=frozenset(replaced - kept),
                      drop_sources=frozenset(sources) if replaced & kept else frozenset(),
                      shared_topics=frozenset(replaced & kept))


class StepGate:
    """Lockstep play: before the first message of world step ``s``, every
    left-out output recorded for the steps before ``s`` must have its live counterpart
    (a message on that key with a seq at least as new)."""

    def __init__(self, recorded: Mapping[str, Iterable[int]]):
        self.recorded = {key: sorted(set(seqs)) for key, seqs in recorded.items() if seqs}
        self.live: dict[str, int] = {}

    def on_live(self, key: str, seq: int | None) -> None:
        if seq is not None and seq > self.live.get(key, -2):
            self.live[key] = seq

    def missing(self, step: int | None) -> dict[str, int]:
        """key -> the newest recorded seq before ``step`` (None: any step) not yet matched live."""
        out = {}
        for key, seqs in self.recorded.items():
            before = [q for q in seqs if step is None or q < step]
            if before and self.live.get(key, -2) < before[-1]:
                out[key] = before[-1]
        return out


def wall_offsets(log_times_ns: list[int], rate: float) -> list[float]:
    """Wall s after the start at which each message is due, at ``rate`` times the
    recorded pace (0 or inf: as fast as possible, every offset 0)."""
    if not log_times_ns:
        return []
    if rate <= 0 or math.isinf(rate):
        return [0.0] * len(log_times_ns)
    t0 = log_times_ns[0]
    return [max(0.0, (t - t0) / 1e9 / rate) for t in log_times_ns]


@dataclass
class Counts:
    """Messages per key: recorded or played, and left out; lockstep steps whose live
    outputs did not come in time."""

    by_key: dict[str, int] = field(default_factory=dict)
    left_out: dict[str, int] = field(default_factory=dict)
    timeouts: int = 0

    def add(self, key: str, into: str = "by_key") -> None:
        d = getattr(self, into)
        d[key] = d.get(key, 0) + 1

    def as_dict(self) -> dict[str, Any]:
        return {"messages": dict(sorted(self.by_key.items())), "left_out": dict(sorted(self.left_out.items())),
                "total": sum(self.by_key.values()), "step_timeouts": self.timeouts}
