"""Run ids: which run a message belongs to, and which run a service serves.

Every message has ``run`` (:class:`shared.messages.Message`): the id of the world's run.
The world stamps its run id on everything it publishes; every other stage copies the run
of its input onto what it publishes. A :class:`RunGate` in each shell refuses messages of
another run: the handler is not called, the Bus counts a :class:`shared.bus.Rejected`
with reason ``foreign_run`` (and the gate counts it in ``counts``). Messages with an empty
``run`` (a publisher that is not tied to a run: a test, a hand-written scan source) are
accepted and do not bind.

Binding:

* ``goanav up`` gives every service the run id (setting ``run``): the gate is fixed to it
  and never re-binds;
* a service started by hand without a run id binds to the first run it sees. It re-binds
  to another run only when its bound run has been silent (no message of it) for
  ``silence_s`` wall seconds, i.e. when that world has really stopped: the message of the
  new run that arrives after the silence binds the gate, counts a re-bind, and calls
  ``on_rebind(old, new)`` (the shell starts afresh: a new episode). A foreign run's
  messages while the bound run is alive are refused, never re-bound on;
* the world owns its run (``own=True``): it never binds to another.

Run ids are labels only: no result depends on them (the world's draws come from the
seed, :mod:`shared.seeding`).
"""
from __future__ import annotations

import secrets
import time
from typing import Any, Callable

from .bus import Bus, Rejected
from .topics import Topic

FOREIGN_RUN = "foreign_run"
DEFAULT_SILENCE_S = 10.0


def new_run_id() -> str:
    """A fresh run id (12 hex digits; random, not derived from the seed)."""
    return secrets.token_hex(6)


class RunGate:
    """Admits the messages of one run (see the module doc). ``clock``: wall s."""

    def __init__(self, run: str = "", *, own: bool = False,
                 silence_s: float = DEFAULT_SILENCE_S,
                 clock: Callable[[], float] = time.monotonic,
                 on_rebind: Callable[[str, str], None] | None = None):
        self.run = run
        self.fixed = bool(run) or own
        self.silence_s = silence_s
        self._clock = clock
        self.on_rebind = on_rebind
        self.seen_at: float | None = None     # wall s of the bound run's newest message
        self.counts = {"foreign_run": 0, "rebinds": 0}

    def admit(self, msg: Any) -> None:
        """Raise Rejected(``foreign_run``) for a message of another run; bind or re-bind
        as the module doc says."""
        run = getattr(msg, "run", "")
        if not run:
            return
        now = self._clock()
        if run == self.run:
            self.seen_at = now
            return
        if not self.fixed:
            if not self.run:                             # the first run seen
                self.run, self.seen_at = run, now
                return
            if self.seen_at is not None and now - self.seen_at >= self.silence_s:
                old, self.run, self.seen_at = self.run, run, now
                self.counts["rebinds"] += 1
                if self.on_rebind is not None:
                    self.on_rebind(old, run)
                return
        self.counts["foreign_run"] += 1
        raise Rejected(FOREIGN_RUN, f"run {run!r}, this service serves run {self.run!r}")

    def guard(self, handler: Callable[[Any], None]) -> Callable[[Any], None]:
        """``handler`` behind the gate: called only for this run's messages."""
        def guarded(msg: Any) -> None:
            self.admit(msg)
            handler(msg)

        return guarded

    def stamp(self, msg: Any) -> Any:
        """``msg`` with this gate's run (unchanged when unbound or already stamped)."""
        if not self.run or getattr(msg, "run", None) == self.run:
            return msg
        return msg.model_copy(update={"run": self.run})

    def publisher(self, bus: Bus, topic: Topic, robot: str | None = None) -> "RunPublisher":
        return RunPublisher(bus.publisher(topic, robot), self)

    def status(self) -> dict[str, Any]:
        return {"run": self.run, "fixed": self.fixed, **self.counts}


class RunPublisher:
    """A publisher that stamps the gate's run on every message it puts."""

    def __init__(self, pub: Any, gate: RunGate):
        self.pub, self.gate = pub, gate
        self.key = pub.key

    def put(self, msg: Any) -> None:
        self.pub.put(self.gate.stamp(msg))
