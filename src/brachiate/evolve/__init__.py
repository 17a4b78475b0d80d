"""Evolution of brachiators (docs/model.md, Evolution): the paper's algorithm, baselines, run folders.

- `config`: the settings of a run, presets, TOML validation;
- `selection`: Pareto fronts, the breeding pool, the elites (pymoo sorting);
- `operators`: crossover and mutation;
- `problem`: `BrachiationProblem`, the problem as a pymoo `Problem`;
- `algorithms`: one module an algorithm (paper, random search, four of pymoo's, ε-constraint CMA-ES);
- `registry`: the algorithms by name, from their declarations;
- `run`: the generation loop, checkpoints and resume.

The package is also the function: ``brachiate.evolve(config, out=...)`` calls
`run.evolve`, so that ``brachiate.evolve`` can be both the subpackage (its
``preset``, ``EvolveConfig``, ``run``, …) and the entry point API users have
always called (the module's class is swapped for a callable one,
as Python's data model allows for modules).
"""

import sys
import types

from .config import ALGORITHMS, PRESET_NAMES, ConfigError, EvolveConfig, preset, resolve
from .problem import BrachiationProblem
from .run import EvolveRun, evolve, hypervolume, load_config, resume

__all__ = [
    "ALGORITHMS",
    "PRESET_NAMES",
    "BrachiationProblem",
    "ConfigError",
    "EvolveConfig",
    "EvolveRun",
    "evolve",
    "hypervolume",
    "load_config",
    "preset",
    "resolve",
    "resume",
]


class _CallableModule(types.ModuleType):
    """This package, callable as `run.evolve` (its signature and docstring, through ``__wrapped__``)."""

    def __call__(self, *args, **kwargs):
        return evolve(*args, **kwargs)


__wrapped__ = evolve  # inspect.signature(brachiate.evolve) is the function's
sys.modules[__name__].__class__ = _CallableModule
