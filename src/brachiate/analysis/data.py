"""A run folder read back: config, tables as NumPy columns, and the best brachiator re-simulated."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .. import runs
from ..evolution.config import ConfigError, EvolveConfig
from ..evolution.run import load_config
from ..evolution.tables import INDIVIDUAL_SCHEMA, generations_table, holds_individuals, numpy_columns
from ..simulation import GenomeError, Result, as_genome, simulate

#: Trajectory sampling for drawing: every 5 RK4 steps (10 ms at the default step).
RECORD_EVERY = 5

#: The columns of generations.parquet the report reads (individuals.parquet: all of INDIVIDUAL_SCHEMA's).
GENERATION_COLUMNS = (
    "generation", "evaluations", "mean_distance", "max_distance", "mean_efficiency", "max_efficiency",
    "mean_periodicity", "inf_periodicity", "best_complete_efficiency", "hypervolume",
)


@dataclass(frozen=True, eq=False)
class RunData:
    """One finished (or checkpointed) run: what the report draws from."""

    folder: Path
    config: EvolveConfig
    individuals: dict[str, np.ndarray]
    generations: dict[str, np.ndarray]
    best: dict = field(repr=False)
    label: str | None = None  # the name shown in reports (default: the folder's name)
    #: An unfinished run (`load_committed`): (generations committed, generations of the run); None once finished.
    progress: tuple[int, int] | None = None

    @property
    def name(self) -> str:
        return self.label or self.folder.name

    @property
    def last_generation(self) -> int:
        return int(self.generations["generation"][-1])

    def generation(self, g: int) -> dict[str, np.ndarray]:
        """The individuals of generation `g` (-1: the last)."""
        if g < 0:
            g = self.last_generation + 1 + g
        rows = self.individuals["generation"] == g
        return {k: v[rows] for k, v in self.individuals.items()}

    def _repr_html_(self) -> str:
        """In a notebook: the run's linked scatter, each generation's front embedded (docs/explore.md); an
        id of its own each time, so that a run shown twice in one notebook is two views."""
        import uuid

        from .linked import run_fragment

        return run_fragment(self, uid=f"bl{uuid.uuid4().hex[:12]}")

    @classmethod
    def of(cls, run) -> RunData:
        """What `brachiate.evolve` returned (an `EvolveRun`, in memory) as the run data its folder would read
        back: its tables' columns, its config and best brachiator; named for its folder, or for its preset and
        seed when it has none."""
        individuals = numpy_columns(run.individuals)
        generations = numpy_columns(run.generations)
        folder = Path(run.folder) if run.folder is not None else Path(f"{run.config.preset}-seed{run.config.seed}")
        return cls(folder=folder, config=run.config, individuals={k: individuals[k] for k in INDIVIDUAL_SCHEMA.names},
                   generations=generations, best=dict(run.best))

    @cached_property
    def best_result(self) -> Result:
        """`simulate(best.json, record=True)`: the source of the filmstrip, animation and player."""
        return simulate(
            self.best["genome"],
            body=self.config.body,
            settings=self.config.simulation,
            record=True,
            record_every=RECORD_EVERY,
        )


def _columns(path: Path) -> dict[str, np.ndarray]:
    return numpy_columns(runs.read_table(path))


def load_run(folder: str | Path) -> RunData:
    """Read a run folder; RunFolderError if it is not a run, has no finished generation, or is damaged.

    Everything the report reads is checked here, before anything is written:
    best.json's genome, and that each table has its columns and rows.
    """
    folder = Path(folder)
    config = _config(folder)
    for name in (runs.INDIVIDUALS, runs.GENERATIONS, runs.BEST):
        if not (folder / name).is_file():
            raise runs.RunFolderError(f"{folder}: no {name} (run or resume it to the end first)")
    best = _best(folder)
    individuals = _table(folder, runs.INDIVIDUALS, INDIVIDUAL_SCHEMA.names)
    generations = _table(folder, runs.GENERATIONS, GENERATION_COLUMNS)
    missing = sorted(set(individuals["generation"].tolist()) - set(generations["generation"].tolist()))
    if missing:
        raise runs.RunFolderError(
            f"{folder}: damaged: {runs.INDIVIDUALS} has generation {missing[0]}, {runs.GENERATIONS} has not"
        )
    return RunData(folder=folder, config=config, individuals=individuals, generations=generations, best=best)


def load(folder: str | Path) -> RunData:
    """A run folder as the report reads it: a finished run by `load_run`, an unfinished one (running, or
    stopped) by `load_committed` from its committed generations."""
    from ..evolution import checkpoint
    from ..evolution.run import is_finished

    folder = Path(folder)
    if not is_finished(folder) and (folder / runs.CONFIG).is_file():
        state = checkpoint.read_state(folder)
        if state is not None and "format" in state:
            return load_committed(folder)
    return load_run(folder)


def load_committed(folder: str | Path, *, tries: int = 3) -> RunData:
    """An unfinished run read from the generations its commit record names (docs/evolution.md, "Crash
    safety"), writing and locking nothing, so a running run is not disturbed.

    The best brachiator is the longest of the last committed generation (what best.json holds at the end).
    A run that finishes while it is read (its parts but the last are removed) is read again, finished.
    """
    from ..evolution import checkpoint
    from ..evolution.selection import longest
    from ..genome import GENE_NAMES

    folder = Path(folder)
    config = _config(folder)
    for attempt in range(tries):
        state = checkpoint.read_state(folder)
        if state is None:
            raise runs.RunFolderError(f"{folder}: no generation committed yet (report it once one is)")
        if state["finished"]:
            return load_run(folder)
        if "format" not in state:
            raise runs.RunFolderError(f"{folder}: an unfinished run of brachiate 0.1; resume it to report it")
        done, files = state["generation"], state["files"]
        try:
            parts = [checkpoint.committed_table(folder, runs.part("populations", g), files) for g in range(done + 1)]
            break
        except runs.RunFolderError:
            if attempt == tries - 1 or checkpoint.read_state(folder) == state:
                raise  # not a race with the run moving on: a damaged folder
    rows = []
    for g, t in enumerate(parts):
        summary = (t.schema.metadata or {}).get(checkpoint.SUMMARY_KEY)
        if summary is None or not holds_individuals(t.schema):
            raise runs.RunFolderError(f"{folder}: {runs.part('populations', g)} is not a generation's population")
        rows.append(json.loads(summary))
    cols = [{k: c[k] for k in INDIVIDUAL_SCHEMA.names} for c in map(numpy_columns, parts)]
    individuals = {k: np.concatenate([c[k] for c in cols]) for k in INDIVIDUAL_SCHEMA.names}
    generations = numpy_columns(generations_table(rows))
    last = cols[-1]
    i = longest(last["distance"], last["efficiency"])
    best = {"genome": [float(last[g][i]) for g in GENE_NAMES], "generation": done, "index": int(i)}
    return RunData(folder=folder, config=config, individuals=individuals, generations=generations, best=best,
                   progress=(done + 1, config.generations))


def _config(folder: Path) -> EvolveConfig:
    try:
        return load_config(folder)
    except ConfigError as e:
        raise runs.RunFolderError(f"{folder}: damaged {runs.CONFIG} ({e})") from None


def _best(folder: Path) -> dict:
    """best.json, checked to be an object with a genome of 25 finite numbers."""
    path = folder / runs.BEST
    try:
        best = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as e:  # ValueError: not UTF-8, not JSON
        raise runs.RunFolderError(f"{path}: unreadable ({type(e).__name__}: {e})") from None
    if not isinstance(best, dict) or "genome" not in best:
        raise runs.RunFolderError(f'{path}: damaged (expected an object with key "genome")')
    try:
        best["genome"] = [float(x) for x in as_genome(best["genome"])]
    except GenomeError as e:
        raise runs.RunFolderError(f"{path}: damaged ({e})") from None
    if not isinstance(best.get("generation", 0), int) or isinstance(best.get("generation"), bool):
        raise runs.RunFolderError(f'{path}: damaged ("generation" is not an integer)')
    return best


def _table(folder: Path, name: str, required) -> dict[str, np.ndarray]:
    """The columns of a table of the run, checked to hold `required` and at least one row."""
    try:
        cols = _columns(folder / name)
    except (OSError, ValueError) as e:  # pyarrow's ArrowInvalid is a ValueError
        raise runs.RunFolderError(f"{folder / name}: unreadable ({e})") from None
    missing = [c for c in required if c not in cols]
    if missing:
        raise runs.RunFolderError(
            f"{folder / name}: damaged or not this table (no column {missing[0]!r}"
            f"{f' and {len(missing) - 1} more' if len(missing) > 1 else ''})"
        )
    if not len(cols["generation"]):
        raise runs.RunFolderError(f"{folder / name}: has no rows")
    if cols["generation"].dtype.kind not in "iu":
        raise runs.RunFolderError(f"{folder / name}: damaged (its generation column is not integers)")
    return cols
