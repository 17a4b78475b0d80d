"""brachiate: simulate and evolve a planar three-link brachiator (Timm & Lipson).

The model and the experiment are defined in docs/model.md; the physics is in
`brachiate.dynamics`, one brachiator's run in `brachiate.simulation`.

The package's public functions are named for what they do and its modules
for what they hold, so that no name is both: ``brachiate.simulate`` is the
function of the module ``brachiate.simulation``, and ``brachiate.evolve``
(``brachiate.evolution.run.evolve``) runs an experiment, whose settings and
parts are the subpackage ``brachiate.evolution`` (``brachiate.evolution.preset``,
``brachiate.evolution.EvolveConfig``, …).
"""

from importlib import metadata as _metadata

from . import limits  # noqa: F401 - first: caps OpenBLAS's threads under ulimit -v, before NumPy loads

# isort: split
from .environment import EnvironmentSettingError
from .environment import check as _check_environment
from .environment import quiet_llvmlite_teardown as _quiet_llvmlite_teardown

_check_environment()  # before anything imports numba
_quiet_llvmlite_teardown()  # a signal that cut a compile short: one line, not llvmlite's __del__ traceback

from .body import PRESETS, Body, BodyError, get_body  # noqa: E402
from .evolution import BrachiationProblem, ConfigError, EvolveConfig, EvolveRun, evolve, resume  # noqa: E402
from .genome import GENE_NAMES, GenomeBounds  # noqa: E402
from .genome_file import GenomeFile, GenomeFileError, read_genome_file  # noqa: E402
from .simulation import (  # noqa: E402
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


def _notebook_view(run: EvolveRun) -> str:
    """`EvolveRun._repr_html_`: the run's linked scatter (`RunData._repr_html_`), the analysis imported then."""
    from .analysis.data import RunData

    return RunData.of(run)._repr_html_()


from .evolution import run as _evolution_run  # noqa: E402

_evolution_run.HTML_VIEW = _notebook_view

try:  # one source for the version: pyproject.toml, as installed
    __version__ = _metadata.version("brachiate")
except _metadata.PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "unknown"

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
    "GenomeFile",
    "GenomeFileError",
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
    "read_genome_file",
    "simulate",
]
