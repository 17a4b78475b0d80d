"""The first ``evolve --scheduler`` on a machine: a Dask worker whose numba cache is empty.

Every other cluster test runs after the kernels were compiled into the
worktree's cache, so its workers only load them. Here the worker starts
with an empty cache (``NUMBA_CACHE_DIR`` pointing at an empty folder) and
compiles the kernels itself, as on a new machine or after an edit of a
kernel. The first sweep on a machine, on a local cluster whose workers start
with an empty cache, is the README's sweep in tests/test_first_time.py
(`test_the_readme_sweep_is_a_first_sweep_on_several_cold_workers`), and the
thread count those workers get is
tests/test_cluster.py's `test_local_workers_run_numba_on_the_thread_count_they_were_given`.
"""

from __future__ import annotations

import os
import subprocess
import time

import pytest

from .test_cluster import DASK, free_port


def _cached_kernels(cache) -> list:
    return sorted(p.name for p in cache.rglob("*.nbi"))


@pytest.mark.slow
def test_a_cold_scheduler_run_finishes(cli, procs, tmp_path):
    """``evolve --scheduler`` on a ``dask worker`` (with its nanny, the default) that starts with an empty numba
    cache: it exits 0 with the run finished, and the worker compiled the kernels into its cache."""
    worker_cache = tmp_path / "cache-worker"
    worker_cache.mkdir()
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    cold = {"env": {"NUMBA_CACHE_DIR": str(worker_cache)}}
    procs.start([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"], **cold)
    procs.start([DASK, "worker", address, "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"], **cold)
    from distributed import Client

    deadline = time.monotonic() + 120
    while True:
        try:
            with Client(address, timeout=5, set_as_default=False) as c:
                c.wait_for_workers(1, timeout=120)
            break
        except OSError:
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.3)
    assert _cached_kernels(worker_cache) == []  # still cold when the run starts
    evolve = subprocess.run([cli, "evolve", "--preset", "paper", "--population", "8", "--generations", "2",
                             "--seed", "950", "--out", str(tmp_path / "evolve"), "--scheduler", address, "--quiet",
                             "--no-report"], env=dict(os.environ, NUMBA_CACHE_DIR=str(worker_cache)),
                            capture_output=True, text=True, timeout=600)
    assert evolve.returncode == 0, evolve.stderr
    assert (tmp_path / "evolve" / "best.json").is_file()
    assert _cached_kernels(worker_cache), "nothing was compiled: the cache was not cold"
