"""A hop's floor: a bare Zenoh put -> subscriber callback through the same router, in the
same run as the sense-to-act path (no Bus, no codec, no queue, plain ``zenoh`` sessions).

The bench process pings (a payload of the scan's size, the scan topic's publisher
options) an echo subprocess, which answers at once (a payload of the command's size, the
command topic's options); both stamp ``time.perf_counter()`` (CLOCK_MONOTONIC, one clock
for every process): ``out`` = the echo's callback - the bench's put call, ``back`` = the
bench's callback - the echo's put call. One ping per step of the path, after the step, so
that the floor and the path see the same load.

    floor = Floor(endpoint, scan_bytes=3169, cmd_bytes=142); floor.start(); floor.ping(k)
"""
from __future__ import annotations

import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

from shared.bus import publisher_qos
from shared.topics import CMD, SCAN
from shared.zconfig import build_config, client_settings

ROOT = Path(__file__).resolve().parents[2]
PING, PONG = "floorping", "floorpong"         # robot ids: the keys come from shared.topics
HEADER = struct.Struct("<qdd")                # seq, echo's callback time, its put time (s)


def echo_main(endpoint: str, pong_bytes: int, timeout_s: float) -> int:
    """The echo subprocess: answer every ping until ``timeout_s`` or stdin closes."""
    import zenoh

    with zenoh.open(build_config(client_settings(endpoint))) as session:
        pub = session.declare_publisher(CMD.key(PONG), **publisher_qos(zenoh, CMD))
        fill = bytes(max(0, pong_bytes - HEADER.size))

        def on_ping(sample) -> None:
            t_rx = time.perf_counter()
            seq = struct.unpack_from("<q", sample.payload.to_bytes())[0]
            pub.put(HEADER.pack(seq, t_rx, time.perf_counter()) + fill)

        sub = session.declare_subscriber(SCAN.key(PING), on_ping)
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and sys.stdin.readline():   # the bench holds stdin
            pass
        sub.undeclare()
        pub.undeclare()
    return 0


class Floor:
    """The bench's side: ``start`` (echo routed), ``ping`` once per step, ``close``."""

    def __init__(self, endpoint: str, scan_bytes: int, cmd_bytes: int):
        self.endpoint, self.scan_bytes, self.cmd_bytes = endpoint, scan_bytes, cmd_bytes
        self.out: list[float] = []                # ping put -> echo callback, s
        self.back: list[float] = []               # echo put -> bench callback, s
        self._got: dict[int, tuple[float, float, float]] = {}
        self._event = threading.Event()
        self.proc: subprocess.Popen | None = None
        self.session = None

    def start(self, wait_s: float = 60.0) -> bool:
        import zenoh

        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tests.bench.hop_floor", self.endpoint, str(self.cmd_bytes),
             "900"], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        self.session = zenoh.open(build_config(client_settings(self.endpoint)))
        self.pub = self.session.declare_publisher(SCAN.key(PING), **publisher_qos(zenoh, SCAN))
        self.sub = self.session.declare_subscriber(CMD.key(PONG), self._on_pong)
        self._fill = bytes(max(0, self.scan_bytes - 8))
        end = time.monotonic() + wait_s
        while time.monotonic() < end:             # hello pings until the echo answers
            if self._send(-1, 0.2) is not None:
                return True
        return False

    def _on_pong(self, sample) -> None:
        t = time.perf_counter()
        seq, t_rx, t_put = HEADER.unpack_from(sample.payload.to_bytes())
        self._got[seq] = (t_rx, t_put, t)
        self._event.set()

    def _send(self, seq: int, timeout: float) -> tuple[float, float, float, float] | None:
        self._event.clear()
        self._got.pop(seq, None)
        t0 = time.perf_counter()
        self.pub.put(struct.pack("<q", seq) + self._fill)
        end = time.monotonic() + timeout
        while seq not in self._got and time.monotonic() < end:
            self._event.wait(max(0.0, end - time.monotonic()))
            self._event.clear()
        got = self._got.pop(seq, None)
        return None if got is None else (t0, *got)

    def ping(self, seq: int) -> None:
        got = self._send(seq, 2.0)
        if got is not None:
            t0, t_rx, t_put, t_back = got
            self.out.append(t_rx - t0)
            self.back.append(t_back - t_put)

    def close(self) -> None:
        for x in (getattr(self, "sub", None), getattr(self, "pub", None)):
            if x is not None:
                x.undeclare()
        if self.session is not None:
            self.session.close()
        if self.proc is not None:
            self.proc.stdin.close()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()


if __name__ == "__main__":
    sys.exit(echo_main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3])))
