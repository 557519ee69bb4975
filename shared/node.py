"""Running a service shell: the loop around a Bus, signal handling, periodic ticks.

A shell is a small class with handlers subscribed on a Bus and an optional
``tick(now_s)`` called every ``tick_period`` wall seconds. :func:`run_node` spins the bus
on the calling thread until ``stop`` is set (or SIGINT / SIGTERM arrives), so handlers
and ticks never run concurrently. Exceptions from ``tick`` are counted and logged, never
fatal.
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


def run_node(bus: Bus, node: Any, stop: threading.Event, tick_period: float = 0.02,
             clock=time.monotonic) -> None:
    """Spin ``bus`` and call ``node.tick(clock())`` every ``tick_period`` s until ``stop``."""
    log = logging.getLogger(f"goanav.{bus.name}")
    rl = RateLimitedLog(log)
    tick = getattr(node, "tick", None)
    next_tick = clock()
    while not stop.is_set() and not getattr(node, "done", False):
        now = clock()
        if tick is not None and now >= next_tick:
            try:
                tick(now)
            except Exception as exc:
                bus.stats.last_error = f"tick: {type(exc).__name__}: {exc}"
                rl.warning("tick", "tick raised %s: %s", type(exc).__name__, exc)
                log.debug("tick traceback", exc_info=True)
            next_tick = now + tick_period
        wait = max(0.0, min(tick_period, next_tick - clock())) if tick is not None else 0.05
        if not bus.spin_once(timeout=wait or 1e-4):
            continue
        # handle bursts without paying the timeout each time
        bus.drain(max_messages=256)
