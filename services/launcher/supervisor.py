"""Start processes, prefix their output lines with their name, stop them all."""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import IO

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Linux: the child gets SIGTERM when the launcher dies, even by SIGKILL."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


@dataclass
class Child:
    name: str
    argv: list[str]
    proc: subprocess.Popen
    reader: threading.Thread | None = None
    lines: list[str] = field(default_factory=list)  # the last lines, for error reports


class Supervisor:
    def __init__(self, out: IO[str] | None = None, width: int = 9, keep_lines: int = 50):
        self.out = out or sys.stderr
        self.children: list[Child] = []
        self._width = width
        self._keep = keep_lines
        self._lock = threading.Lock()
        self.on_line = None  # optional callback(name, line) before printing (status line)

    def start(self, name: str, argv: list[str], env: dict[str, str] | None = None) -> Child:
        proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            text=True, bufsize=1, env={**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})},
            start_new_session=True, preexec_fn=_die_with_parent)
        child = Child(name, argv, proc)
        child.reader = threading.Thread(target=self._pump, args=(child,), daemon=True)
        child.reader.start()
        self.children.append(child)
        return child

    def _pump(self, child: Child) -> None:
        assert child.proc.stdout is not None
        for line in child.proc.stdout:
            child.lines.append(line)
            del child.lines[:-self._keep]
            self.write(f"[{child.name:<{self._width}}] {line.rstrip()}\n")

    def write(self, text: str) -> None:
        with self._lock:
            if self.on_line is not None:
                self.on_line()
            self.out.write(text)
            self.out.flush()

    def exited(self) -> list[Child]:
        return [c for c in self.children if c.proc.poll() is not None]

    def stop(self, timeout_s: float = 5.0) -> dict[str, int]:
        """SIGTERM every child (newest first), wait, SIGKILL the rest. Returns exit codes."""
        for c in reversed(self.children):
            if c.proc.poll() is None:
                try:
                    os.killpg(c.proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout_s
        for c in self.children:
            try:
                c.proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(c.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                c.proc.wait()
        for c in self.children:
            if c.reader is not None:
                c.reader.join(timeout=1.0)
        return {c.name: c.proc.returncode for c in self.children}
