"""Logging helpers: one format for every service, and a rate-limited logger."""
from __future__ import annotations

import logging
import sys
import time


def setup_logging(service: str, level: str = "INFO") -> logging.Logger:
    """Configure the root logger once: ``LEVEL service: message`` on stderr."""
    root = logging.getLogger()
    if not getattr(root, "_goanav", False):
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter(f"%(levelname)s {service}: %(message)s"))
        root.handlers[:] = [handler]
        root._goanav = True  # type: ignore[attr-defined]
    root.setLevel(level.upper())
    return logging.getLogger(f"goanav.{service}")


class RateLimitedLog:
    """Logs at most one line per ``key`` every ``period_s`` wall seconds, saying how many
    were suppressed in between."""

    def __init__(self, logger: logging.Logger, period_s: float = 5.0, clock=time.monotonic):
        self._log = logger
        self._period = period_s
        self._clock = clock
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def warning(self, key: str, msg: str, *args) -> bool:
        now = self._clock()
        last = self._last.get(key)
        if last is not None and now - last < self._period:
            self._suppressed[key] = self._suppressed.get(key, 0) + 1
            return False
        n = self._suppressed.pop(key, 0)
        self._last[key] = now
        suffix = f" ({n} similar suppressed)" if n else ""
        self._log.warning(msg + suffix, *args)
        return True
