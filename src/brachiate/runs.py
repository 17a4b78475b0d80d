"""Run folders: what an evolution run leaves on disk, written so that a crash never half-writes it.

A run folder holds::

    config.toml            every setting, resolved, with the seed and package versions
    individuals.parquet    one row per individual per generation (genes, measures, selection)
    generations.parquet    one row per generation (means, bests, hypervolume)
    best.json              the longest-distance brachiator of the last generation
    checkpoint/population.parquet, checkpoint/state.json
                           the last finished generation, to resume from

Every file is written to a temporary name in the same folder and renamed over
the old one (`atomic_write`), so a reader, or a resumed run, sees the whole of
the previous version or the whole of the new one. ``checkpoint/state.json``
is written last in each generation: it is the commit point.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

CONFIG = "config.toml"
INDIVIDUALS = "individuals.parquet"
GENERATIONS = "generations.parquet"
BEST = "best.json"
CHECKPOINT = "checkpoint"
CHECKPOINT_POPULATION = "checkpoint/population.parquet"
CHECKPOINT_STATE = "checkpoint/state.json"
CHECKPOINT_INDIVIDUALS = "checkpoint/individuals"  # while a run is going: one Parquet file a generation


def individuals_part(generation: int) -> str:
    """Where a running run keeps generation g's rows of individuals.parquet."""
    return f"{CHECKPOINT_INDIVIDUALS}/g{generation:06d}.parquet"


class RunFolderError(ValueError):
    """A folder that cannot be written, or is not a run."""


def atomic_write(path: Path, data: bytes) -> None:
    """Write `data` to `path` through a temporary file and a rename (atomic on POSIX)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def parquet_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def write_parquet(path: Path, table: pa.Table) -> None:
    atomic_write(path, parquet_bytes(table))


def write_json(path: Path, doc) -> None:
    atomic_write(path, (json.dumps(doc, indent=2, allow_nan=False) + "\n").encode())


def check_new_folder(out: Path) -> None:
    """Refuse an `--out` that exists and is not empty, or that cannot be created and written."""
    if out.exists():
        if not out.is_dir():
            raise RunFolderError(f"{out}: exists and is not a folder")
        if any(out.iterdir()):
            raise RunFolderError(f"{out}: not empty (choose another --out, or --resume it if it is a run)")
        if not os.access(out, os.W_OK | os.X_OK):
            raise RunFolderError(f"{out}: not writable")
        return
    parent = out.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise RunFolderError(f"{out}: cannot be created ({parent} is not writable)")


def check_run_folder(folder: Path) -> None:
    """Refuse a `--resume` folder that is not a run."""
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: no such folder")
    if not (folder / CONFIG).is_file():
        raise RunFolderError(f"{folder}: not a run folder (no {CONFIG})")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise RunFolderError(f"{folder}: not writable")


def json_safe(value):
    """Replace non-finite floats by the strings "inf", "-inf", "nan", recursively (JSON has no inf)."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value
