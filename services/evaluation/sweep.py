"""Running a sweep of episodes: streamed back as they finish, written to episodes.jsonl as
they come (a stopped sweep keeps what it did), resumable, on the local process pool or on
a Dask distributed cluster.

    from services.evaluation.sweep import run_sweep
    rows = run_sweep(jobs, "out/bench/episodes.jsonl", n_jobs=2)              # process pool
    rows = run_sweep(jobs, path, cluster="tcp://127.0.0.1:8786", resume=True)  # Dask

The process pool's workers are started once per sweep and import the cores once
(:func:`warm`), then run episode after episode; work added while the sweep runs
(:class:`SideTasks`: ``goanav bench`` draws a scenario's figures as soon as its episodes
are in) goes to the same workers, before the episodes still waiting. On a cluster every
episode is one Dask task; a worker that dies loses only the episodes it was running, which
the scheduler runs again elsewhere (the same line: episodes are seeded). Either way an
episode that raises gives an ``outcome: "error"`` line instead of stopping the sweep.
"""
from __future__ import annotations

import json
import os
import sys
import uuid
from collections import deque
from concurrent.futures import (FIRST_COMPLETED, Future, ProcessPoolExecutor,
                                ThreadPoolExecutor, as_completed, wait)
from pathlib import Path
from typing import Any, Callable, Hashable, Iterator

from .runner import Job, _safe_local, _safe_zenoh, job_key, line_key

Line = dict[str, Any]


def warm() -> None:
    """Import what an episode needs (the four cores and every planner plug-in), once per
    worker process, so that no episode pays for it."""
    import services.compose  # noqa: F401
    import services.sensing.core  # noqa: F401
    import services.tracking.core  # noqa: F401
    import services.world.core  # noqa: F401
    from services.planner.base import load_plugins

    load_plugins()


class SideTasks:
    """Work added while a sweep runs, e.g. a scenario's figures once its episodes are in.

    On the local process pool the sweep's own workers run it (no second pool to start),
    before the episodes still waiting: the pool is fed a few tasks at a time, so that a
    task added now runs next. Elsewhere (one job, a Dask cluster, --via-zenoh) it runs in
    this process, between two finished episodes. ``done`` gets the task's future (its
    result or its exception) in this process, when the task has run."""

    def __init__(self) -> None:
        self._queue: deque[tuple[Callable, tuple, Callable[[Future], None]]] = deque()

    def add(self, fn: Callable, *args: Any, done: Callable[[Future], None]) -> None:
        """Queue ``fn(*args)`` (picklable, for the pool's workers)."""
        self._queue.append((fn, args, done))

    def __len__(self) -> int:
        return len(self._queue)

    def take(self) -> tuple[Callable, tuple, Callable[[Future], None]]:
        return self._queue.popleft()

    def run_here(self) -> None:
        """Run every queued task in this process, in order."""
        while self._queue:
            fn, args, done = self.take()
            fut: Future = Future()
            try:
                fut.set_result(fn(*args))
            except Exception as exc:  # noqa: BLE001 - handed to ``done``
                fut.set_exception(exc)
            done(fut)


def _serial_stream(jobs: list[Job], fn: Callable[[Job], Line],
                   side: SideTasks | None) -> Iterator[tuple[int, Line]]:
    for i, job in enumerate(jobs):
        yield i, fn(job)
        if side is not None:
            side.run_here()
    if side is not None:
        side.run_here()


