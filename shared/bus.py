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
from .log import RateLimitedLog
from .topics import DEFAULT_ROBOT, Topic

log = logging.getLogger("goanav.bus")

Handler = Callable[[Any], None]


@dataclass
class TopicStats:
    received: int = 0
    handled: int = 0
    published: int = 0
    stale_dropped: int = 0
    malformed: dict[str, int] = field(default_factory=dict)
    handler_errors: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {"received": self.received, "handled": self.handled, "published": self.published,
                "stale_dropped": self.stale_dropped, "malformed": dict(self.malformed),
                "handler_errors": self.handler_errors}


class BusStats:
    """Counters per key expression, plus the last error seen."""

    def __init__(self) -> None:
        self.topics: dict[str, TopicStats] = collections.defaultdict(TopicStats)
        self.last_error: str = ""
        self._lock = threading.Lock()

    def malformed_total(self) -> int:
        return sum(sum(t.malformed.values()) for t in self.topics.values())

    def as_dict(self) -> dict[str, Any]:
        with self._lock:
            return {"topics": {k: v.as_dict() for k, v in self.topics.items()},
                    "malformed_total": self.malformed_total(), "last_error": self.last_error}


class Subscription:
    def __init__(self, bus: "Bus", topic: Topic, key: str, handler: Handler, depth: int, raw: bool):
        self.bus, self.topic, self.key, self.handler, self.raw = bus, topic, key, handler, raw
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

    def put_bytes(self, payload: bytes) -> None:
        self.bus._put(self, payload)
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

    # -- public API ---------------------------------------------------------------
    def publisher(self, topic: Topic, robot: str | None = None) -> Publisher:
        key = topic.key(robot or self.robot)
        if key not in self._pubs:
            pub = Publisher(self, topic, key)
            self._declare_pub(pub)
            self._pubs[key] = pub
        return self._pubs[key]

    def publish(self, topic: Topic, msg: BaseModel, robot: str | None = None) -> None:
        self.publisher(topic, robot).put(msg)

    def subscribe(self, topic: Topic, handler: Handler, *, robot: str | None = None,
                  depth: int = 64, raw: bool = False, key: str | None = None) -> Subscription:
        """Call ``handler(msg)`` from spin for each message on ``topic``.

        ``depth``: pending messages kept (1 = newest only). ``raw``: hand over bytes
        undecoded. ``key``: an explicit key expression (e.g. a wildcard) instead of the
        topic's key for ``robot``.
        """
        sub = Subscription(self, topic, key or topic.key(robot or self.robot), handler,
                           max(1, depth), raw)
        self._declare_sub(sub)
        self._subs.append(sub)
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

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for sub in self._subs:
            sub.close()
        self._close_transport()

    def __enter__(self) -> "Bus":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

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

    def _put(self, pub: Publisher, payload: bytes) -> None:
        raise NotImplementedError

    def _close_transport(self) -> None:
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

    def _put(self, pub: Publisher, payload: bytes) -> None:
        self.hub.deliver(pub.key, payload)

    def _close_transport(self) -> None:
        with self.hub._lock:
            if self in self.hub._buses:
                self.hub._buses.remove(self)


# ------------------------------------------------------------------------- zenoh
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

    def _declare_sub(self, sub: Subscription) -> None:
        def cb(sample: Any, sub: Subscription = sub) -> None:
            try:
                self._enqueue(sub, sample.payload.to_bytes())
            except Exception as exc:  # keep zenoh's callback thread alive
                self.stats.last_error = f"enqueue: {exc}"

        zsub = self.session.declare_subscriber(sub.key, cb)
        self._zsubs.append(zsub)
        sub._undeclare = zsub.undeclare

    def _declare_pub(self, pub: Publisher) -> None:
        z = self._zenoh
        t = pub.topic
        cc = z.CongestionControl.BLOCK if t.congestion == "block" else z.CongestionControl.DROP
        prio = {"real_time": z.Priority.REAL_TIME, "interactive_high": z.Priority.INTERACTIVE_HIGH,
                "data": z.Priority.DATA, "background": z.Priority.BACKGROUND}[t.priority]
        self._zpubs[pub.key] = self.session.declare_publisher(
            pub.key, congestion_control=cc, priority=prio, express=t.express)

    def _put(self, pub: Publisher, payload: bytes) -> None:
        self._zpubs[pub.key].put(payload)

    def _close_transport(self) -> None:
        try:
            for p in self._zpubs.values():
                try:
                    p.undeclare()
                except Exception:
                    pass
        finally:
            self.session.close()
