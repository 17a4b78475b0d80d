"""The first sweep and the first ``evolve --scheduler`` on a machine: workers whose numba cache is empty.

Every other cluster test runs after the kernels were compiled into the
worktree's cache, so its workers only load them. Here each worker starts
with an empty cache (``NUMBA_CACHE_DIR`` pointing at an empty folder) and
compiles the kernels itself, as on a new machine or after an edit of a
kernel. The cold compile is the cost of the test; the two parts run at once,
each with its own cache, so that their compiles overlap.
"""

from __future__ import annotations

import os
import subprocess
import time

import pyarrow.parquet as pq
import pytest

from .test_cluster import DASK, Processes, free_port


@pytest.fixture
def procs():
    ps = Processes()
    try:
        yield ps
    finally:
        ps.stop()


def _cached_kernels(cache) -> list:
    return sorted(p.name for p in cache.rglob("*.nbi"))


@pytest.mark.slow
def test_a_cold_sweep_and_a_cold_scheduler_run_both_finish(cli, procs, tmp_path):
    """A sweep on a local cluster and ``evolve --scheduler`` on a ``dask worker`` (with its nanny, the
    default), every worker starting with an empty numba cache: both exit 0 with every run finished.

    The sweep's parent has NUMBA_NUM_THREADS=1 and one worker, which gets the machine's CPU count as its
    thread count: a worker that read the variable at import and was given another value later (a Nanny's
    ``env`` is set only after the process has started) failed at its first compilation, on any machine
    with more than one CPU.
    """
    sweep_cache, worker_cache = tmp_path / "cache-sweep", tmp_path / "cache-worker"
    sweep_cache.mkdir()
    worker_cache.mkdir()
    sweep_file = tmp_path / "grid.toml"
    sweep_file.write_text('preset = "paper"\npopulation = 8\ngenerations = 2\n[grid]\nseed = [950, 951]\n')
    out = tmp_path / "sweep"
    t0 = time.monotonic()
    sweep = subprocess.Popen([cli, "sweep", str(sweep_file), "--local", "1", "--out", str(out), "--quiet",
                              "--no-report"], env=dict(os.environ, NUMBA_CACHE_DIR=str(sweep_cache),
                                                       NUMBA_NUM_THREADS="1"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    procs.procs.append(sweep)  # killed at teardown if the test fails before it ends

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

    stdout, stderr = sweep.communicate(timeout=600)
    print(f"cold sweep and scheduler run: {time.monotonic() - t0:.0f} s")
    assert sweep.returncode == 0, stderr
    assert "(2 finished, 0 failed)" in stdout
    table = pq.read_table(out / "sweep.parquet").to_pylist()
    assert [r["status"] for r in table] == ["finished", "finished"]
    assert _cached_kernels(sweep_cache), "nothing was compiled: the cache was not cold"
