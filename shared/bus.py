"""The Bus seam: how services publish and receive messages.

Two implementations share one behaviour:

* :class:`ZenohBus` over a real Zenoh session,
* :class:`MemoryBus` endpoints on a :class:`MemoryHub`, in one process, no network.

Received payloads are queued by the transport and handled on the caller's thread by
:meth:`Bus.spin_once` / :meth:`Bus.spin`: handlers of one service never run concurrently,
so service cores need no locks. Decoding happens there; a malformed payload is dropped,
counted by reason in :attr:`Bus.stats` and logged at a limited rate. A handler that raises
is counted and logged too: no exception escapes into the transport or kills the service.

Each subscription keeps at most ``depth`` pending messages (``depth=1``: work on the newest
only). Older pending messages are dropped and counted as ``stale_dropped``.

A handler that refuses a decoded message on purpose (a duplicate or out-of-order ``seq``,
say) raises :class:`Rejected` with a short reason: it is counted by reason in
``rejected``, not as a handler error, and not logged as a warning.

Health: :meth:`Bus.health` gives the counters as a :class:`shared.messages.Health`;
:meth:`ZenohBus.serve_health` (called by :func:`shared.node.run_node`) answers health
queries and declares the service's liveliness token (see :mod:`shared.health`).
"""
from __future__ import annotations

import collections
import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from pydantic import BaseModel

from . import codec
from . import health as _health
from .log import RateLimitedLog
from .messages import Health
from .topics import DEFAULT_ROBOT, Topic

log = logging.getLogger("goanav.bus")

Handler = Callable[[Any], None]


