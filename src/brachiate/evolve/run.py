"""The evolution run: generation after generation, written to a run folder, resumable.

`evolve(config, out=...)` runs an experiment from its first generation;
`resume(folder)` takes up a run that was stopped (killed, even) from its last
checkpoint. Both end with the same files, byte for byte, as a run that was
never stopped: every generation's randomness comes from the seed and the
generation number alone, and everything a generation needs from the one
before is in the checkpoint.

The tables are described in docs/evolution.md.
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Callable

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import tomli_w

from .. import runs
from ..genome import GENE_NAMES
from ..runs import json_safe
from .algorithms import Population, generation_rng, make_algorithm, rng_state
from .config import EvolveConfig, from_dict, read_toml
from .problem import MEASURES, BrachiationProblem
from .selection import front_ranks, longest

INDIVIDUAL_SCHEMA = pa.schema(
    [("generation", pa.int32()), ("index", pa.int32())]
    + [(g, pa.float64()) for g in GENE_NAMES]
    + [
        ("distance", pa.float64()),
        ("energy", pa.float64()),
        ("energy_total", pa.float64()),
        ("efficiency", pa.float64()),
        ("periodicity", pa.float64()),
        ("cost_of_transport", pa.float64()),
        ("swings", pa.int32()),
        ("stop_reason", pa.string()),
        ("sim_time", pa.float64()),
        ("rank", pa.int32()),
        ("in_pool", pa.bool_()),
        ("elite", pa.bool_()),
        ("origin", pa.string()),
        ("parent_a", pa.int32()),
        ("parent_b", pa.int32()),
        ("born", pa.int32()),
    ]
)
EXTRA_SCHEMA = {"nsga2_rank": pa.int64(), "nsga2_crowding": pa.float64()}

#: Measures summarised per generation as mean_<name> and max_<name>.
SUMMARISED = ("distance", "energy", "efficiency", "periodicity", "swings", "cost_of_transport")


@dataclass(frozen=True)
class EvolveRun:
    """What a run produced: its config, its tables (pyarrow) and its best brachiator."""

    config: EvolveConfig
    folder: Path | None
    individuals: pa.Table
    generations: pa.Table
    best: dict

    @property
    def evaluations(self) -> int:
        return int(self.generations.column("evaluations")[-1].as_py())


def hypervolume(distance, efficiency, config: EvolveConfig) -> float:
    """The area dominated by the (distance, efficiency) points, normalised to [0, 1].

    Distance is divided by the model's ceiling, 2 L × max_swings (164.4 m for
    the paper body); efficiency is capped at ``[hypervolume] efficiency_cap``
    (1 m/J; +inf counts as the cap) and divided by it. The reference point is
    (0 m, 0 m/J): a brachiator that goes nowhere adds nothing.
    """
    from pymoo.indicators.hv import HV

    d = np.asarray(distance, float) / config.distance_ceiling
    cap = config.hypervolume.efficiency_cap
    e = np.minimum(np.asarray(efficiency, float), cap) / cap
    keep = (d > 0) & (e > 0)
    if not keep.any():
        return 0.0
    F = -np.column_stack([d[keep], e[keep]])
    return float(HV(ref_point=np.zeros(2))(F))


def _columns(generation: int, pop: Population, *, extra: bool = False) -> dict[str, np.ndarray]:
    n = len(pop)
    cols: dict[str, np.ndarray] = {"generation": np.full(n, generation), "index": np.arange(n)}
    for j, name in enumerate(GENE_NAMES):
        cols[name] = pop.X[:, j]
    for name in MEASURES:
        cols[name] = pop.measures[name]
    cols.update(
        rank=pop.rank,
        in_pool=pop.in_pool,
        elite=pop.elite,
        origin=pop.origin,
        parent_a=pop.parent_a,
        parent_b=pop.parent_b,
        born=pop.born,
    )
    if extra:
        cols.update(pop.extra)
    return cols


def _table(parts: list[dict[str, np.ndarray]], schema: pa.Schema) -> pa.Table:
    arrays = []
    for f in schema:
        values = np.concatenate([p[f.name] for p in parts]) if parts else np.zeros(0)
        if pa.types.is_string(f.type):
            arrays.append(pa.array([str(v) for v in values], type=f.type))
        else:
            arrays.append(pa.array(values, type=f.type))
    return pa.Table.from_arrays(arrays, schema=schema)


def _population(cols: dict[str, np.ndarray]) -> Population:
    """The Population that `_columns` wrote (the inverse, for resuming)."""
    pop = Population(
        X=np.column_stack([np.asarray(cols[g], dtype=float) for g in GENE_NAMES]),
        measures={
            k: (np.asarray(cols[k], dtype=object) if k == "stop_reason" else np.asarray(cols[k]))
            for k in MEASURES
        },
        origin=np.asarray(cols["origin"], dtype=object),
        parent_a=np.asarray(cols["parent_a"], dtype=np.int64),
        parent_b=np.asarray(cols["parent_b"], dtype=np.int64),
        born=np.asarray(cols["born"], dtype=np.int64),
        rank=np.asarray(cols["rank"], dtype=np.int64),
        in_pool=np.asarray(cols["in_pool"], dtype=bool),
        elite=np.asarray(cols["elite"], dtype=bool),
        extra={k: np.asarray(cols[k]) for k in EXTRA_SCHEMA if k in cols},
    )
    pop.measures["swings"] = pop.measures["swings"].astype(np.int64)
    return pop


def _numpy_columns(table: pa.Table) -> dict[str, np.ndarray]:
    out = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_string(col.type):
            out[name] = np.array(col.to_pylist(), dtype=object)
        else:
            out[name] = col.to_numpy()
    return out


def archive_front(archive: np.ndarray, d: np.ndarray, e: np.ndarray) -> np.ndarray:
    """The non-dominated (distance, efficiency) points of `archive` (rows) and the new points, sorted.

    Everything simulated so far would do for `hypervolume_all`, since dominated
    points add no area; keeping only the front keeps the cost per generation
    flat. Sorted, without repeats, so the same points always come in the same
    order (the same hypervolume to the bit, resumed or not).
    """
    pts = np.vstack([archive, np.column_stack([d, e])]) if archive.size else np.column_stack([d, e])
    pts = pts[front_ranks(pts[:, 0], pts[:, 1]) == 1]
    return np.unique(pts, axis=0)


def _summary(generation: int, pop: Population, archive: np.ndarray, evaluations: int, config: EvolveConfig) -> dict:
    m = pop.measures
    d, e = m["distance"], m["efficiency"]
    complete = m["stop_reason"] == "complete"
    row: dict = {"generation": generation, "evaluations": evaluations}
    row["positive_fraction"] = float(np.mean(d > 0))
    row["complete"] = int(complete.sum())
    for name in SUMMARISED:
        v = np.asarray(m[name], dtype=float)
        finite = v[np.isfinite(v)]
        row[f"mean_{name}"] = float(finite.mean()) if finite.size else float("nan")
        row[f"max_{name}"] = float(v.max())
        row[f"inf_{name}"] = int(np.isinf(v).sum())
    i = longest(d, e)
    row["efficiency_of_longest"] = float(e[i])
    row["best_complete_efficiency"] = float(e[complete].max()) if complete.any() else float("nan")
    row["front_size"] = int((front_ranks(d, e) == 1).sum())
    row["hypervolume"] = hypervolume(d, e, config)
    row["hypervolume_all"] = hypervolume(archive[:, 0], archive[:, 1], config)
    return row


def _generations_table(rows: list[dict]) -> pa.Table:
    if not rows:
        return pa.table({})
    names = list(rows[0])
    types = {k: (pa.int32() if isinstance(rows[0][k], int) else pa.float64()) for k in names}
    return pa.Table.from_arrays([pa.array([r[k] for r in rows], type=types[k]) for k in names], names=names)


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("brachiate", "numpy", "numba", "pymoo", "pyarrow"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def config_toml(config: EvolveConfig) -> bytes:
    doc = config.to_dict()
    doc["versions"] = versions()
    header = "# brachiate evolve: every setting of this run, resolved (docs/evolution.md).\n"
    return (header + tomli_w.dumps(doc)).encode()


def _best(pop: Population, generation: int, config: EvolveConfig) -> dict:
    i = longest(pop.measures["distance"], pop.measures["efficiency"])
    measures = {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in pop.measures.items()}
    return json_safe(
        {
            "genome": [float(x) for x in pop.X[i]],
            "generation": generation,
            "index": int(i),
            "body": config.body.to_dict(),
            "measures": measures,
        }
    )


class _Writer:
    """Writes one generation's files, state.json last (the commit point)."""

    def __init__(self, folder: Path | None) -> None:
        self.folder = folder

    def generation(self, history, rows, pop, generation, evaluations, config) -> None:
        if self.folder is None:
            return
        f = self.folder
        # This generation's rows only: rewriting all of individuals.parquet every generation would cost
        # the square of the run's length. `finish` writes that file once, from the parts.
        runs.write_parquet(f / runs.individuals_part(generation), _table([history[-1]], INDIVIDUAL_SCHEMA))
        runs.write_parquet(f / runs.GENERATIONS, _generations_table(rows))
        schema = INDIVIDUAL_SCHEMA
        for name, t in EXTRA_SCHEMA.items():
            if name in pop.extra:
                schema = schema.append(pa.field(name, t))
        runs.write_parquet(f / runs.CHECKPOINT_POPULATION, _table([_columns(generation, pop, extra=True)], schema))
        self.state(generation, evaluations, config, finished=False)

    def finish(self, individuals: pa.Table, best: dict, generation, evaluations, config) -> None:
        """The finished run: individuals.parquet, best.json, the final state, then the parts go."""
        if self.folder is None:
            return
        runs.write_parquet(self.folder / runs.INDIVIDUALS, individuals)
        runs.write_json(self.folder / runs.BEST, best)
        self.state(generation, evaluations, config, finished=True)
        parts = self.folder / runs.CHECKPOINT_INDIVIDUALS
        if parts.is_dir():
            for part in parts.glob("g*.parquet"):
                part.unlink()
            try:
                parts.rmdir()
            except OSError:  # something else was put there: leave it
                pass

    def state(self, generation, evaluations, config, *, finished) -> None:
        runs.write_json(
            self.folder / runs.CHECKPOINT_STATE,
            {
                "generation": generation,
                "generations": config.generations,
                "evaluations": evaluations,
                "finished": finished,
                "next_rng": rng_state(config.seed, generation + 1),
            },
        )


