"""Where a run is: the router endpoint, free ports, and the run file.

``goanav up`` writes one run file per run, ``out/runs/<run id>.json`` (the folder:
``GOANAV_RUN_DIR``, default ``out/runs`` under the working directory), with the router
endpoint, the run id, scenario, seed, clock and the launcher's pid, and removes it when
the run ends. ``goanav status``, ``goanav snapshot`` and ``goanav run`` given no router
(no ``--router``, no ``zenoh.connect`` setting, no ``GOANAV_ZENOH__CONNECT``) use the
newest live run's router (a run file whose pid is gone is stale: ignored and removed),
else the default ``tcp/127.0.0.1:7447``.

Router endpoint of ``goanav up``: an endpoint asked for (``--router``) that is taken is
refused (:class:`EndpointTaken`); without one, the graph's (7447) when it is free, else a
free loopback port.
"""
from __future__ import annotations

import errno
import json
import os
import socket
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import IO

from shared.zconfig import DEFAULT_ROUTER

RUN_DIR_ENV = "GOANAV_RUN_DIR"


class EndpointTaken(RuntimeError):
    """The router endpoint asked for is already listened on by another process."""


def split_endpoint(ep: str) -> tuple[str, str, int] | None:
    """``tcp/127.0.0.1:7447`` -> ("tcp", "127.0.0.1", 7447); None for other forms."""
    proto, _, rest = ep.partition("/")
    host, _, port = rest.rpartition(":")
    if proto not in ("tcp", "tls", "udp", "quic") or not host or not port.isdigit():
        return None
    return proto, host.strip("[]"), int(port)


def endpoint_free(ep: str) -> bool | None:
    """True when this machine could listen on ``ep`` now, False when another process does,
    None when it cannot tell (not an address of this machine, an unusual endpoint)."""
    parts = split_endpoint(ep)
    if parts is None:
        return None
    _, host, port = parts
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as exc:
            return False if exc.errno == errno.EADDRINUSE else None
    return True


def free_endpoint(host: str = "127.0.0.1") -> str:
    """``tcp/HOST:PORT`` with a port free now (the kernel's choice)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return f"tcp/{host}:{s.getsockname()[1]}"


def choose_router(asked: str | None, default: str) -> tuple[str, str | None]:
    """(endpoint, note). ``asked`` must be free (else EndpointTaken); without it the
    ``default`` when free, else a free loopback port (``note`` says why)."""
    if asked:
        if endpoint_free(asked) is False:
            raise EndpointTaken(f"router endpoint {asked} is already taken (another run? "
                                f"`goanav status --router {asked}`); give another --router, "
                                f"or none for a free port")
        return asked, None
    if endpoint_free(default) is not False:
        return default, None
    ep = free_endpoint()
    return ep, f"{default} is taken (another run?), using {ep}"


# ------------------------------------------------------------------ run files
@dataclass
class RunInfo:
    run: str
    router: str
    scenario: str | None = None
    seed: int | None = None
    clock: str = "realtime"
    pace: float | None = None
    pid: int = 0
    started_at: float = 0.0          # wall clock, Unix s

    def describe(self) -> str:
        name = Path(self.scenario).stem if self.scenario else "?"
        return f"run {self.run} ({name} seed {self.seed}, {self.clock}) at {self.router}"


def run_dir() -> Path:
    return Path(os.environ.get(RUN_DIR_ENV) or "out/runs")


def write_run_file(info: RunInfo) -> Path:
    folder = run_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{info.run}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(asdict(info), indent=2) + "\n")
    tmp.replace(path)
    return path


def remove_run_file(path: Path | None) -> None:
    if path is not None:
        try:
            path.unlink()
        except OSError:
            pass


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def live_runs() -> list[RunInfo]:
    """The runs whose launcher still runs, newest first (stale files are removed)."""
    out = []
    folder = run_dir()
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else []:
        try:
            info = RunInfo(**json.loads(path.read_text()))
        except (OSError, ValueError, TypeError):
            continue
        if _alive(info.pid):
            out.append(info)
        else:
            remove_run_file(path)
    return sorted(out, key=lambda r: r.started_at, reverse=True)


def discover_router(tool: str, err: IO[str] | None = None) -> tuple[str, RunInfo | None]:
    """The router of the newest live run (and a note on ``err``), else DEFAULT_ROUTER."""
    runs = live_runs()
    if not runs:
        return DEFAULT_ROUTER, None
    if err is not None:
        more = (f"; {len(runs) - 1} other live run(s): " + ", ".join(r.router for r in runs[1:])
                + " (--router to choose)") if len(runs) > 1 else ""
        err.write(f"{tool}: {runs[0].describe()} (run file in {run_dir()}){more}\n")
    return runs[0].router, runs[0]


def new_info(run: str, router: str, scenario: str | None, seed: int | None, clock: str,
             pace: float | None) -> RunInfo:
    return RunInfo(run=run, router=router, scenario=scenario, seed=seed, clock=clock,
                   pace=pace, pid=os.getpid(), started_at=time.time())
