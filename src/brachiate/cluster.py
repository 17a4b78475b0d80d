"""Dask: connecting to a scheduler (or starting a local cluster) and evaluating populations in chunks.

Everything that crosses to a worker is a module-level function of plain data
(NumPy arrays, frozen dataclasses), so any `dask worker` with brachiate
installed can run it. Results do not depend on where a row was simulated:
`evaluate` is row-independent, so chunked evaluation on a cluster returns
exactly what local evaluation returns.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import math
import os

import numpy as np

from .limits import open_file_limit
from .simulation import Settings, evaluate

CONNECT_TIMEOUT_S = 10.0

#: The address forms a scheduler may be given in (docs/cluster.md).
ADDRESS_FORMS = "tcp://HOST:PORT, tls://HOST:PORT, ws://HOST:PORT, wss://HOST:PORT, inproc://IP/PID/N or HOST:PORT"
_SCHEMES = ("tcp", "tls", "ws", "wss", "inproc")


class ClusterError(RuntimeError):
    """A scheduler that does not answer, a malformed address, or a cluster that cannot start."""


def check_address(address: str) -> tuple[str, str, int | None]:
    """(scheme, host, port) of a scheduler address, or ClusterError naming the allowed forms.

    Checked before anything connects, so a typo is refused at once rather than
    after a connection attempt; ``HOST:PORT`` is ``tcp://HOST:PORT``.
    """
    from distributed.comm.addressing import parse_host_port

    if not isinstance(address, str) or not address or address != address.strip():
        raise ClusterError(f"scheduler address {address!r} is not an address; give {ADDRESS_FORMS}")
    scheme, _, loc = address.partition("://") if "://" in address else ("tcp", "", address)
    if scheme not in _SCHEMES:
        raise ClusterError(f"scheduler address {address!r}: unknown scheme {scheme!r}; give {ADDRESS_FORMS}")
    if scheme == "inproc":  # a scheduler in this same process: inproc://IP/PID/N
        parts = loc.split("/")
        if len(parts) != 3 or not all(parts) or not parts[1].isdigit() or not parts[2].isdigit():
            raise ClusterError(f"scheduler address {address!r}: not an inproc://IP/PID/N address")
        return scheme, loc, None
    try:
        host, port = parse_host_port(loc)
    except ValueError:
        raise ClusterError(f"scheduler address {address!r} needs a host and a port; give {ADDRESS_FORMS}") from None
    if not host or "/" in host or not 0 < port < 65536:
        raise ClusterError(f"scheduler address {address!r}: bad host or port; give {ADDRESS_FORMS}")
    return scheme, host, port


def check_scheduler(address: str) -> None:
    """ClusterError unless `address` is well formed and something listens there: a check made before
    anything is written, so that a bad ``--scheduler`` leaves no folder behind."""
    _, host, port = check_address(address)
    if port is not None:
        _reachable(address, host, port)


def _reachable(address: str, host: str, port: int) -> None:
    """ClusterError at once when nothing listens at host:port (distributed would retry for the whole timeout)."""
    import socket

    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S):
            pass
    except socket.gaierror as e:
        raise ClusterError(f"scheduler {address} does not answer (unknown host {host!r}: {e.strerror})") from None
    except ConnectionRefusedError:
        raise ClusterError(f"scheduler {address} does not answer (connection refused)") from None
    except TimeoutError:
        raise ClusterError(f"scheduler {address} does not answer (no reply in {CONNECT_TIMEOUT_S:g} s)") from None
    except OSError as e:
        raise ClusterError(f"scheduler {address} does not answer ({e.strerror or e})") from None


def _connect(address: str):
    """A `distributed.Client` of the scheduler at `address`, or ClusterError; none is left behind on failure.

    A Client whose constructor fails is otherwise left half-started, and its
    ``__del__`` later hangs for 20 s and prints a traceback.
    """
    from distributed import Client
    from distributed.utils import sync

    made = []

    class _Client(Client):
        def start(self, **kwargs):
            # Client.start, bounded: a server that accepts the connection but never speaks Dask's protocol
            # (an HTTP server, say) would otherwise hold the handshake for ever.
            made.append(self)
            if self.status != "newly-created":
                return
            self._loop_runner.start()
            sync(self.loop, self._start, callback_timeout=CONNECT_TIMEOUT_S + 2, **kwargs)

    try:
        return _Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except Exception as e:  # noqa: BLE001 - any failure to connect is the scheduler's, in one line
        for c in made:
            _abandon(c)
        raise ClusterError(f"scheduler {address} does not answer ({type(e).__name__}: {e})") from None


def _abandon(c) -> None:
    """Stop a Client whose start failed, and mark it closed so that its __del__ does nothing."""
    with contextlib.suppress(Exception):
        if c.status not in ("closed", "newly-created"):
            c.status = "closed"
        c._loop_runner.stop()


#: Open files a local cluster's parent process needs: a base, and more for each worker (its nanny, its
#: process's pipes and the connections of scheduler, nanny, worker and client); with a margin over what a
#: sweep was seen to hold open.
OPEN_FILES_BASE = 32
OPEN_FILES_PER_WORKER = 16


def open_files_needed(workers: int) -> int:
    """The open-file limit a local cluster of `workers` workers needs in this process."""
    return OPEN_FILES_BASE + OPEN_FILES_PER_WORKER * workers


def check_open_files(workers: int) -> None:
    """ClusterError if this process's open-file limit (RLIMIT_NOFILE, ``ulimit -n``) is too low for a local
    cluster of `workers` workers: checked before it starts, since distributed then fails deep inside."""
    soft = open_file_limit()
    need = open_files_needed(workers)
    if soft is not None and soft < need:
        raise ClusterError(f"the open-file limit is {soft}, too low for a local cluster of {workers} "
                           f"worker{'s' if workers != 1 else ''} (it needs at least {need}): raise it with "
                           f"ulimit -n {need}, or start fewer workers")


@contextlib.contextmanager
def client(*, scheduler: str | None = None, local: int | None = None, threads_per_worker: int | None = None):
    """A `distributed.Client`: connected to `scheduler`, or to a new local cluster of `local` workers.

    The address is checked first (`check_address`); the connection attempt is
    bounded (10 s); a scheduler that does not answer raises ClusterError
    instead of hanging. A local cluster's open-file limit is checked before it
    starts (`check_open_files`), and its workers get ``NUMBA_NUM_THREADS``
    before they start (`_before_spawn`).
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ClusterError("Dask is not installed: pip install 'brachiate[cluster]'") from None

    if scheduler is not None:
        check_scheduler(scheduler)
        c = _connect(scheduler)
        try:
            yield c
        finally:
            c.close()
        return
    n = local or 1
    check_open_files(n)
    threads = threads_per_worker or max(1, (os.cpu_count() or 1) // n)
    with _before_spawn(NUMBA_NUM_THREADS=str(threads)):
        cluster = LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            # no dashboard, and its HTTP server on a free port: on 8787, which another cluster may hold, it warns
            scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            host="127.0.0.1",
            # a failed run is one line of the sweep's, not a worker's log with its traceback as well
            silence_logs=logging.CRITICAL,
        )
    c = Client(cluster, set_as_default=False)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


