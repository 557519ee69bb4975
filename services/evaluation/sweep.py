"""Running a sweep of episodes: streamed back as they finish, written to episodes.jsonl as
they come (a stopped sweep keeps what it did), resumable, on the local process pool or on
a Dask distributed cluster.

    from services.evaluation.sweep import run_sweep
    rows = run_sweep(jobs, "out/bench/episodes.jsonl", n_jobs=2)              # process pool
    rows = run_sweep(jobs, path, cluster="tcp://127.0.0.1:8786", resume=True)  # Dask

The process pool's workers are started once per sweep and import the cores once
(:func:`warm`), then run episode after episode. On a cluster every episode is one Dask
task; a worker that dies loses only the episodes it was running, which the scheduler runs
again elsewhere (the same line: episodes are seeded). Either way an episode that raises
gives an ``outcome: "error"`` line instead of stopping the sweep.
"""
from __future__ import annotations

import json
import os
import sys
import uuid
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable, Iterator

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


def _pool_stream(jobs: list[Job], n: int, via_zenoh: bool) -> Iterator[tuple[int, Line]]:
    fn = _safe_zenoh if via_zenoh else _safe_local
    if n == 1 or len(jobs) <= 1:
        for i, job in enumerate(jobs):
            yield i, fn(job)
        return
    if via_zenoh:   # each worker thread waits on one ``goanav up`` at a time
        pool: Any = ThreadPoolExecutor(max_workers=min(n, len(jobs)))
    else:
        pool = ProcessPoolExecutor(max_workers=min(n, len(jobs)), initializer=warm)
    try:
        futs = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
        for fut in as_completed(futs):
            yield futs[fut], fut.result()
    finally:   # also when the sweep is stopped: drop the episodes not started
        pool.shutdown(wait=True, cancel_futures=True)


def _dask_stream(jobs: list[Job], address: str) -> Iterator[tuple[int, Line]]:
    """Every job as one task on the Dask cluster at ``address``, in completion order."""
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


def stream(jobs: list[Job], n_jobs: int | None = None, *, via_zenoh: bool = False,
           cluster: str | None = None, progress: bool = False) -> Iterator[tuple[int, Line]]:
    """(index in ``jobs``, episode line) for every job, as each finishes. ``cluster``: a
    Dask scheduler address (e.g. tcp://127.0.0.1:8786); else ``n_jobs`` local workers
    (default all cores)."""
    if cluster and via_zenoh:
        raise ValueError("--cluster runs the composed cores; it cannot be combined with --via-zenoh")
    n = max(1, n_jobs or os.cpu_count() or 1)
    it = _dask_stream(jobs, cluster) if cluster else _pool_stream(jobs, n, via_zenoh)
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
              progress: bool = False, on_line: Callable[[int, Line], None] | None = None
              ) -> list[Line]:
    """Run ``jobs``, appending each line to ``path`` (episodes.jsonl) as it finishes; at
    the end the file is rewritten in job order. ``resume``: keep the lines already in
    ``path`` whose episode (:func:`job_key`) is among ``jobs`` and run only the others
    (without it the file starts empty). Returns the lines in job order."""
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
    with p.open("a") as f:
        for j, line in stream([jobs[i] for i in todo], n_jobs, via_zenoh=via_zenoh,
                              cluster=cluster, progress=progress):
            f.write(json.dumps(line) + "\n")
            f.flush()
            lines[todo[j]] = line
            if on_line is not None:
                on_line(todo[j], line)
    ordered = [lines[i] for i in range(len(jobs))]
    _write_all(ordered, p)
    return ordered
