"""Running a service shell: the loop around a Bus, signal handling, periodic ticks.

A shell is a small class with handlers subscribed on a Bus and an optional
``tick(now_s)`` called every ``tick_period`` wall seconds. :func:`run_node` spins the bus
on the calling thread until ``stop`` is set (or SIGINT / SIGTERM arrives), so handlers
and ticks never run concurrently. Exceptions from ``tick`` are counted and logged, never
fatal.

Health: when the loop starts, :func:`run_node` calls ``bus.serve_health(bus.name)``, so
every service answers health queries on ``goanav/<robot>/health/<name>`` and holds the
liveliness token ``goanav/<robot>/alive/<name>`` (declared last, once the node has made
its subscriptions) without code of its own. A node may add figures to the reply with a
``health_extra() -> dict`` method: run_node calls it on the service thread (at most every
``health_extra_period`` s) and replies use the newest result, so it needs no locks.
"""
from __future__ import annotations

import logging
import signal
import threading
import time
from typing import Any, Protocol

from .bus import Bus
from .log import RateLimitedLog


class Node(Protocol):
    def tick(self, now_s: float) -> None: ...


def install_stop_signals(stop: threading.Event) -> None:
    """SIGINT and SIGTERM set ``stop`` (only possible from the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum: int, frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


class _ExtraCache:
    """The newest ``node.health_extra()`` result, refreshed on the service thread."""

    def __init__(self, fn: Any, period_s: float):
        self.fn, self.period_s = fn, period_s
        self.value: dict[str, Any] = {}
        self.at: float | None = None

    def refresh(self, now_s: float) -> None:
        if self.at is not None and now_s - self.at < self.period_s:
            return
        self.at = now_s
        try:
            value = self.fn()
            self.value = dict(value) if isinstance(value, dict) else {
                "error": f"health_extra returned {type(value).__name__}, not a dict"}
        except Exception as exc:
            self.value = {"error": f"health_extra: {type(exc).__name__}: {exc}"}

    def __call__(self) -> dict[str, Any]:
        return self.value


def start_health(bus: Bus, node: Any, period_s: float = 1.0) -> _ExtraCache | None:
    """``bus.serve_health(bus.name)`` with the node's ``health_extra`` (if any); a failure
    is logged, never fatal. Returns the extra cache to refresh from the loop."""
    fn = getattr(node, "health_extra", None)
    cache = _ExtraCache(fn, period_s) if callable(fn) else None
    if cache is not None:
        cache.refresh(time.monotonic())
    try:
        bus.serve_health(bus.name, cache)
    except Exception as exc:
        bus.stats.last_error = f"health: {type(exc).__name__}: {exc}"
        logging.getLogger(f"goanav.{bus.name}").warning(
            "cannot serve health / liveliness: %s: %s", type(exc).__name__, exc)
    return cache


def run_node(bus: Bus, node: Any, stop: threading.Event, tick_period: float = 0.02,
             clock=time.monotonic, health: bool = True, health_extra_period: float = 1.0) -> None:
    """Spin ``bus`` and call ``node.tick(clock())`` every ``tick_period`` s until ``stop``.

    ``health``: serve health queries and the liveliness token (see the module doc);
    ``health_extra_period``: wall s between two calls of ``node.health_extra()``.
    """
    log = logging.getLogger(f"goanav.{bus.name}")
    rl = RateLimitedLog(log)
    tick = getattr(node, "tick", None)
    extra = start_health(bus, node, health_extra_period) if health else None
    next_tick = clock()
    while not stop.is_set() and not getattr(node, "done", False):
        bus.stats.loop_at = time.monotonic()
        if extra is not None:
            extra.refresh(bus.stats.loop_at)
        now = clock()
        if tick is not None and now >= next_tick:
            try:
                tick(now)
            except Exception as exc:
                with bus.stats._lock:
                    bus.stats.tick_errors += 1
                    bus.stats.last_error = f"tick: {type(exc).__name__}: {exc}"
                rl.warning("tick", "tick raised %s: %s", type(exc).__name__, exc)
                log.debug("tick traceback", exc_info=True)
            next_tick = now + tick_period
        wait = max(0.0, min(tick_period, next_tick - clock())) if tick is not None else 0.05
        if not bus.spin_once(timeout=wait or 1e-4):
            continue
        # handle bursts without paying the timeout each time
        bus.drain(max_messages=256)


def open_bus(settings: Any, name: str, log: logging.Logger) -> Any:
    """The ZenohBus of a service (``settings.zenoh``, ``settings.robot``), or None after
    logging why when the session cannot be opened (the service then exits with 1)."""
    from .bus import ZenohBus
    from .zconfig import build_config

    try:
        return ZenohBus(build_config(settings.zenoh), robot=settings.robot, name=name)
    except Exception as exc:  # zenoh raises its own error types
        log.error("cannot open the zenoh session (%s): %s", settings.zenoh.connect, exc)
        return None
