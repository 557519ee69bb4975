"""Which message is "newer": the sequence-number rule every consumer applies.

Messages carry ``seq`` (the world step k, or -1 when not tied to a step) and ``stamp``
(simulation time, s). A consumer keeps the newest message it accepted and decides for
each new one with :class:`SeqGate`:

* ``seq > last``: **new**, accepted;
* ``seq == last`` or a small step back (``last - gap <= seq < last``, ``seq > restart_seq``):
  **not newer**, refused (a duplicate, a reordering; counted as ``seq_not_newer``). The
  lockstep start-up, where the world repeats step 0 until a command comes, is such a
  duplicate: the caller may answer it again, but it is not handled twice;
* a big step back (``seq < last - gap``), or back to ``seq <= restart_seq`` (default 0:
  a world, or any publisher, starts again at step 0), optionally only after ``pause_s``
  without an accepted message: **restart**, accepted, and the gate starts again from this
  message (counted as ``seq_restart``). The caller decides what a restart resets.

Why the restart rule: the schema accepts any ``seq >= -1`` (msgpack carries up to
2**64 - 1). Without it, one valid message with a huge seq makes every later message "not
newer" and the consumer ignores its publisher for ever; and a restarted publisher, which
starts again at 0, is ignored until it passes its old seq. With it, after a message with
a huge seq the next normal message is a restart; after a bogus seq ``s`` that is ahead of
the stream by at most ``gap``, the stream is handled again once it passes ``s``, i.e.
within ``gap + 1`` messages at most.

``seq == -1`` (unsequenced): ``unsequenced="stamp"`` orders it by ``stamp`` (a stamp not
later than the last accepted one is refused; one more than ``stamp_gap_s`` before it is
a restart, for the same reasons: a bogus huge stamp, a restarted clock),
``unsequenced="accept"`` takes every such message. A sequenced message after only
unsequenced ones is ordered by stamp too (``"stamp"`` mode).

Pure: no clock, no I/O. ``now`` (s, any monotonic clock) is an argument, only needed with
``pause_s > 0``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

NEW = "new"
RESTART = "restart"
NOT_NEWER = "not_newer"

REASON_RESTART = "seq_restart"
REASON_NOT_NEWER = "seq_not_newer"

DEFAULT_GAP = 1000          # steps: 100 s of a 0.1 s world step
DEFAULT_STAMP_GAP_S = 60.0  # sim s


@dataclass
class SeqGate:
    """The newest accepted ``seq`` / ``stamp`` of one input stream, and the rule above.

    ``gap``: steps; a backward jump of more than this is a restart. ``restart_seq``: a
    jump back to a seq at or below this is a restart (None: off). ``pause_s``: s; the
    ``restart_seq`` rule needs at least this long since the last accepted message (0: no
    pause needed). ``unsequenced``: "stamp" or "accept" (seq -1, see the module doc).
    ``stamp_gap_s``: sim s; where stamps order (``unsequenced="stamp"``), a stamp more than
    this before the last one is a restart (None: off). ``counts``: refusals and restarts by reason
    (``seq_not_newer``, ``seq_restart``), kept across :meth:`reset`.
    """

    gap: int = DEFAULT_GAP
    restart_seq: int | None = 0
    pause_s: float = 0.0
    unsequenced: Literal["stamp", "accept"] = "stamp"
    stamp_gap_s: float | None = DEFAULT_STAMP_GAP_S
    last_seq: int | None = None          # newest accepted seq >= 0 (None: none yet)
    last_stamp: float | None = None      # stamp of the newest accepted message, s
    last_at: float | None = None         # ``now`` when it was accepted, s
    counts: dict[str, int] = field(default_factory=lambda: {REASON_NOT_NEWER: 0,
                                                            REASON_RESTART: 0})

    def __post_init__(self) -> None:
        if self.gap < 0:
            raise ValueError(f"gap must be >= 0, not {self.gap}")
        if self.unsequenced not in ("stamp", "accept"):
            raise ValueError(f"unsequenced must be 'stamp' or 'accept', not {self.unsequenced!r}")

    # -- the rule (no state change) -------------------------------------------------
    def check(self, seq: int, stamp: float, now: float | None = None) -> str:
        """:data:`NEW`, :data:`RESTART` or :data:`NOT_NEWER` for a message (``seq``,
        ``stamp`` s) arriving at ``now`` s; the gate is not changed."""
        if seq >= 0 and self.last_seq is not None:
            if seq > self.last_seq:
                return NEW
            if self.last_seq - seq > self.gap:                   # far back: a restart
                return RESTART
            if (seq < self.last_seq and self.restart_seq is not None
                    and seq <= self.restart_seq and self._paused(now)):
                return RESTART                                   # back to the start
            return NOT_NEWER
        if seq < 0 and self.unsequenced == "accept":
            return NEW
        if self.last_stamp is None:
            return NEW
        if stamp > self.last_stamp:
            return NEW
        if self.stamp_gap_s is not None and self.last_stamp - stamp > self.stamp_gap_s:
            return RESTART
        return NOT_NEWER

    def _paused(self, now: float | None) -> bool:
        if self.pause_s <= 0.0:
            return True
        return now is not None and self.last_at is not None and now - self.last_at >= self.pause_s

    # -- state ----------------------------------------------------------------------
    def accept(self, seq: int, stamp: float, now: float | None = None) -> None:
        """Record a message as the newest (after :data:`NEW`, or after a restart and
        :meth:`reset`)."""
        if seq >= 0:
            self.last_seq = seq if self.last_seq is None else max(self.last_seq, seq)
        elif self.unsequenced == "accept":
            return                                               # seq -1 leaves no trace
        self.last_stamp = stamp if self.last_stamp is None else max(self.last_stamp, stamp)
        self.last_at = now

    def reset(self) -> None:
        """Forget the stream (a new episode); the counts stay."""
        self.last_seq = self.last_stamp = self.last_at = None

    def admit(self, seq: int, stamp: float, now: float | None = None) -> str:
        """:meth:`check`, then: a new message is recorded, a restart resets the gate and
        records the message, a refusal changes nothing; restarts and refusals are
        counted. Returns the verdict."""
        verdict = self.check(seq, stamp, now)
        if verdict == NOT_NEWER:
            self.counts[REASON_NOT_NEWER] += 1
            return verdict
        if verdict == RESTART:
            self.counts[REASON_RESTART] += 1
            self.reset()
        self.accept(seq, stamp, now)
        return verdict
