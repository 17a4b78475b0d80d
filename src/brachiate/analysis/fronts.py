"""Reference fronts of (distance, efficiency): the step-robustness check, and the stored fronts read back.

- `confirm` (from `brachiate.evolution.confirm`, where `evolve --confirm-dt`
  uses it too): re-simulate genomes at a finer step and say which keep their
  result. A strong optimiser exploits the integrator: a genome can complete
  60 swings at dt = 2 ms only because the step happens to carry it past an
  inversion that a finer step resolves. Such a genome is not a brachiator of
  the model, only of its discretisation, and a reference front must not
  hold it (docs/optimisers.md, Reference fronts).
- `load_front`: a reference front's parquet file (results/fronts/), validated:
  a missing or malformed file is an error naming the file and the problem.
- `write_front`: the writer, so that what is written is what is read.
- `nondominated`: the non-dominated rows of (D, η), both maximised, +inf
  efficiency included.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import moocore
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .. import runs
from ..body import Body
from ..evolution.confirm import CONFIRM_FACTOR, CONFIRM_RTOL, confirm, finer  # noqa: F401 - read from here too
from ..evolution.problem import MEASURES
from ..evolution.tables import CONFIRM_SCHEMA, INDIVIDUAL_SCHEMA
from ..genome import GENE_NAMES, GenomeBounds
from ..simulation import STOP_REASONS, Settings

#: The key of the reference front's JSON metadata (body, settings, bounds, provenance) in the parquet schema.
METADATA_KEY = b"brachiate.front"

#: Every column of a reference front, in order: the genes, the measures (as in individuals.parquet),
#: torque_max, complete (stop reason "complete"), the confirm columns, and the search that found it.
FRONT_SCHEMA = pa.schema(
    [INDIVIDUAL_SCHEMA.field(g) for g in GENE_NAMES]
    + [INDIVIDUAL_SCHEMA.field(m) for m in MEASURES]
    + [("torque_max", pa.float64()), ("complete", pa.bool_())]
    + list(CONFIRM_SCHEMA)
    + [("method", pa.string())]
)


class FrontError(ValueError):
    """A reference-front file that is missing or malformed; the message names the file and the problem."""


@dataclass(frozen=True)
class Front:
    """A reference front read back by `load_front`."""

    path: Path
    X: np.ndarray  # (N, 25) genomes
    columns: dict[str, np.ndarray]  # every column by name (strings as object arrays)
    torque_max: float
    body: Body
    settings: Settings
    bounds: GenomeBounds
    metadata: dict  # the whole JSON metadata (provenance)

    def __len__(self) -> int:
        return len(self.X)

    @property
    def measures(self) -> dict[str, np.ndarray]:
        """The measures of `brachiate.evaluate` (contract names) of every member."""
        return {m: self.columns[m] for m in MEASURES}


def nondominated(distance, efficiency) -> np.ndarray:
    """A boolean mask of the rows not dominated in (D, η), both maximised; exact duplicates keep the first.

    +inf efficiency is above every finite one: efficiency enters as its
    dense rank, which keeps every dominance relation and is finite.
    """
    d = np.asarray(distance, dtype=float).reshape(-1)
    e = np.asarray(efficiency, dtype=float).reshape(-1)
    if not d.size:
        return np.zeros(0, dtype=bool)
    rank = np.unique(e, return_inverse=True)[1].astype(float)
    return np.asarray(moocore.is_nondominated(np.column_stack([d, rank]), maximise=[True, True]), dtype=bool)


def _tag(v) -> float:
    return int(v) if float(v).is_integer() else float(v)


def write_front(
    path: str | Path,
    X: np.ndarray,
    measures: dict[str, np.ndarray],
    confirmed: dict[str, np.ndarray],
    method,
    *,
    torque_max: float,
    body: Body,
    settings: Settings,
    bounds: GenomeBounds,
    provenance: dict,
) -> Path:
    """Write a reference front (rows sorted by distance) with its JSON metadata; the file `load_front` reads."""
    path = Path(path)
    order = np.lexsort((-np.asarray(measures["efficiency"], float), np.asarray(measures["distance"], float)))
    n = len(X)
    cols: dict[str, np.ndarray] = {g: X[order, j] for j, g in enumerate(GENE_NAMES)}
    cols.update({m: np.asarray(measures[m])[order] for m in MEASURES})
    cols["torque_max"] = np.full(n, float(torque_max))
    cols["complete"] = np.asarray(measures["stop_reason"], dtype=object)[order] == "complete"
    cols.update({c: np.asarray(confirmed[c])[order] for c in CONFIRM_SCHEMA.names})
    cols["method"] = np.asarray(method, dtype=object)[order]
    arrays = []
    for f in FRONT_SCHEMA:
        v = cols[f.name]
        arrays.append(pa.array([str(x) for x in v] if pa.types.is_string(f.type) else v, type=f.type))
    meta = {
        "body": body.to_dict(),
        "settings": settings.to_dict(),
        "bounds": bounds.to_dict(),
        "torque_max": _tag(torque_max),
        **provenance,
    }
    schema = FRONT_SCHEMA.with_metadata({METADATA_KEY: json.dumps(meta, sort_keys=True).encode()})
    table = pa.Table.from_arrays(arrays, schema=schema)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(table, tmp, compression="zstd")
    tmp.replace(path)
    return path


def load_front(path: str | Path) -> Front:
    """Read a reference front and check it; a missing or malformed file raises FrontError naming it and why.

    Checked: the file exists and is parquet; every column of FRONT_SCHEMA is
    there with its type (the genes as brachiate.genome.GENE_NAMES, the
    measures as in individuals.parquet, `torque_max`, the confirm columns);
    no nulls; at least one row; the metadata names a valid body, settings and
    search bounds; torque_max is one positive value equal to the bounds'; every
    genome is finite and within the bounds; every stop reason is known,
    `complete` agrees with it, and `confirmed` is true for every member.
    """
    path = Path(path)

    def bad(problem: str) -> FrontError:
        return FrontError(f"{path}: {problem}")

    if not path.is_file():
        raise bad("no such file" if not path.exists() else "not a file")
    try:
        table = runs.read_table(path)
    except Exception as exc:  # pyarrow raises several kinds for a damaged file
        raise bad(f"not a readable parquet file ({type(exc).__name__}: {exc})") from exc
    missing = [f.name for f in FRONT_SCHEMA if f.name not in table.column_names]
    if missing:
        raise bad(f"missing column(s) {', '.join(missing)}")
    for f in FRONT_SCHEMA:
        col = table.column(f.name)
        if not col.type.equals(f.type):
            raise bad(f"column {f.name} has type {col.type}, expected {f.type}")
        if col.null_count:
            raise bad(f"column {f.name} has {col.null_count} null value(s)")
    if table.num_rows == 0:
        raise bad("no rows: a front has at least one member")
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise bad(f"no {METADATA_KEY.decode()} metadata (body, settings, bounds)")
    try:
        meta = json.loads(raw)
        body = Body.from_dict(meta["body"])
        settings = Settings(**meta["settings"])
        bounds = GenomeBounds(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in meta["bounds"].items()})
    except Exception as exc:
        raise bad(f"its metadata does not give a valid body, settings and bounds "
                  f"({type(exc).__name__}: {exc})") from exc

    cols: dict[str, np.ndarray] = {}
    for name in table.column_names:
        c = table.column(name)
        cols[name] = np.array(c.to_pylist(), dtype=object) if pa.types.is_string(c.type) else c.to_numpy()
    tmax = np.unique(cols["torque_max"])
    if tmax.size != 1 or not (math.isfinite(tmax[0]) and tmax[0] > 0):
        raise bad(f"torque_max must be one positive value, got {tmax.tolist()}")
    if tmax[0] != bounds.torque_max:
        raise bad(f"torque_max {tmax[0]:g} differs from its bounds' {bounds.torque_max:g}")
    X = np.column_stack([cols[g].astype(float) for g in GENE_NAMES])
    if not np.isfinite(X).all():
        raise bad("a gene is not finite")
    outside = np.flatnonzero(((X < bounds.lower) | (X > bounds.upper)).any(axis=1))
    if outside.size:
        raise bad(f"{outside.size} genome(s) outside the search bounds (first: row {outside[0]})")
    unknown = sorted(set(cols["stop_reason"]) - set(STOP_REASONS))
    if unknown:
        raise bad(f"unknown stop reason(s) {unknown}")
    if not np.array_equal(cols["complete"], cols["stop_reason"] == "complete"):
        raise bad("column complete disagrees with stop_reason")
    if not cols["confirmed"].all():
        raise bad(f"{int((~cols['confirmed']).sum())} member(s) not confirmed at the finer step")
    for m in ("distance", "energy", "energy_total", "efficiency"):
        if np.isnan(cols[m]).any() or (cols[m] < 0).any():
            raise bad(f"column {m} has a NaN or negative value")
    return Front(path=path, X=X, columns=cols, torque_max=float(tmax[0]), body=body, settings=settings,
                 bounds=bounds, metadata=meta)
