"""The run folder's commit protocol: what a generation writes, in which order, and how a resume reads it.

docs/evolution.md, "Crash safety", is the protocol in words. In short, for
each generation g:

1. ``checkpoint/individuals/g.parquet``, ``checkpoint/generations/g.parquet``
   (its summary row) and ``checkpoint/population/g.parquet`` (what breeding
   g + 1 needs), each written whole and renamed into place;
2. ``checkpoint/state.json``, renamed into place last: the commit. It names
   generation g's three files with their SHA-256, the hash of config.toml and
   the generator of generation g + 1;
3. then only what g commits makes obsolete: ``population/g-1.parquet`` goes,
   and ``generations.parquet`` (rows 0..g, for readers of a running run) is
   rewritten.

At the end: ``individuals.parquet``, ``generations.parquet``, ``best.json``,
then ``state.json`` marked finished and naming those three (the commit of
the end), then the parts go. A resume trusts only what the record names
(`read`); `tidy` removes everything else that a crash may have left.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .. import runs
from .algorithms import Population, rng_state
from .config import EvolveConfig
from .tables import EXTRA_SCHEMA, INDIVIDUAL_SCHEMA, columns, generations_table, numpy_columns, table

FINAL_FILES = (runs.INDIVIDUALS, runs.GENERATIONS, runs.BEST)


def population_schema(pop: Population) -> pa.Schema:
    schema = INDIVIDUAL_SCHEMA
    for name, t in EXTRA_SCHEMA.items():
        if name in pop.extra:
            schema = schema.append(pa.field(name, t))
    return schema


class Writer:
    """Writes a run folder generation by generation, by the protocol above; does nothing for in-memory runs."""

    def __init__(self, folder: Path | None, config: EvolveConfig, config_digest: str | None) -> None:
        self.folder = folder
        self.config = config
        self.config_digest = config_digest

    def generation(self, g: int, rows: list[dict], pop: Population, evaluations: int) -> None:
        """Commit generation g: its individuals, its summary row `rows[-1]`, and its population."""
        if self.folder is None:
            return
        files = {
            runs.part("individuals", g): runs.write_parquet(self.folder / runs.part("individuals", g),
                                                            table([columns(g, pop)], INDIVIDUAL_SCHEMA)),
            runs.part("generations", g): runs.write_parquet(self.folder / runs.part("generations", g),
                                                            generations_table(rows[-1:])),
            runs.part("population", g): runs.write_parquet(self.folder / runs.part("population", g),
                                                           table([columns(g, pop, extra=True)], population_schema(pop))),
        }
        self._commit(g, evaluations, files, finished=False)
        runs.remove(self.folder / runs.part("population", g - 1))
        runs.write_parquet(self.folder / runs.GENERATIONS, generations_table(rows))

    def finish(self, g: int, individuals: pa.Table, rows: list[dict], best: dict, evaluations: int) -> None:
        """Commit the end: the three final files, then the record, then the parts go."""
        if self.folder is None:
            return
        population = runs.part("population", g)
        files = {
            runs.INDIVIDUALS: runs.write_parquet(self.folder / runs.INDIVIDUALS, individuals),
            runs.GENERATIONS: runs.write_parquet(self.folder / runs.GENERATIONS, generations_table(rows)),
            runs.BEST: runs.write_json(self.folder / runs.BEST, best),
            population: (self.folder / population).read_bytes(),
        }
        self._commit(g, evaluations, files, finished=True)
        tidy(self.folder, read_state(self.folder))

    def _commit(self, g: int, evaluations: int, files: dict[str, bytes], *, finished: bool) -> None:
        runs.write_json(self.folder / runs.CHECKPOINT_STATE, {
            "format": runs.FORMAT,
            "generation": g,
            "generations": self.config.generations,
            "evaluations": evaluations,
            "finished": finished,
            "config_sha256": self.config_digest,
            "files": {name: runs.sha256(data) for name, data in files.items()},
            "next_rng": rng_state(self.config.seed, g + 1),
        })


# --- reading --------------------------------------------------------------------------------------------


def read_state(folder: Path) -> dict | None:
    """The commit record, checked for form; None if there is none (nothing was committed)."""
    path = folder / runs.CHECKPOINT_STATE
    if not path.exists() and not path.is_symlink():
        return None
    if not path.is_file():
        raise runs.RunFolderError(f"{folder}: {runs.CHECKPOINT_STATE} is not a file "
                                  "(the folder was changed by hand?)")
    try:
        state = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as e:
        raise runs.RunFolderError(f"{folder}: {runs.CHECKPOINT_STATE} unreadable "
                                  f"({runs.one_line(str(e)) or type(e).__name__})") from None
    if not isinstance(state, dict):
        raise runs.RunFolderError(f"{folder}: {runs.CHECKPOINT_STATE} is not a JSON object")
    for key, kind in (("generation", int), ("evaluations", int), ("finished", bool)):
        v = state.get(key)
        if not isinstance(v, kind) or (kind is int and (isinstance(v, bool) or v < 0)):
            raise runs.RunFolderError(f"{folder}: {runs.CHECKPOINT_STATE}: {key!r} must be "
                                      f"{'a whole number >= 0' if kind is int else 'true or false'}, got {v!r}")
    if "format" in state:
        if state["format"] != runs.FORMAT:
            raise runs.RunFolderError(f"{folder}: {runs.CHECKPOINT_STATE} has format {state['format']!r}; "
                                      f"this brachiate reads format {runs.FORMAT}")
        files = state.get("files")
        if not isinstance(files, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in files.items()):
            raise runs.RunFolderError(f"{folder}: {runs.CHECKPOINT_STATE}: 'files' must map names to hashes")
    return state


def check_state(folder: Path, state: dict, config: EvolveConfig, config_bytes: bytes) -> None:
    """The record against the run's config: the same config.toml, a generation inside the run, its generator."""
    done = state["generation"]
    if "format" in state and state.get("config_sha256") != runs.sha256(config_bytes):
        raise runs.RunFolderError(f"{folder}: {runs.CONFIG} was changed after the run started (it is not the one "
                                  f"{runs.CHECKPOINT_STATE} committed); restore it, or start a new run with --out")
    if done >= config.generations:
        raise runs.RunFolderError(f"{folder}: {runs.CHECKPOINT_STATE} says generation {done} is done, but the run "
                                  f"has {config.generations} generations (0..{config.generations - 1})")
    if state.get("next_rng") != json.loads(json.dumps(rng_state(config.seed, done + 1))):
        raise runs.RunFolderError(f"{folder}: checkpoint generator state does not match its seed and generation")


