"""Health and liveliness of services, in one place.

Every service that runs through :func:`shared.node.run_node` on a :class:`~shared.bus.ZenohBus`
gets, without any code of its own:

* a queryable on ``goanav/<robot>/health/<service>`` (:data:`shared.topics.HEALTH`) that
  answers a msgpack :class:`shared.messages.Health` map: service, robot, pid, host,
  uptime_s, messages in and out per key expression, stale drops, malformed counts by
  reason, handler rejections by reason, handler and tick errors, the last error;
* a liveliness token ``goanav/<robot>/alive/<service>`` (:data:`shared.topics.ALIVE`),
  declared last (the service is "ready") and undeclared when the bus closes. A process
  killed by a signal loses its token at once; a hung one after the Zenoh lease.

A :class:`~shared.bus.MemoryBus` keeps the same counters (``bus.health()``), without Zenoh.

This module has the pure parts (:func:`build_health`, :func:`merge_status`), the server
side (:class:`HealthServer`, used by ``ZenohBus.serve_health``) and the client side
(:func:`query_status`, used by ``goanav status``).
"""
from __future__ import annotations

import logging
import os
import socket
import time
from dataclasses import dataclass
from typing import Any, Callable

from . import codec
from .messages import SCHEMA_VERSION, Health, TopicHealth
from .topics import ALIVE, HEALTH

log = logging.getLogger("goanav.health")

ExtraFn = Callable[[], dict[str, Any]]


# ------------------------------------------------------------------------- pure
def _add_counts(into: dict[str, int], counts: dict[str, int]) -> None:
    for reason, n in counts.items():
        into[reason] = into.get(reason, 0) + int(n)


def build_health(stats: dict[str, Any], *, service: str, robot: str, pid: int, host: str,
                 uptime_s: float, wall_time_s: float, loop_age_s: float | None = None,
                 extra: dict[str, Any] | None = None) -> Health:
    """A :class:`Health` from a ``BusStats.as_dict()`` snapshot (pure; times in s)."""
    topics = {key: TopicHealth(**{k: t.get(k, d) for k, d in (
        ("received", 0), ("handled", 0), ("published", 0), ("stale_dropped", 0),
        ("malformed", {}), ("rejected", {}), ("handler_errors", 0))})
        for key, t in stats.get("topics", {}).items()}
    malformed: dict[str, int] = {}
    rejected: dict[str, int] = {}
    for t in topics.values():
        _add_counts(malformed, t.malformed)
        _add_counts(rejected, t.rejected)
    return Health(
        v=SCHEMA_VERSION, service=service, robot=robot, pid=pid, host=host,
        uptime_s=max(0.0, float(uptime_s)), wall_time_s=max(0.0, float(wall_time_s)),
        loop_age_s=None if loop_age_s is None else max(0.0, float(loop_age_s)),
        messages_in=sum(t.received for t in topics.values()),
        messages_out=sum(t.published for t in topics.values()),
        stale_dropped=sum(t.stale_dropped for t in topics.values()),
        malformed=malformed, rejected=rejected,
        handler_errors=sum(t.handler_errors for t in topics.values()),
        tick_errors=int(stats.get("tick_errors", 0)),
        last_error=str(stats.get("last_error", "")), topics=topics, extra=dict(extra or {}))


def health_payload(health: Health) -> bytes:
    """msgpack bytes of ``health``; when ``extra`` cannot be encoded, it is replaced by
    ``{"error": ...}`` so that the counters still get out."""
    try:
        return codec.encode(health)
    except Exception as exc:
        safe = health.model_copy(update={"extra": {"error": f"extra not encodable: {type(exc).__name__}: {exc}"}})
        return codec.encode(safe)


@dataclass
class ServiceStatus:
    """What ``goanav status`` knows of one service instance."""

    service: str
    alive: bool
    health: Health | None = None
    error: str = ""


