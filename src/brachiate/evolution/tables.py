"""The run's tables: the schema of individuals.parquet, and Populations to and from its columns.

A generation's individuals are one `Population` (genes, measures, how it was
made and selected); `columns` turns it into the columns of its rows of
individuals.parquet, `population` turns such columns back (for resuming).
The columns are described in docs/evolution.md, "The run folder".
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from .. import runs
from ..genome import GENE_NAMES
from ..simulation import MEASURES as SIMULATION_MEASURES
from ..simulation import Measure
from .algorithms import ALGORITHM_CLASSES, Population
from .problem import MEASURES

#: How a stored measure is held in memory, by its dtype: integers as int64, strings as objects.
_IN_MEMORY = {"float64": None, "int32": np.int64, "int64": np.int64, "str": object}

#: A stored measure's column type, by its `simulation.Measure.dtype`.
COLUMN_TYPES = {"float64": pa.float64(), "int32": pa.int32(), "int64": pa.int64(), "str": pa.string()}


def measure_fields(measures: tuple[Measure, ...] = SIMULATION_MEASURES) -> list[tuple[str, pa.DataType]]:
    """The columns of the stored measures (`simulation.MEASURES`, ``stored``), in their declared order."""
    return [(m.name, COLUMN_TYPES[m.dtype]) for m in measures if m.stored]


INDIVIDUAL_SCHEMA = pa.schema(
    [("generation", pa.int32()), ("index", pa.int32())]
    + [(g, pa.float64()) for g in GENE_NAMES]
    + measure_fields()
    + [
        ("rank", pa.int32()),
        ("in_pool", pa.bool_()),
        ("elite", pa.bool_()),
        ("origin", pa.string()),
        ("parent_a", pa.int32()),
        ("parent_b", pa.int32()),
        ("born", pa.int32()),
        ("steps", pa.int64()),
    ]
)
#: The checkpoint's columns of algorithm state (what a pymoo algorithm's mating or survival reads back): each
#: algorithm's `state_columns`, in the registry's order.
EXTRA_SCHEMA = {name: pa.from_numpy_dtype(t) for cls in ALGORITHM_CLASSES.values()
                for name, t in cls.state_columns().items()}

#: The columns of a check at dt/4 (`brachiate.evolution.confirm.confirm`; `confirmed`: the same swings, stop
#: reason and distance), in front.parquet and in the reference fronts (`brachiate.analysis.fronts`).
CONFIRM_SCHEMA = pa.schema([
    ("confirm_dt", pa.float64()),
    ("confirm_distance", pa.float64()),
    ("confirm_swings", pa.int32()),
    ("confirm_stop_reason", pa.string()),
    ("confirm_distance_rel", pa.float64()),
    ("confirmed", pa.bool_()),
])
#: front.parquet (evolve --confirm-dt): the final population's front, its rows of individuals.parquet and
#: their check at dt/4.
FRONT_SCHEMA = pa.schema(list(INDIVIDUAL_SCHEMA) + list(CONFIRM_SCHEMA))


def columns(generation: int, pop: Population, *, extra: bool = False) -> dict[str, np.ndarray]:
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
        steps=np.asarray(pop.measures.get("steps", np.full(n, ADDED["steps"]))).astype(np.int64),  # -1: not counted
    )
    if extra:
        cols.update(pop.extra)
    return cols


def table(parts: list[dict[str, np.ndarray]], schema: pa.Schema) -> pa.Table:
    arrays = []
    for f in schema:
        values = np.concatenate([p[f.name] for p in parts]) if parts else np.zeros(0)
        arrays.append(runs.arrow_array([str(v) for v in values] if pa.types.is_string(f.type) else values, f.type))
    return pa.Table.from_arrays(arrays, schema=schema)


def population(cols: dict[str, np.ndarray]) -> Population:
    """The Population that `columns` wrote (the inverse, for resuming)."""
    pop = Population(
        X=np.column_stack([np.asarray(cols[g], dtype=float) for g in GENE_NAMES]),
        measures={m.name: np.asarray(cols[m.name], dtype=_IN_MEMORY[m.dtype])
                  for m in SIMULATION_MEASURES if m.stored},
        origin=np.asarray(cols["origin"], dtype=object),
        parent_a=np.asarray(cols["parent_a"], dtype=np.int64),
        parent_b=np.asarray(cols["parent_b"], dtype=np.int64),
        born=np.asarray(cols["born"], dtype=np.int64),
        rank=np.asarray(cols["rank"], dtype=np.int64),
        in_pool=np.asarray(cols["in_pool"], dtype=bool),
        elite=np.asarray(cols["elite"], dtype=bool),
        extra={k: np.asarray(cols[k]) for k in EXTRA_SCHEMA if k in cols},
    )
    pop.measures["steps"] = np.asarray(cols["steps"]).astype(np.int64)
    return pop


#: The columns of INDIVIDUAL_SCHEMA added after the first format-2 releases, and what a table written before
#: them reads as: -1, not counted (CHANGELOG.md, "Run-folder formats").
ADDED = {"steps": -1}


def holds_individuals(schema: pa.Schema) -> bool:
    """Whether a table's columns begin with INDIVIDUAL_SCHEMA's, or with those of before `ADDED`."""
    names = schema.names
    return (names[: len(INDIVIDUAL_SCHEMA)] == INDIVIDUAL_SCHEMA.names
            or names[: len(INDIVIDUAL_SCHEMA) - len(ADDED)] == [n for n in INDIVIDUAL_SCHEMA.names if n not in ADDED])


def numpy_columns(table: pa.Table) -> dict[str, np.ndarray]:
    """A table's columns as numpy arrays (strings as objects); a table of individuals written before `ADDED`
    gains those columns at their value for "not counted"."""
    out = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_string(col.type):
            out[name] = np.array(col.to_pylist(), dtype=object)
        else:
            out[name] = runs.numpy_array(col)
    if "born" in out and "generation" in out:
        for name, value in ADDED.items():
            out.setdefault(name, np.full(table.num_rows, value, dtype=np.int64))
    return out


#: Generation columns that outgrow 32 bits: the cumulative RK4 steps pass 2^31 within a run (a run of the preset
#: best at ten times the paper's budget takes about 2.1e9).
WIDE = ("steps",)


def generations_table(rows: list[dict]) -> pa.Table:
    if not rows:
        return pa.table({})
    names = list(rows[0])
    types = {k: ((pa.int64() if k in WIDE else pa.int32()) if isinstance(rows[0][k], int) else pa.float64())
             for k in names}
    return pa.Table.from_arrays([runs.arrow_array([r[k] for r in rows], types[k]) for k in names], names=names)