@contextlib.contextmanager
def _before_spawn(**variables: str):
    """Environment variables that a local cluster's worker processes get before they start.

    numba reads NUMBA_NUM_THREADS once, when it is imported, and again at every
    compilation (``numba.core.config.reload_config``), which raises if the value
    has changed since its threads were launched. A Nanny's ``env`` is set in the
    worker only after the process has started, and a spawned worker has by then
    imported numba: spawning re-imports the parent's ``__main__`` (the
    ``brachiate`` script, or any script that imports brachiate), so its numba
    read the variable before the ``env`` was set (this process's value, or the
    CPU count) and launches its threads with that count. With a warm cache
    nothing compiles and the worker runs on the wrong count unnoticed; with a
    cold one its first compilation raises. So the variables go in distributed's
    pre-spawn environment, which the Nanny sets in this process before each
    spawn (a worker restarted after a crash gets them too, and leaves them set
    here). Distributed lets this process's environment override that config,
    so they are set here too while the workers start, then put back.
    """
    import dask

    saved = {k: os.environ.get(k) for k in variables}
    os.environ.update(variables)
    try:
        with dask.config.set({f"distributed.nanny.pre-spawn-environ.{k}": v for k, v in variables.items()}):
            yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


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


@contextlib.contextmanager
def evaluator(*, device: str = "cpu", scheduler: str | None = None, chunk_size: int | None = None):
    """What evaluates a run's populations (`evolution.evolve`'s ``evaluator``), for the block: None (this
    process's threads), the GPU's kernel (``device="cuda"``) or a `DaskEvaluator` on the cluster at
    ``scheduler``, in chunks of ``chunk_size`` rows (default: four tasks a thread). ClusterError for a
    scheduler that cannot be reached or a GPU with a scheduler; the client is closed when the block ends."""
    if device == "cuda" and scheduler is not None:
        raise ClusterError("the GPU and a Dask scheduler cannot be combined (each evaluates the population)")
    if scheduler is None:
        yield functools.partial(evaluate, device="cuda") if device == "cuda" else None
        return
    with client(scheduler=scheduler) as c:
        yield DaskEvaluator(c, chunk_size=chunk_size)