def _process_stream(jobs: list[Job], n: int, side: SideTasks | None) -> Iterator[tuple[int, Line]]:
    """The jobs on ``n`` worker processes (started once, :func:`warm`), in completion
    order; at most n + 1 tasks are handed to the pool at a time (one waiting per worker
    is what the executor queues anyway), so that side tasks go before the jobs not yet
    handed over."""
    pool = ProcessPoolExecutor(max_workers=n, initializer=warm)
    todo = deque(enumerate(jobs))
    running: dict[Future, int] = {}
    done_of: dict[Future, Callable[[Future], None]] = {}

    def feed() -> None:
        while len(running) < n + 1:
            if side:
                fn, args, done = side.take()
                fut = pool.submit(fn, *args)
                running[fut], done_of[fut] = -1, done
            elif todo:
                i, job = todo.popleft()
                running[pool.submit(_safe_local, job)] = i
            else:
                return

    try:
        feed()
        while running:
            finished, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for fut in sorted(finished, key=running.__getitem__):
                i = running.pop(fut)
                if i < 0:
                    done_of.pop(fut)(fut)
                else:
                    yield i, fut.result()
            feed()
    finally:   # also when the sweep is stopped: drop the episodes not started
        pool.shutdown(wait=True, cancel_futures=True)


def _pool_stream(jobs: list[Job], n: int, via_zenoh: bool,
                 side: SideTasks | None = None) -> Iterator[tuple[int, Line]]:
    fn = _safe_zenoh if via_zenoh else _safe_local
    if not jobs and not side:
        return
    if n > 1 and not via_zenoh and (len(jobs) > 1 or side is not None):
        # side tasks may come: every worker; else no more workers than jobs
        yield from _process_stream(jobs, n if side is not None else min(n, len(jobs)), side)
    elif n == 1 or len(jobs) <= 1:
        yield from _serial_stream(jobs, fn, side)
    else:   # each worker thread waits on one ``goanav up`` at a time
        pool = ThreadPoolExecutor(max_workers=min(n, len(jobs)))
        try:
            futs = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
            for fut in as_completed(futs):
                yield futs[fut], fut.result()
                if side is not None:
                    side.run_here()
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        if side is not None:
            side.run_here()


def _dask_stream(jobs: list[Job], address: str,
                 side: SideTasks | None = None) -> Iterator[tuple[int, Line]]:
    """Every job as one task on the Dask cluster at ``address``, in completion order
    (side tasks run in this process)."""
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        raise RuntimeError("--cluster needs the 'distributed' package "
                           "(pip install 'goanav[cluster]')") from None
    tag = uuid.uuid4().hex[:8]
    with Client(address, set_as_default=False, timeout="30s") as client:
        futs = {client.submit(_safe_local, job, key=f"goanav-episode-{tag}-{i}", pure=False): i
                for i, job in enumerate(jobs)}
        for fut in dask_completed(list(futs), loop=client.loop):
            yield futs[fut], fut.result()
            if side is not None:
                side.run_here()
    if side is not None:
        side.run_here()


def stream(jobs: list[Job], n_jobs: int | None = None, *, via_zenoh: bool = False,
           cluster: str | None = None, progress: bool = False,
           side: SideTasks | None = None) -> Iterator[tuple[int, Line]]:
    """(index in ``jobs``, episode line) for every job, as each finishes. ``cluster``: a
    Dask scheduler address (e.g. tcp://127.0.0.1:8786); else ``n_jobs`` local workers
    (default all cores). ``side``: tasks added while it runs (:class:`SideTasks`); the
    stream ends when they have run too."""
    if cluster and via_zenoh:
        raise ValueError("--cluster runs the composed cores; it cannot be combined with --via-zenoh")
    n = max(1, n_jobs or os.cpu_count() or 1)
    it = _dask_stream(jobs, cluster, side) if cluster else _pool_stream(jobs, n, via_zenoh, side)
    from tqdm import tqdm

    with tqdm(total=len(jobs), unit="ep", desc="episodes", disable=not progress,
              file=sys.stderr) as bar:
        for i, line in it:
            bar.update(1)
            yield i, line


