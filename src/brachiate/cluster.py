"""Dask: connecting to a scheduler (or starting a local cluster) and evaluating populations in chunks.

Everything that crosses to a worker is a module-level function of plain data
(NumPy arrays, frozen dataclasses), so any `dask worker` with brachiate
installed can run it. Results do not depend on where a row was simulated:
`evaluate` is row-independent, so chunked evaluation on a cluster returns
exactly what local evaluation returns.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os

import numpy as np

from .simulate import Settings, evaluate

CONNECT_TIMEOUT_S = 10.0


class ClusterError(RuntimeError):
    """A scheduler that does not answer, or a cluster that cannot start."""


@contextlib.contextmanager
def client(*, scheduler: str | None = None, local: int | None = None, threads_per_worker: int | None = None):
    """A `distributed.Client`: connected to `scheduler`, or to a new local cluster of `local` workers.

    The connection attempt is bounded (10 s); a scheduler that does not
    answer raises ClusterError instead of hanging.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            c = Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as e:
            raise ClusterError(f"scheduler {scheduler} does not answer ({type(e).__name__}: {e})") from None
        try:
            yield c
        finally:
            c.close()
        return
    n = local or 1
    threads = threads_per_worker or max(1, (os.cpu_count() or 1) // n)
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        host="127.0.0.1",
        env={"NUMBA_NUM_THREADS": str(threads)},
        silence_logs=logging.ERROR,
    )
    c = Client(cluster, set_as_default=False)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


def _evaluate_chunk(X: np.ndarray, body, settings: Settings) -> dict[str, np.ndarray]:
    return evaluate(X, body=body, settings=settings)


class DaskEvaluator:
    """Evaluate a population on a Dask cluster in chunks of rows; same results as `evaluate`."""

    def __init__(self, dask_client, *, chunk_size: int | None = None) -> None:
        self.client = dask_client
        self.chunk_size = chunk_size
        self.last_tasks = 0  # how many tasks the last population was split into

    def __call__(self, X: np.ndarray, *, body, settings: Settings) -> dict[str, np.ndarray]:
        n = len(X)
        if n == 0:
            return evaluate(X, body=body, settings=settings)
        size = self.chunk_size
        if size is None:
            workers = max(1, sum(self.client.nthreads().values()))
            size = max(1, math.ceil(n / (4 * workers)))
        chunks = [X[i : i + size] for i in range(0, n, size)]
        self.last_tasks = len(chunks)
        futures = self.client.map(_evaluate_chunk, chunks, body=body, settings=settings, pure=False)
        parts = self.client.gather(futures)
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
