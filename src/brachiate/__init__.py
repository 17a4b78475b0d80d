"""brachiate: simulate and evolve a planar three-link brachiator (Timm & Lipson).

The model and the experiment are defined in docs/model.md; the physics is in
`brachiate.dynamics`, one brachiator's run in `brachiate.simulate`.

``brachiate.evolve`` is the subpackage of evolution (``brachiate.evolve.preset``,
``brachiate.evolve.EvolveConfig``, …) and, called, runs an experiment:
``brachiate.evolve(config, out=...)`` is ``brachiate.evolve.run.evolve``.
"""

from . import limits  # noqa: F401 - first: caps OpenBLAS's threads under ulimit -v, before NumPy loads

# isort: split
from . import evolve
from .body import PRESETS, Body, BodyError, get_body
from .evolve import BrachiationProblem, ConfigError, EvolveConfig, EvolveRun, resume
from .genome import GENE_NAMES, GenomeBounds
from .simulate import (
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