# --------------------------------------------------------------------------- the file
def read_done(path: str | Path) -> list[Line]:
    """The complete lines of an episodes.jsonl; a line cut short by a stop (not valid
    JSON) and ``outcome: "error"`` lines are left out (they are run again)."""
    p = Path(path)
    if not p.is_file():
        return []
    out = []
    for ln in p.read_text().splitlines():
        try:
            line = json.loads(ln)
        except ValueError:
            continue
        if isinstance(line, dict) and line.get("outcome") not in (None, "error"):
            out.append(line)
    return out


def _write_all(lines: list[Line], path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w") as f:
        for line in lines:
            f.write(json.dumps(line) + "\n")
    os.replace(tmp, path)


def run_sweep(jobs: list[Job], path: str | Path, n_jobs: int | None = None, *,
              via_zenoh: bool = False, cluster: str | None = None, resume: bool = False,
              progress: bool = False, on_line: Callable[[int, Line], None] | None = None,
              group: Callable[[Job], Hashable] | None = None,
              on_group: Callable[[Hashable, list[Line]], None] | None = None,
              side: SideTasks | None = None) -> list[Line]:
    """Run ``jobs``, appending each line to ``path`` (episodes.jsonl) as it finishes; at
    the end the file is rewritten in job order. ``resume``: keep the lines already in
    ``path`` whose episode (:func:`job_key`) is among ``jobs`` and run only the others
    (without it the file starts empty). Returns the lines in job order.

    ``on_line(i, line)``: each episode run, as it finishes. ``on_group(key, lines)``: once
    per ``group(job)`` key, as soon as every job of it has its line (kept or run), the
    lines in job order (e.g. a scenario's figures while the others still run, as
    ``side`` tasks: :class:`SideTasks`)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    keys = [job_key(j) for j in jobs]
    have: dict[tuple, Line] = {}
    if resume:
        wanted = set(keys)
        have = {line_key(ln): ln for ln in read_done(p) if line_key(ln) in wanted}
    todo = [i for i, k in enumerate(keys) if k not in have]
    if resume:
        print(f"goanav bench: --resume: {len(have)} episode(s) already in {p}, "
              f"{len(todo)} to run", file=sys.stderr)
    _write_all([have[k] for k in keys if k in have], p)
    lines: dict[int, Line] = {i: have[k] for i, k in enumerate(keys) if k in have}
    groups = _Groups(jobs, group, on_group, lines)
    with p.open("a") as f:
        for j, line in stream([jobs[i] for i in todo], n_jobs, via_zenoh=via_zenoh,
                              cluster=cluster, progress=progress, side=side):
            f.write(json.dumps(line) + "\n")
            f.flush()
            lines[todo[j]] = line
            if on_line is not None:
                on_line(todo[j], line)
            groups.add(todo[j])
    ordered = [lines[i] for i in range(len(jobs))]
    _write_all(ordered, p)
    return ordered


class _Groups:
    """``on_group`` of :func:`run_sweep`: the jobs of each key, called once when all are in."""

    def __init__(self, jobs: list[Job], group: Callable[[Job], Hashable] | None,
                 on_group: Callable[[Hashable, list[Line]], None] | None,
                 lines: dict[int, Line]) -> None:
        self.lines, self.on_group = lines, on_group
        self.key_of: dict[int, Hashable] = {}
        self.members: dict[Hashable, list[int]] = {}
        if on_group is None:
            return
        for i, job in enumerate(jobs):
            k = group(job) if group is not None else None
            self.key_of[i] = k
            self.members.setdefault(k, []).append(i)
        self.missing = {k: sum(i not in lines for i in ix) for k, ix in self.members.items()}
        for k in [k for k, n in self.missing.items() if n == 0]:   # every line kept
            self._call(k)

    def add(self, i: int) -> None:
        if self.on_group is None:
            return
        k = self.key_of[i]
        self.missing[k] -= 1
        if self.missing[k] == 0:
            self._call(k)

    def _call(self, k: Hashable) -> None:
        assert self.on_group is not None
        self.on_group(k, [self.lines[i] for i in self.members[k]])