class Rejected(Exception):
    """Raised by a handler to refuse a decoded message on purpose; counted by ``reason``
    (e.g. ``seq_not_newer``) in the subscription's ``rejected`` counters."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason
        self.detail = detail


@dataclass
class TopicStats:
    received: int = 0
    handled: int = 0
    published: int = 0
    stale_dropped: int = 0
    malformed: dict[str, int] = field(default_factory=dict)
    handler_errors: int = 0
    rejected: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"received": self.received, "handled": self.handled, "published": self.published,
                "stale_dropped": self.stale_dropped, "malformed": dict(self.malformed),
                "handler_errors": self.handler_errors, "rejected": dict(self.rejected)}


class BusStats:
    """Counters per key expression, plus the last error seen."""

    def __init__(self) -> None:
        self.topics: dict[str, TopicStats] = collections.defaultdict(TopicStats)
        self.last_error: str = ""
        self.tick_errors: int = 0               # exceptions from the node's tick (run_node)
        self.loop_at: float | None = None       # time.monotonic() of the last run_node turn, s
        self._lock = threading.Lock()

    def malformed_total(self) -> int:
        return sum(sum(t.malformed.values()) for t in self.topics.values())

    def rejected_total(self) -> int:
        return sum(sum(t.rejected.values()) for t in self.topics.values())

    def as_dict(self) -> dict[str, Any]:
        with self._lock:
            return {"topics": {k: v.as_dict() for k, v in self.topics.items()},
                    "malformed_total": self.malformed_total(), "last_error": self.last_error,
                    "rejected_total": self.rejected_total(), "tick_errors": self.tick_errors,
                    "loop_at": self.loop_at}


class Subscription:
    def __init__(self, bus: "Bus", topic: Topic, key: str, handler: Handler, depth: int, raw: bool,
                 history: bool = False):
        self.bus, self.topic, self.key, self.handler, self.raw = bus, topic, key, handler, raw
        self.history = history  # also fetch what publishers cached before we joined (Zenoh)
        self.pending: collections.deque = collections.deque()
        self.depth = depth
        self.closed = False
        self._undeclare: Callable[[], None] | None = None

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            if self._undeclare is not None:
                self._undeclare()


class Publisher:
    def __init__(self, bus: "Bus", topic: Topic, key: str):
        self.bus, self.topic, self.key = bus, topic, key

    def put(self, msg: BaseModel) -> None:
        if not isinstance(msg, self.topic.model):
            raise TypeError(f"{self.key} carries {self.topic.model.__name__}, not {type(msg).__name__}")
        self.put_bytes(codec.encode(msg))

    def put_bytes(self, payload: bytes, attachment: bytes | None = None) -> None:
        """Publish raw bytes; ``attachment``: Zenoh sample attachment (e.g. rmw_zenoh's)."""
        self.bus._put(self, payload, attachment)
        with self.bus.stats._lock:
            self.bus.stats.topics[self.key].published += 1


class Bus:
    """Base class: queueing, decoding, counting and dispatch. Transports override
    ``_declare_sub``, ``_declare_pub`` hooks and ``_put``."""

    def __init__(self, robot: str = DEFAULT_ROBOT, name: str = "service"):
        self.robot = robot
        self.name = name
        self.stats = BusStats()
        self._ready: queue.SimpleQueue[Subscription] = queue.SimpleQueue()
        self._subs: list[Subscription] = []
        self._pubs: dict[str, Publisher] = {}
        self._rl = RateLimitedLog(logging.getLogger(f"goanav.{name}"))
        self._closed = False
        self.opened_at = time.monotonic()       # for uptime_s
        self.service_name: str | None = None    # set by serve_health
        self._health_extra: _health.ExtraFn | None = None

    # -- public API ---------------------------------------------------------------
    def publisher(self, topic: Topic, robot: str | None = None) -> Publisher:
        key = topic.key(robot or self.robot)
        if key not in self._pubs:
            pub = Publisher(self, topic, key)
            self._declare_pub(pub)
            self._pubs[key] = pub
            with self.stats._lock:
                self.stats.topics[key]  # listed (with zero counts) in health from now on
        return self._pubs[key]

    def publish(self, topic: Topic, msg: BaseModel, robot: str | None = None) -> None:
        self.publisher(topic, robot).put(msg)

    def subscribe(self, topic: Topic, handler: Handler, *, robot: str | None = None,
                  depth: int = 64, raw: bool = False, key: str | None = None,
                  history: bool = False) -> Subscription:
        """Call ``handler(msg)`` from spin for each message on ``topic``.

        ``depth``: pending messages kept (1 = newest only). ``raw``: hand over bytes
        undecoded. ``key``: an explicit key expression (e.g. a wildcard) instead of the
        topic's key for ``robot``. ``history``: also receive what (advanced) publishers
        cached before this subscription was made (Zenoh advanced subscriber; a late
        joiner of "transient local" data such as ROS 2 /tf_static).
        """
        sub = Subscription(self, topic, key or topic.key(robot or self.robot), handler,
                           max(1, depth), raw, history)
        self._declare_sub(sub)
        self._subs.append(sub)
        with self.stats._lock:
            self.stats.topics[sub.key]  # listed (with zero counts) in health from now on
        return sub

    def spin_once(self, timeout: float | None = 0.0) -> bool:
        """Handle at most one pending message; wait up to ``timeout`` s (None: forever).
        Returns True when a message was handled (or dropped as malformed)."""
        try:
            sub = self._ready.get(timeout=timeout) if timeout else self._ready.get_nowait()
        except queue.Empty:
            return False
        with self.stats._lock:
            if not sub.pending:
                return False
            payload = sub.pending.popleft()
            again = bool(sub.pending)
        if again:
            self._ready.put(sub)
        if sub.closed:
            return False
        self._dispatch(sub, payload)
        return True

    def spin(self, duration: float | None = None, until: Callable[[], bool] | None = None,
             poll: float = 0.05) -> None:
        """Handle messages for ``duration`` s, or until ``until()`` is true."""
        end = None if duration is None else time.monotonic() + duration
        while not self._closed:
            if until is not None and until():
                return
            left = poll if end is None else min(poll, end - time.monotonic())
            if left <= 0:
                return
            self.spin_once(timeout=left)

    def drain(self, max_messages: int = 1_000_000) -> int:
        """Handle everything pending now, without waiting. Returns the count handled."""
        n = 0
        while n < max_messages and self.spin_once(0.0):
            n += 1
        return n

    def health(self, extra: dict[str, Any] | None = None) -> Health:
        """This bus's counters as a :class:`Health` (thread-safe). ``extra``: service
        figures; by default those of the ``extra_fn`` given to :meth:`serve_health`."""
        if extra is None and self._health_extra is not None:
            try:
                extra = self._health_extra()
            except Exception as exc:
                extra = {"error": f"extra_fn: {type(exc).__name__}: {exc}"}
        if extra is not None and not isinstance(extra, dict):
            extra = {"error": f"extra_fn returned {type(extra).__name__}, not a dict"}
        stats = self.stats.as_dict()
        now = time.monotonic()
        pid, host = _health.process_identity()
        loop_at = stats.get("loop_at")
        return _health.build_health(
            stats, service=self.service_name or self.name, robot=self.robot, pid=pid, host=host,
            uptime_s=now - self.opened_at, wall_time_s=_health.wall_now_s(),
            loop_age_s=None if loop_at is None else now - loop_at, extra=extra)

    def serve_health(self, service_name: str | None = None,
                     extra_fn: _health.ExtraFn | None = None) -> None:
        """Answer health queries as ``service_name`` (default: the bus name) and declare
        the liveliness token (ZenohBus; the MemoryBus only records the name). Idempotent:
        a second call changes nothing. ``extra_fn() -> dict`` adds service figures to each
        reply; it is called on the transport's thread, so it must be thread-safe."""
        if self.service_name is not None:
            return
        self.service_name = service_name or self.name
        self._health_extra = extra_fn
        try:
            self._serve_health()
        except Exception:
            self.service_name = None
            raise

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._close_health()
        except Exception:
            pass
        for sub in self._subs:
            sub.close()
        self._close_transport()

    def __enter__(self) -> "Bus":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def count_malformed(self, key: str, reason: str, detail: str = "") -> None:
        """Count (and log, rate-limited) a payload on ``key`` that a raw handler could not
        decode (e.g. bad CDR), as the Bus counts its own decoder's refusals."""
        with self.stats._lock:
            mal = self.stats.topics[key].malformed
            mal[reason] = mal.get(reason, 0) + 1
            self.stats.last_error = f"{key}: {reason}: {detail}" if detail else f"{key}: {reason}"
        self._rl.warning(f"malformed:{key}", "dropped malformed message on %s: %s %s", key,
                         reason, detail)

    # -- shared machinery ---------------------------------------------------------
    def _enqueue(self, sub: Subscription, payload: bytes) -> None:
        """Called from the transport's thread with one received payload."""
        if sub.closed:
            return
        with self.stats._lock:
            st = self.stats.topics[sub.key]
            st.received += 1
            was_empty = not sub.pending
            sub.pending.append(payload)
            while len(sub.pending) > sub.depth:
                sub.pending.popleft()
                st.stale_dropped += 1
        if was_empty:
            self._ready.put(sub)

    def _dispatch(self, sub: Subscription, payload: bytes) -> None:
        if sub.raw:
            msg: Any = payload
        else:
            try:
                msg = codec.decode(sub.topic, payload)
            except codec.DecodeError as exc:
                with self.stats._lock:
                    mal = self.stats.topics[sub.key].malformed
                    mal[exc.reason] = mal.get(exc.reason, 0) + 1
                    self.stats.last_error = str(exc)
                self._rl.warning(f"malformed:{sub.key}", "dropped malformed message on %s: %s",
                                 sub.key, exc)
                return
        try:
            sub.handler(msg)
        except Rejected as rej:  # refused on purpose: counted by reason, not an error
            with self.stats._lock:
                rejected = self.stats.topics[sub.key].rejected
                rejected[rej.reason] = rejected.get(rej.reason, 0) + 1
            log.debug("handler for %s rejected a message: %s", sub.key, rej)
            return
        except Exception as exc:  # never let a handler kill the service
            with self.stats._lock:
                self.stats.topics[sub.key].handler_errors += 1
                self.stats.last_error = f"{sub.key}: {type(exc).__name__}: {exc}"
            self._rl.warning(f"handler:{sub.key}", "handler for %s raised %s: %s", sub.key,
                             type(exc).__name__, exc)
            log.debug("handler traceback", exc_info=True)
            return
        with self.stats._lock:
            self.stats.topics[sub.key].handled += 1

    # -- transport hooks ----------------------------------------------------------
    def _declare_sub(self, sub: Subscription) -> None:
        raise NotImplementedError

    def _declare_pub(self, pub: Publisher) -> None:
        pass

    def _put(self, pub: Publisher, payload: bytes, attachment: bytes | None = None) -> None:
        raise NotImplementedError

    def _close_transport(self) -> None:
        pass

    def _serve_health(self) -> None:
        pass

    def _close_health(self) -> None:
        pass


# ------------------------------------------------------------------------- in memory
def _key_matches(pattern: str, key: str) -> bool:
    """Zenoh-style matching for the forms goanav uses: '*' = one chunk, '**' = any."""
    p, k = pattern.split("/"), key.split("/")

    def rec(i: int, j: int) -> bool:
        if i == len(p):
            return j == len(k)
        if p[i] == "**":
            return any(rec(i + 1, jj) for jj in range(j, len(k) + 1))
        if j == len(k):
            return False
        return (p[i] == "*" or p[i] == k[j]) and rec(i + 1, j + 1)

    return rec(0, 0)


class MemoryHub:
    """An in-process stand-in for a Zenoh router: delivers every put to every matching
    subscription of every endpoint, synchronously, in publication order."""

    def __init__(self) -> None:
        self._buses: list[MemoryBus] = []
        self._lock = threading.Lock()

    def bus(self, robot: str = DEFAULT_ROBOT, name: str = "service") -> "MemoryBus":
        b = MemoryBus(self, robot=robot, name=name)
        with self._lock:
            self._buses.append(b)
        return b

    def deliver(self, key: str, payload: bytes) -> None:
        with self._lock:
            buses = list(self._buses)
        for b in buses:
            for sub in list(b._subs):
                if not sub.closed and _key_matches(sub.key, key):
                    b._enqueue(sub, payload)

    def pending(self) -> int:
        return sum(len(s.pending) for b in self._buses for s in b._subs)


class MemoryBus(Bus):
    def __init__(self, hub: MemoryHub, robot: str = DEFAULT_ROBOT, name: str = "service"):
        super().__init__(robot=robot, name=name)
        self.hub = hub

    def _declare_sub(self, sub: Subscription) -> None:
        pass

    def _put(self, pub: Publisher, payload: bytes, attachment: bytes | None = None) -> None:
        self.hub.deliver(pub.key, payload)

    def _close_transport(self) -> None:
        with self.hub._lock:
            if self in self.hub._buses:
                self.hub._buses.remove(self)


# ------------------------------------------------------------------------- zenoh
def publisher_qos(zenoh: Any, topic: Topic) -> dict[str, Any]:
    """The Zenoh publisher options of ``topic`` (congestion control, priority, express)."""
    z = zenoh
    cc = z.CongestionControl.BLOCK if topic.congestion == "block" else z.CongestionControl.DROP
    prio = {"real_time": z.Priority.REAL_TIME, "interactive_high": z.Priority.INTERACTIVE_HIGH,
            "data": z.Priority.DATA, "background": z.Priority.BACKGROUND}[topic.priority]
    return {"congestion_control": cc, "priority": prio, "express": topic.express}


class ZenohBus(Bus):
    """A Bus over a Zenoh session. Opens the session from a :class:`zenoh.Config` and
    closes it in :meth:`close` (use it as a context manager)."""

    def __init__(self, config: Any, robot: str = DEFAULT_ROBOT, name: str = "service"):
        import zenoh  # imported here so that cores and MemoryBus tests do not need it

        super().__init__(robot=robot, name=name)
        self._zenoh = zenoh
        self.session = zenoh.open(config)
        self._zpubs: dict[str, Any] = {}
        self._zsubs: list[Any] = []
        self._health_server: _health.HealthServer | None = None

    def _serve_health(self) -> None:
        assert self.service_name is not None
        self._health_server = _health.HealthServer(self.session, self.robot, self.service_name,
                                                   self.health)

    def _close_health(self) -> None:
        if self._health_server is not None:
            self._health_server.close()

    def _declare_sub(self, sub: Subscription) -> None:
        def cb(sample: Any, sub: Subscription = sub) -> None:
            try:
                self._enqueue(sub, sample.payload.to_bytes())
            except Exception as exc:  # keep zenoh's callback thread alive
                self.stats.last_error = f"enqueue: {exc}"

        if sub.history:
            ext = self._zenoh.ext
            zsub = ext.declare_advanced_subscriber(
                self.session, sub.key, cb, history=ext.HistoryConfig(detect_late_publishers=True))
        else:
            zsub = self.session.declare_subscriber(sub.key, cb)
        self._zsubs.append(zsub)
        sub._undeclare = zsub.undeclare

    def _declare_pub(self, pub: Publisher) -> None:
        self._zpubs[pub.key] = self.session.declare_publisher(
            pub.key, **publisher_qos(self._zenoh, pub.topic))

    def _put(self, pub: Publisher, payload: bytes, attachment: bytes | None = None) -> None:
        if attachment is None:
            self._zpubs[pub.key].put(payload)
        else:
            self._zpubs[pub.key].put(payload, attachment=attachment)

    def _close_transport(self) -> None:
        try:
            for p in self._zpubs.values():
                try:
                    p.undeclare()
                except Exception:
                    pass
        finally:
            self.session.close()
