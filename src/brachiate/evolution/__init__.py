"""Evolution of brachiators (docs/model.md, Evolution): the paper's algorithm, baselines, run folders.

- `config`: the settings of a run, presets, TOML validation;
- `selection`: Pareto fronts, the breeding pool, the elites (pymoo sorting);
- `operators`: crossover and mutation;
- `problem`: `BrachiationProblem`, the problem as a pymoo `Problem`;
- `algorithms`: one module an algorithm (paper, random search, four of pymoo's, ε-constraint CMA-ES);
- `registry`: the algorithms by name, from their declarations;
- `run`: the generation loop, checkpoints and resume.

The entry point, ``brachiate.evolve(config, out=...)``, is `run.evolve`.
"""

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

