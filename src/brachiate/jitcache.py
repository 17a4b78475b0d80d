"""numba's cache for a module's kernels: keyed on every source file they inline, and filled on two cores at once.

This module knows numba, not the simulator: it imports nothing of brachiate but the generic
`brachiate.children`.
The module that owns the kernels (`brachiate.lanes`) names them and their
argument types in a module-level ``SIGNATURES`` dict, ``{function name:
tuple of numba types}``, and calls the two functions here:

* `key_on_sources(globals(), files)`: numba keys a cached function on its
  own file (modification time and size) and its own bytecode. A module that
  inlines and links functions of another (`brachiate.lanes` those of
  `brachiate.dynamics`) would keep serving kernels compiled before an edit
  of the other file, and results would be silently stale. This adds the
  hash of those files to the key of every cached function of the module
  (tests/test_jitcache.py edits dynamics.py and sees the result change).
* `prepare(module, here=..., helper=...)`: numba compiles on one core, under
  one lock per process. With an empty cache, the functions named in
  ``helper`` are compiled by a helper process
  (``python -m brachiate.jitcache brachiate.lanes slow_step``), which writes
  them to numba's cache, while this process compiles those named in
  ``here``; then this process loads the helper's work from the cache. The
  compiled code is the same either way, so results do not depend on whether
  the helper ran (tests/test_jitcache.py). Once per module and process.

With a warm cache, one CPU, numba's JIT disabled, a helper that fails, or
``BRACHIATE_JIT_HELPER=0`` in the environment (for Dask workers, pytest-xdist
and anything else that must not get child processes), nothing changes but
the time: this process compiles what it lacks itself. A helper whose parent
dies stops within 0.1 s.

Both rely on numba internals (a dispatcher's ``_cache``, FunctionCache's
``_index_key``, the cache's ``load_overload``): they are used in the one
section below, and only with a numba of the versions in NUMBA_KNOWN_TO_WORK;
any other version is refused at import, loudly, rather than caching wrong.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import subprocess
import sys
import threading
from pathlib import Path

import numba
from numba import config

from .children import die_with_parent

HELPER_TIMEOUT_S = 300.0

# --- numba internals: every use of them is in this section ---------------------------------------
NUMBA_KNOWN_TO_WORK = ((0, 60), (0, 69))  # [low, high): the versions whose caching internals this was checked on


def check_numba_version(version: str | None = None) -> None:
    """Refuse a numba whose caching internals this module was not checked against."""
    version = numba.__version__ if version is None else version
    low, high = NUMBA_KNOWN_TO_WORK
    try:
        found = tuple(int(p) for p in version.split(".")[:2])
    except ValueError:
        found = (-1,)
    if not low <= found < high:
        raise RuntimeError(
            f"brachiate.jitcache uses numba's caching internals, known to work for numba "
            f">={low[0]}.{low[1]},<{high[0]}.{high[1]}; found numba {version}. Install a numba in that range, "
            f"or check FunctionCache._index_key, Dispatcher._cache and Cache.load_overload in this numba "
            f"and widen NUMBA_KNOWN_TO_WORK."
        )


check_numba_version()

from numba.core.caching import FunctionCache  # noqa: E402 - only a numba that passed the check
from numba.core.registry import CPUDispatcher  # noqa: E402


def _cached_functions(namespace: dict) -> list:
    """The dispatchers defined in a module (its globals) with ``cache=True``."""
    module = namespace["__name__"]
    return [f for f in list(namespace.values())
            if isinstance(f, CPUDispatcher) and f.py_func.__module__ == module
            and isinstance(getattr(f, "_cache", None), FunctionCache)]  # cache=True: numba's enable_caching


def _key_also_on(dispatcher, digest: str) -> None:
    class SourcesCache(FunctionCache):
        def _index_key(self, sig, codegen):
            return (*super()._index_key(sig, codegen), digest)

    dispatcher._cache = SourcesCache(dispatcher.py_func)


def _in_cache(dispatcher, signature: tuple) -> bool:
    """Whether numba's cache holds `dispatcher` compiled for `signature` (loading nothing into it)."""
    cache = getattr(dispatcher, "_cache", None)
    if cache is None or not hasattr(cache, "load_overload"):
        return True  # no way to tell: assume warm, compile here as numba would
    try:
        return cache.load_overload(signature, dispatcher.targetctx) is not None
    except Exception:  # noqa: BLE001 - an unreadable cache is a cold one; numba will say more if it matters
        return False


# --- the two services -----------------------------------------------------------------------------
def key_on_sources(namespace: dict, sources: list[str]) -> None:
    """Key numba's cache of every cached function defined in `namespace` (a module's globals) also on
    the contents of the files `sources`."""
    digest = hashlib.sha256(b"".join(Path(p).read_bytes() for p in sources)).hexdigest()
    for f in _cached_functions(namespace):
        _key_also_on(f, digest)


_lock = threading.Lock()
_prepared: set[str] = set()


def prepare(module: str, *, here: tuple[str, ...], helper: tuple[str, ...]) -> None:
    """Compile (or load from numba's cache) the functions `here` and `helper` of `module` for their types
    in ``module.SIGNATURES``; with a cold cache, those in `helper` in a helper process meanwhile."""
    with _lock:
        if module not in _prepared:
            _prepare(importlib.import_module(module), here, helper)
            _prepared.add(module)


def _prepare(mod, here: tuple[str, ...], helper: tuple[str, ...]) -> None:
    if config.DISABLE_JIT:
        return
    sigs = mod.SIGNATURES
    cold = [name for name in helper
            if not getattr(mod, name).overloads and not _in_cache(getattr(mod, name), sigs[name])]
    if not cold:
        return
    process = None
    if (os.cpu_count() or 1) > 1 and sys.executable and os.environ.get("BRACHIATE_JIT_HELPER", "1") != "0":
        # The helper must compile these very source files (numba's cache is keyed by them): the same import root.
        package = sys.modules[mod.__name__.partition(".")[0]]
        root = Path(package.__file__).resolve().parents[1 if package.__file__.endswith("__init__.py") else 0]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(root), os.environ.get("PYTHONPATH")) if p),
                   BRACHIATE_JIT_PARENT=str(os.getpid()))
        try:
            process = subprocess.Popen(
                [sys.executable, "-m", __spec__.name, mod.__name__, *cold], env=env,
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )
        except (OSError, ValueError):
            process = None
    for name in here:
        getattr(mod, name).compile(sigs[name])
    if process is not None:
        try:
            process.wait(timeout=HELPER_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    for name in helper:
        getattr(mod, name).compile(sigs[name])  # from the cache the helper wrote, or compiled here if it did not


def _helper(module: str, names: list[str]) -> None:
    die_with_parent(int(os.environ.get("BRACHIATE_JIT_PARENT", "0")))
    mod = importlib.import_module(module)
    for name in names:
        getattr(mod, name).compile(mod.SIGNATURES[name])


if __name__ == "__main__":
    _helper(sys.argv[1], sys.argv[2:])