@dataclass
class Committed:
    """What a resume starts from: the committed generations' columns and summary rows, and the population."""

    done: int
    evaluations: int
    history: list[dict[str, np.ndarray]]
    rows: list[dict]
    population: dict[str, np.ndarray]


def read(folder: Path, state: dict, config: EvolveConfig) -> Committed:
    """Generations 0..done as the record commits them (format 2), each file checked."""
    done = state["generation"]
    files = state["files"]
    names = {kind: runs.part(kind, done) for kind in runs.PART_KINDS}
    missing = [n for n in names.values() if n not in files]
    if missing:
        raise runs.RunFolderError(f"{folder}: {runs.CHECKPOINT_STATE} does not name {missing[0]}")
    population = _parquet(folder, names["population"], files)
    history, rows = [], []
    for g in range(done + 1):
        ind = _parquet(folder, runs.part("individuals", g), files)
        gen = _parquet(folder, runs.part("generations", g), files)
        cols = numpy_columns(ind)
        if (ind.schema.names != INDIVIDUAL_SCHEMA.names or len(cols["index"]) != config.population
                or not (cols["generation"] == g).all()):
            raise runs.RunFolderError(f"{folder}: {runs.part('individuals', g)} does not hold generation {g} "
                                      f"of {config.population} individuals")
        row = gen.to_pylist()
        if len(row) != 1 or row[0].get("generation") != g:
            raise runs.RunFolderError(f"{folder}: {runs.part('generations', g)} is not generation {g}'s summary")
        history.append(cols)
        rows.append(row[0])
    pop = numpy_columns(population)
    if len(pop.get("index", ())) != config.population or not (pop["generation"] == done).all():
        raise runs.RunFolderError(f"{folder}: {names['population']} is not generation {done}'s population")
    return Committed(done, state["evaluations"], history, rows, pop)


