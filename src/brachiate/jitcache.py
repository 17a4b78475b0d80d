"""numba's cache for the run loop: keyed on every source file it inlines, and filled on two cores at once.

numba keys a cached function on its own file (modification time and size)
and its own bytecode. `brachiate.lanes` inlines and links functions of
`brachiate.dynamics`, so an edit of the physics there would leave the lanes'
cached kernels as they were, and results silently stale. `key_on_sources`
adds the hash of those other files to the key of every cached function of a
module (tests/test_jitcache.py edits dynamics.py and sees the result change).

numba compiles on one core, under one lock per process. With an empty JIT
cache the run loop takes ~8 s to compile on this project's 2-core reference
machine, most of it in two independent parts: the vector kernel with the
lanes' setup (`lanes.lanes_step`, `lanes.init_lane`) and the scalar slow path
(`lanes.slow_step` and what it calls). `prepare` compiles the second part in
a helper process, which writes it to numba's cache, while this process
compiles the first; the drivers (`lanes.run_lanes`, `lanes.run_brachiator`)
then find the slow path in the cache. The compiled code is the same either
way, so results do not depend on whether this ran (tests/test_jitcache.py).

With a warm cache, one CPU, numba's JIT disabled, a helper that fails, or
``BRACHIATE_JIT_HELPER=0`` in the environment (for Dask workers, pytest-xdist
and anything else that must not get child processes), nothing changes but
the time: this process compiles what it lacks itself. A helper whose parent
dies stops within 0.1 s.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import threading
from pathlib import Path

from numba import config, types
from numba.core.caching import FunctionCache
from numba.core.registry import CPUDispatcher

_A1 = types.float64[::1]
_A2 = types.float64[:, ::1]
_I8 = types.int64
_F8 = types.float64

# The types the drivers call these with: (z, j, stride, genome, k, s, grabs, traj, result) and so on.
SLOW_STEP = (_A1, _I8, _I8, _A1, _A1, _A1, _A2, _A2, _A1)
LANES_STEP = (_A1, _I8, types.UniTuple(_F8, 8), _F8, _F8, _F8, _F8, _F8)
INIT_LANE = (_A1, _I8, _I8, _A1, _A1, _A1, _A2, _A1)

HELPER_TIMEOUT_S = 300.0


def key_on_sources(namespace: dict, sources: list[str]) -> None:
    """Key numba's cache of every cached function defined in `namespace` (a module's globals) also on
    the contents of the files `sources`."""
    digest = hashlib.sha256(b"".join(Path(p).read_bytes() for p in sources)).hexdigest()

    class SourcesCache(FunctionCache):
        def _index_key(self, sig, codegen):
            return (*super()._index_key(sig, codegen), digest)

    module = namespace["__name__"]
    for f in list(namespace.values()):
        if (isinstance(f, CPUDispatcher) and f.py_func.__module__ == module
                and isinstance(getattr(f, "_cache", None), FunctionCache)):  # cache=True: numba's enable_caching
            f._cache = SourcesCache(f.py_func)
_lock = threading.Lock()
_prepared = False


def _slow_step_is_cached() -> bool:
    from . import lanes

    cache = getattr(lanes.slow_step, "_cache", None)
    if cache is None or not hasattr(cache, "load_overload"):
        return True  # no way to tell: assume warm, compile here as numba would
    try:
        return cache.load_overload(SLOW_STEP, lanes.slow_step.targetctx) is not None
    except Exception:  # noqa: BLE001 - an unreadable cache is a cold one; numba will say more if it matters
        return False


def prepare() -> None:
    """Compile (or load from numba's cache) the parts of the run loop; once per process."""
    global _prepared
    with _lock:
        if not _prepared:
            _prepare()
            _prepared = True


def _prepare() -> None:
    if config.DISABLE_JIT:
        return
    from . import lanes

    if lanes.slow_step.overloads or _slow_step_is_cached():
        return
    helper = None
    if (os.cpu_count() or 1) > 1 and sys.executable and os.environ.get("BRACHIATE_JIT_HELPER", "1") != "0":
        # The helper must compile these very source files (numba's cache is keyed by them).
        here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH")) if p),
                   BRACHIATE_JIT_PARENT=str(os.getpid()))
        try:
            helper = subprocess.Popen(
                [sys.executable, "-m", "brachiate.jitcache"], env=env,
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )
        except (OSError, ValueError):
            helper = None
    lanes.lanes_step.compile(LANES_STEP)
    lanes.init_lane.compile(INIT_LANE)
    if helper is not None:
        try:
            helper.wait(timeout=HELPER_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            helper.kill()
            helper.wait()
    lanes.slow_step.compile(SLOW_STEP)  # from the cache the helper wrote, or compiled here if it did not


def _helper() -> None:
    _die_with_parent(int(os.environ.get("BRACHIATE_JIT_PARENT", "0")))
    from . import lanes

    lanes.slow_step.compile(SLOW_STEP)


def _die_with_parent(parent: int) -> None:
    """A helper whose parent died (a SIGKILL, say) stops at once instead of compiling on for nobody."""
    if parent <= 0:
        return

    def watch() -> None:
        import time

        while os.getppid() == parent:
            time.sleep(0.1)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


if __name__ == "__main__":
    _helper()
