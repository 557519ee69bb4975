"""goanav bench on a Dask cluster (LocalCluster on loopback, two worker processes): the
same lines as the process pool, and a worker killed mid-sweep does not lose the sweep."""
from __future__ import annotations

import os
import signal

import pytest

from services.evaluation.runner import make_jobs, strip_timings
from services.evaluation.sweep import run_sweep

from .conftest import FAST

distributed = pytest.importorskip("distributed")

pytestmark = [pytest.mark.slow,
              pytest.mark.filterwarnings("ignore:Port 8787 is already in use")]  # another cluster


def test_cluster_lines_equal_the_pool_lines_even_when_a_worker_dies(tiny, tmp_path):
    jobs = make_jobs([tiny], ["goa"], 3, 5, FAST, perception="truth")   # truth: quick
    pool_rows = run_sweep(jobs, tmp_path / "pool.jsonl", n_jobs=2)
    with distributed.LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1,
                                  processes=True, dashboard_address=None,
                                  scheduler_port=0) as cluster, \
            distributed.Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        killed: list[int] = []

        def kill_one(i, line):
            if not killed:                          # after the first episode: kill a worker
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        rows = run_sweep(jobs, tmp_path / "cluster.jsonl", cluster=cluster.scheduler_address,
                         on_line=kill_one)
    assert killed
    assert [strip_timings(r) for r in rows] == [strip_timings(r) for r in pool_rows]
    assert all(r["outcome"] != "error" for r in rows)