def _parquet(folder: Path, name: str, files: dict[str, str]) -> pa.Table:
    path = folder / name
    if name in files:
        return runs.table_of(runs.read_checked(folder, name, files[name]), f"{folder}: {name}")
    if not path.is_file():
        raise runs.RunFolderError(f"{folder}: {name} is missing (the run cannot go on from its checkpoint)")
    try:
        return pq.read_table(path)
    except (pa.ArrowException, OSError, ValueError) as e:
        raise runs.RunFolderError(f"{folder}: {name}: not a readable Parquet table "
                                  f"({runs.one_line(str(e))})") from None


def read_legacy(folder: Path, state: dict, config: EvolveConfig) -> Committed:
    """A checkpoint of brachiate 0.1 (no format in the record): checkpoint/population.parquet and the rest."""
    done = state["generation"]
    try:
        if state.get("finished") or not (folder / runs.CHECKPOINT / "individuals").is_dir():
            whole = pq.read_table(folder / runs.INDIVIDUALS)
        else:
            whole = pa.concat_tables([pq.read_table(folder / runs.part("individuals", g)) for g in range(done + 1)])
        population = numpy_columns(pq.read_table(folder / runs.CHECKPOINT / "population.parquet"))
        rows = [r for r in pq.read_table(folder / runs.GENERATIONS).to_pylist() if r["generation"] <= done]
    except (OSError, ValueError, KeyError, TypeError, pa.ArrowException) as e:
        raise runs.RunFolderError(f"{folder}: checkpoint unreadable ({runs.one_line(str(e))})") from None
    cols = numpy_columns(whole)
    history = [{k: v[cols["generation"] == g] for k, v in cols.items() if k in INDIVIDUAL_SCHEMA.names}
               for g in range(done + 1)]
    if any(len(h["index"]) != config.population for h in history) or len(rows) != done + 1:
        raise runs.RunFolderError(f"{folder}: {runs.INDIVIDUALS} does not hold generations 0..{done} in full")
    return Committed(done, state["evaluations"], history, rows, population)


def tidy(folder: Path, state: dict | None) -> None:
    """Remove what the commit record does not name: leftovers of interrupted writes and uncommitted parts."""
    for p in runs.leftovers(folder):
        runs.remove(p)
    if state is not None and "format" not in state:  # brachiate 0.1: only its cleared parts, once finished
        if state["finished"]:
            runs.remove_tree(folder / runs.CHECKPOINT / "individuals")
        return
    done = -1 if state is None else state["generation"]
    finished = state is not None and state["finished"]
    for kind in runs.PART_KINDS:
        d = folder / runs.CHECKPOINT / kind
        if not d.is_dir():
            continue
        for p in sorted(d.iterdir()):
            if not (p.name.startswith("g") and p.name.endswith(".parquet") and p.name[1:-8].isdigit()):
                continue  # not ours: leave it
            g = int(p.name[1:-8])
            keep = g == done if kind == "population" else (g <= done and not finished)
            if not keep:
                runs.remove(p)
        if not any(d.iterdir()):
            runs.remove(d)
    d = folder / runs.CHECKPOINT
    if state is None and d.is_dir() and not any(d.iterdir()):
        runs.remove(d)
