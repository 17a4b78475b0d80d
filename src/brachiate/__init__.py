"""brachiate: simulate and evolve a planar three-link brachiator (Timm & Lipson).

The model and the experiment are defined in docs/model.md; the physics is in
`brachiate.dynamics`, one brachiator's run in `brachiate.simulate`.

``brachiate.evolve`` is the subpackage of evolution (``brachiate.evolve.preset``,
``brachiate.evolve.EvolveConfig``, …) and, called, runs an experiment:
``brachiate.evolve(config, out=...)`` is ``brachiate.evolve.run.evolve``.
"""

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


_problem = _numba_threads_problem(_os.environ)  # before anything imports numba
if _problem is not None:
    if _is_the_command():  # in the command's style, one line and exit status 2: cli.main cannot load to say it
        print(f"brachiate: error: {_problem}", file=_sys.stderr)
        raise SystemExit(2)
    raise EnvironmentSettingError(_problem)

from . import evolve  # noqa: E402 - after the environment is checked
from .body import PRESETS, Body, BodyError, get_body  # noqa: E402
from .evolve import BrachiationProblem, ConfigError, EvolveConfig, EvolveRun, resume  # noqa: E402
from .genome import GENE_NAMES, GenomeBounds  # noqa: E402
from .simulate import (  # noqa: E402
    GENOME_SIZE,
    STOP_REASONS,
    GenomeError,
    Grab,
    Result,
    Settings,
    SettingsError,
    Trajectory,
    evaluate,
    simulate,
)

__version__ = "0.1.0"

__all__ = [
    "Body",
    "BrachiationProblem",
    "ConfigError",
    "EnvironmentSettingError",
    "EvolveConfig",
    "EvolveRun",
    "GENE_NAMES",
    "GenomeBounds",
    "BodyError",
    "GENOME_SIZE",
    "GenomeError",
    "Grab",
    "PRESETS",
    "Result",
    "STOP_REASONS",
    "Settings",
    "SettingsError",
    "Trajectory",
    "evaluate",
    "evolve",
    "resume",
    "get_body",
    "simulate",
]