def _run(config, folder, history, rows, prev, start, problem, algo, on_generation) -> EvolveRun:
    writer = _Writer(folder)
    archive = np.zeros((0, 2))
    for h in history:  # resumed: the front of everything simulated before
        archive = archive_front(archive, h["distance"], h["efficiency"])
    for g in range(start, config.generations):
        rng = generation_rng(config.seed, g)
        pop = algo.first(rng) if g == 0 else algo.next(prev, g, rng)
        cols = _columns(g, pop)
        history.append(cols)
        archive = archive_front(archive, pop.measures["distance"], pop.measures["efficiency"])
        rows.append(_summary(g, pop, archive, problem.evaluations, config))
        writer.generation(history, rows, pop, g, problem.evaluations, config)
        if on_generation is not None:
            on_generation(rows[-1])
        prev = pop
    best = _best(prev, config.generations - 1, config)
    individuals = _table(history, INDIVIDUAL_SCHEMA)
    writer.finish(individuals, best, config.generations - 1, problem.evaluations, config)
    return EvolveRun(
        config=config,
        folder=folder,
        individuals=individuals,
        generations=_generations_table(rows),
        best=best,
    )


def _problem(config: EvolveConfig, evaluator=None) -> BrachiationProblem:
    return BrachiationProblem(body=config.body, settings=config.simulation, bounds=config.genome, evaluator=evaluator)


