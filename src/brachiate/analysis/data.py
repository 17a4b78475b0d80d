"""A run folder read back: config, tables as NumPy columns, and the best brachiator re-simulated."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from .. import runs
from ..evolve.config import EvolveConfig
from ..evolve.run import load_config
from ..simulate import Result, simulate

#: Trajectory sampling for drawing: every 5 RK4 steps (10 ms at the default step).
RECORD_EVERY = 5


@dataclass(frozen=True, eq=False)
class RunData:
    """One finished (or checkpointed) run: what the report draws from."""

    folder: Path
    config: EvolveConfig
    individuals: dict[str, np.ndarray]
    generations: dict[str, np.ndarray]
    best: dict = field(repr=False)
    label: str | None = None  # the name shown in reports (default: the folder's name)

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
    table = pq.read_table(path)
    out = {}
    for name in table.column_names:
        col = table.column(name)
        out[name] = np.array(col.to_pylist(), dtype=object) if col.type == "string" else col.to_numpy()
    return out


def load_run(folder: str | Path) -> RunData:
    """Read a run folder; RunFolderError if it is not a run or has no finished generation."""
    folder = Path(folder)
    config = load_config(folder)
    for name in (runs.INDIVIDUALS, runs.GENERATIONS, runs.BEST):
        if not (folder / name).is_file():
            raise runs.RunFolderError(f"{folder}: no {name} (run or resume it to the end first)")
    try:
        best = json.loads((folder / runs.BEST).read_text())
        individuals = _columns(folder / runs.INDIVIDUALS)
        generations = _columns(folder / runs.GENERATIONS)
    except (OSError, ValueError) as e:
        raise runs.RunFolderError(f"{folder}: unreadable ({e})") from None
    return RunData(folder=folder, config=config, individuals=individuals, generations=generations, best=best)
