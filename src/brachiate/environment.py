"""The environment brachiate runs in, checked before anything imports numba.

numba reads NUMBA_NUM_THREADS once, when it is imported, and fails there with
a traceback for 0 or less (or warns and ignores a value that is not a number).
The package's ``__init__`` calls `check` first, so that the command can say so
in one line with exit status 2, and the API raises `EnvironmentSettingError`.
This module imports nothing of brachiate and nothing that imports numba.
"""

from __future__ import annotations

import os as _os
import sys as _sys


class EnvironmentSettingError(RuntimeError):
    """An environment variable that brachiate cannot run with (``NUMBA_NUM_THREADS=0``, say)."""


def _numba_threads_problem(environ) -> str | None:
    """What is wrong with NUMBA_NUM_THREADS in `environ`, or None: numba reads it when it is imported and
    fails there with a traceback (0 or less), or warns and ignores it (not an integer)."""
    value = environ.get("NUMBA_NUM_THREADS")
    if value is None:
        return None
    try:
        ok = int(value) >= 1
    except ValueError:
        ok = False
    if ok:
        return None
    n = _os.cpu_count() or 1
    return (f"NUMBA_NUM_THREADS={value!r} in the environment is not a thread count: numba needs a whole number "
            f">= 1 (this machine has {n} CPUs); unset it, or set one, e.g. NUMBA_NUM_THREADS={n}")


def _is_the_command() -> bool:
    """Whether this process is the `brachiate` command: its script, or ``python -m brachiate`` (sys.argv[0]
    is "-m" while the module is found, which imports this package)."""
    argv0 = _sys.argv[0] if _sys.argv else ""
    if argv0 == "-m":
        argv = list(getattr(_sys, "orig_argv", ()))
        return "-m" in argv[:-1] and argv[argv.index("-m") + 1] in ("brachiate", "brachiate.cli")
    return _os.path.basename(argv0) in ("brachiate", "brachiate.exe")


def check() -> None:
    """Refuse an environment numba cannot run with: one line and exit status 2 in the command,
    `EnvironmentSettingError` in the API."""
    problem = _numba_threads_problem(_os.environ)
    if problem is None:
        return
    if _is_the_command():  # in the command's style: cli.main cannot load to say it
        print(f"brachiate: error: {problem}", file=_sys.stderr)
        raise SystemExit(2)
    raise EnvironmentSettingError(problem)


def _is_llvmlite_half_made(unraisable) -> bool:
    """Whether an exception ignored in a ``__del__`` is llvmlite's on an object whose constructor was cut short.

    A stopping signal (SIGINT, SIGTERM: `runs.Interrupted`) that arrives while numba compiles can interrupt
    the constructor of an llvmlite object (a ``PassBuilder``, say) before it holds its handle; its
    ``__del__`` then fails with ``AttributeError: ... '_as_parameter_'`` when it is collected, and Python
    prints that as a traceback after the command's one line."""
    exc, obj = unraisable.exc_value, unraisable.object
    module = getattr(getattr(obj, "__func__", obj), "__module__", "") or ""
    return (isinstance(exc, AttributeError) and "_as_parameter_" in str(exc)
            and module.startswith("llvmlite."))


def quiet_llvmlite_teardown() -> None:
    """Drop only `_is_llvmlite_half_made`'s noise; every other ignored exception goes to the hook before."""
    before = _sys.unraisablehook

    def hook(unraisable) -> None:
        if not _is_llvmlite_half_made(unraisable):
            before(unraisable)

    _sys.unraisablehook = hook