def evolve(
    config: EvolveConfig | None = None,
    *,
    out: str | Path | None = None,
    on_generation: Callable[[dict], None] | None = None,
    evaluator=None,
) -> EvolveRun:
    """Run an evolution experiment (SPEC §8) from its first generation.

    With ``out``, the run folder is written (it must not exist or be empty)
    and a checkpoint is kept after every generation; without, the run stays
    in memory. ``on_generation`` is called with each generation's summary row.
    ``evaluator`` runs the simulations (default: `brachiate.evaluate` on this
    machine's threads; `brachiate.cluster.DaskEvaluator` spreads them over a
    cluster); it does not change the results.
    """
    config = config or EvolveConfig()
    folder = None
    if out is not None:
        folder = Path(out)
        runs.check_new_folder(folder)
        folder.mkdir(parents=True, exist_ok=True)
        runs.atomic_write(folder / runs.CONFIG, config_toml(config))
    problem = _problem(config, evaluator)
    return _run(config, folder, [], [], None, 0, problem, make_algorithm(config, problem), on_generation)


def load_config(folder: str | Path) -> EvolveConfig:
    """The config of the run in `folder` (its config.toml)."""
    folder = Path(folder)
    runs.check_run_folder(folder)
    return from_dict(read_toml(folder / runs.CONFIG), str(folder / runs.CONFIG))