def merge_status(alive: list[str], replies: list[Health], errors: list[str]) -> list[ServiceStatus]:
    """One row per health reply (an instance), plus one per live service that did not
    answer, plus one per error reply; sorted by service name then pid (pure)."""
    alive_set = set(alive)
    rows = [ServiceStatus(h.service, h.service in alive_set, h) for h in replies]
    answered = {h.service for h in replies}
    rows += [ServiceStatus(s, True, None, "no health reply") for s in sorted(alive_set - answered)]
    rows += [ServiceStatus("?", False, None, e) for e in errors]
    return sorted(rows, key=lambda r: (r.service, r.health.pid if r.health else -1))


# ------------------------------------------------------------------------- server
class HealthServer:
    """The health queryable and the liveliness token of one service on a Zenoh session.

    ``snapshot()`` makes the :class:`Health` (called on Zenoh's thread: it must be
    thread-safe; ``Bus.health`` reads the counters under the stats lock). Nothing raised
    while answering reaches Zenoh or the service: it is counted in ``errors`` and logged.
    """

    def __init__(self, session: Any, robot: str, service: str, snapshot: Callable[[], Health]):
        self.health_key = HEALTH.key(robot, service)
        self.alive_key = ALIVE.key(robot, service)
        self.service = service
        self._snapshot = snapshot
        self.queries = 0
        self.errors = 0
        self.last_error = ""
        self._queryable = session.declare_queryable(self.health_key, self._on_query)
        try:
            # declared last: a live token means the service is ready and answers health
            self._token = session.liveliness().declare_token(self.alive_key)
        except Exception:
            self._queryable.undeclare()
            raise
        self._closed = False

    def _on_query(self, query: Any) -> None:
        self.queries += 1
        try:
            payload = health_payload(self._snapshot())
        except Exception as exc:  # never let a health query crash the service
            self.errors += 1
            self.last_error = f"health: {type(exc).__name__}: {exc}"
            log.warning("health query on %s failed: %s", self.health_key, self.last_error)
            try:
                query.reply_err(self.last_error.encode())
            except Exception:
                pass
            return
        try:
            query.reply(self.health_key, payload)
        except Exception as exc:  # e.g. the query timed out meanwhile, or the session closes
            self.errors += 1
            self.last_error = f"health reply: {type(exc).__name__}: {exc}"

    def close(self) -> None:
        """Undeclare the token first (the service is going), then the queryable."""
        if self._closed:
            return
        self._closed = True
        for what in (self._token, self._queryable):
            try:
                what.undeclare()
            except Exception:
                pass


def process_identity() -> tuple[int, str]:
    """(pid, host name) of this process."""
    return os.getpid(), socket.gethostname()


# ------------------------------------------------------------------------- client
def query_status(session: Any, robot: str, timeout_s: float = 2.0) -> list[ServiceStatus]:
    """Live services of ``robot`` (liveliness get on ``goanav/<robot>/alive/**``) and
    their health replies (get on ``goanav/<robot>/health/**``), each waiting up to
    ``timeout_s`` s."""
    alive: list[str] = []
    for reply in session.liveliness().get(ALIVE.every(robot), timeout=timeout_s):
        try:
            alive.append(ALIVE.service_of(str(reply.ok.key_expr), robot))
        except Exception:
            continue
    replies: list[Health] = []
    errors: list[str] = []
    for reply in session.get(HEALTH.every(robot), timeout=timeout_s):
        try:
            if reply.ok is None:
                errors.append(f"error reply: {reply.err.payload.to_bytes().decode(errors='replace')}")
                continue
            replies.append(codec.decode_as(Health, reply.ok.payload.to_bytes(), HEALTH.name,
                                           SCHEMA_VERSION))
        except codec.DecodeError as exc:
            errors.append(f"{reply.ok.key_expr}: {exc}")
        except Exception as exc:
            errors.append(f"{type(exc).__name__}: {exc}")
    return merge_status(sorted(set(alive)), replies, errors)


def wall_now_s() -> float:
    """Unix time, s (the wall clock; health figures are not simulation time)."""
    return time.time()