def resume(
    folder: str | Path, *, on_generation: Callable[[dict], None] | None = None, evaluator=None
) -> EvolveRun:
    """Continue the run in `folder` from its last checkpoint; a finished run is only read back."""
    folder = Path(folder)
    config = load_config(folder)
    state_path = folder / runs.CHECKPOINT_STATE
    problem = _problem(config, evaluator)
    algo = make_algorithm(config, problem)
    if not state_path.is_file():  # stopped before its first generation was written: start again
        return _run(config, folder, [], [], None, 0, problem, algo, on_generation)
    try:
        state = json.loads(state_path.read_text())
        done = int(state["generation"])
        if state.get("finished") or not (folder / runs.CHECKPOINT_INDIVIDUALS).is_dir():
            # finished (the parts are gone), or written by a version that rewrote the whole file each generation
            table = pq.read_table(folder / runs.INDIVIDUALS)
        else:
            table = pa.concat_tables([pq.read_table(folder / runs.individuals_part(g)) for g in range(done + 1)])
        checkpoint = _numpy_columns(pq.read_table(folder / runs.CHECKPOINT_POPULATION))
    except (OSError, ValueError, KeyError, TypeError, pa.ArrowException) as e:
        raise runs.RunFolderError(f"{folder}: checkpoint unreadable ({e})") from None
    if state.get("next_rng") != json.loads(json.dumps(rng_state(config.seed, done + 1))):
        raise runs.RunFolderError(f"{folder}: checkpoint generator state does not match its seed and generation")
    cols = _numpy_columns(table)
    history = []
    for g in range(done + 1):
        rows_g = cols["generation"] == g
        history.append({k: v[rows_g] for k, v in cols.items() if k in INDIVIDUAL_SCHEMA.names})
    if any(len(h["index"]) != config.population for h in history):
        raise runs.RunFolderError(f"{folder}: {runs.INDIVIDUALS} does not hold generations 0..{done} in full")
    problem.evaluations = int(state["evaluations"])
    try:
        rows = [r for r in pq.read_table(folder / runs.GENERATIONS).to_pylist() if r["generation"] <= done]
    except (OSError, pa.ArrowException, KeyError) as e:
        raise runs.RunFolderError(f"{folder}: {runs.GENERATIONS} unreadable ({e})") from None
    prev = _population(checkpoint)
    algo.restore(prev, done)
    return _run(config, folder, history, rows, prev, done + 1, problem, algo, on_generation)
