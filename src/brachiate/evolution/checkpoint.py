"""The run folder's commit protocol: what a generation writes, in which order, and how a resume reads it.

docs/evolution.md, "Crash safety", is the protocol in words. In short, for
each generation g:

1. ``checkpoint/populations/gNNNNNN.parquet``: generation g's population (its
   rows of individuals.parquet, with the algorithm's state such as NSGA-II's
   crowding) and, in the file's metadata, its row of generations.parquet;
   written whole and renamed into place;
2. ``checkpoint/state.json``, renamed into place last: the commit. It names
   that file with its SHA-256, and holds the hash of config.toml and the
   generator of generation g + 1.

At the end: ``individuals.parquet``, ``generations.parquet``, ``best.json``,
then ``state.json`` marked finished and naming those three and the last
population (the commit of the end), then the other populations go. A
resume trusts only what the record names (`read`); `tidy` removes
everything else that a crash may have left.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from .. import runs
from .algorithms import Population, rng_state
from .config import EvolveConfig
from .tables import EXTRA_SCHEMA, INDIVIDUAL_SCHEMA, columns, generations_table, holds_individuals, numpy_columns, table

FINAL_FILES = (runs.INDIVIDUALS, runs.GENERATIONS, runs.BEST)
FRONT = runs.FRONT


def population_schema(pop: Population) -> pa.Schema:
    schema = INDIVIDUAL_SCHEMA
    for name, t in EXTRA_SCHEMA.items():
        if name in pop.extra:
            schema = schema.append(pa.field(name, t))
    return schema


#: The metadata key of a population part that holds the generation's summary row (JSON).
SUMMARY_KEY = b"brachiate.summary"
#: The metadata key of a population part that holds the algorithm's state beyond its columns (JSON), if any.
STATE_KEY = b"brachiate.algorithm_state"


def population_part(g: int, pop: Population, row: dict) -> pa.Table:
    """Generation g's checkpoint: its population's columns, and its summary `row` (and the algorithm's
    `Population.state`, when it has one) in the metadata."""
    t = table([columns(g, pop, extra=True)], population_schema(pop))
    meta = {SUMMARY_KEY: json.dumps(row).encode()}
    if pop.state is not None:
        meta[STATE_KEY] = json.dumps(pop.state, allow_nan=False).encode()
    return t.replace_schema_metadata(meta)


class Writer:
    """Writes a run folder generation by generation, by the protocol above; does nothing for in-memory runs."""

    def __init__(self, folder: Path | None, config: EvolveConfig, config_digest: str | None) -> None:
        self.folder = folder
        self.config = config
        self.config_digest = config_digest

    def generation(self, g: int, row: dict, pop: Population, evaluations: int) -> None:
        """Commit generation g: its population, with its summary row."""
        if self.folder is None:
            return
        name = runs.part("populations", g)
        data = runs.write_parquet(self.folder / name, population_part(g, pop, row))
        self._commit(g, evaluations, {name: data}, finished=False)

    def finish(self, g: int, individuals: pa.Table, rows: list[dict], best: dict, evaluations: int,
               front: pa.Table | None = None) -> None:
        """Commit the end: the three final files (and front.parquet, with --confirm-dt), then the record, then
        the parts but the last go."""
        if self.folder is None:
            return
        last = runs.part("populations", g)
        files = {
            runs.INDIVIDUALS: runs.write_parquet(self.folder / runs.INDIVIDUALS, individuals),
            runs.GENERATIONS: runs.write_parquet(self.folder / runs.GENERATIONS, generations_table(rows)),
        }
        if front is not None:
            files[FRONT] = runs.write_parquet(self.folder / FRONT, front)
        files[runs.BEST] = runs.write_json(self.folder / runs.BEST, best)
        files[last] = (self.folder / last).read_bytes()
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
    """The commit record, checked for form; None if there is none (nothing was committed): `runs.read_record`."""
    return runs.read_record(folder)


def check_state(folder: Path, state: dict, config: EvolveConfig, config_bytes: bytes) -> None:
    """The record against the run's config: the same config.toml, a generation inside the run, its generator."""
    done = state["generation"]
    runs.check_config_committed(folder, state, config_bytes)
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
    #: each generation's algorithm state (`Population.state`; None where it has none)
    states: list[dict | None] | None = None


def read(folder: Path, state: dict, config: EvolveConfig) -> Committed:
    """Generations 0..done as the record commits them (format 2), each file checked."""
    done = state["generation"]
    files = state["files"]
    last = runs.part("populations", done)
    if last not in files:
        raise runs.RunFolderError(f"{folder}: {runs.CHECKPOINT_STATE} does not name {last}")
    history, rows, population, states = [], [], {}, []
    for g in range(done + 1):
        name = runs.part("populations", g)
        part = committed_table(folder, name, files)
        cols = numpy_columns(part)
        summary = (part.schema.metadata or {}).get(SUMMARY_KEY)
        if (not holds_individuals(part.schema) or summary is None
                or len(cols["index"]) != config.population or not (cols["generation"] == g).all()):
            raise runs.RunFolderError(f"{folder}: {name} is not generation {g}'s population of {config.population}")
        try:
            row = json.loads(summary)
        except ValueError:
            raise runs.RunFolderError(f"{folder}: {name}: its summary row is not JSON") from None
        history.append({k: cols[k] for k in INDIVIDUAL_SCHEMA.names})
        rows.append(row)
        population = cols
        algo_state = (part.schema.metadata or {}).get(STATE_KEY)
        try:
            states.append(None if algo_state is None else json.loads(algo_state))
        except ValueError:
            raise runs.RunFolderError(f"{folder}: {name}: its algorithm state is not JSON") from None
    return Committed(done, state["evaluations"], history, rows, population, states)


def committed_bytes(folder: Path, name: str, files: dict[str, str]) -> bytes:
    """The bytes of `folder/name`: hash-checked if the record names it in `files`, else as they are
    (an earlier generation's part, or a file of brachiate 0.1); RunFolderError if missing or unreadable."""
    if name in files:
        return runs.read_checked(folder, name, files[name])
    try:
        return (folder / name).read_bytes()
    except FileNotFoundError:
        raise runs.RunFolderError(f"{folder}: {name} is missing (the run cannot go on from its checkpoint)") from None
    except OSError as e:
        raise runs.RunFolderError(f"{folder}: {name} unreadable ({e.strerror})") from None


def committed_table(folder: Path, name: str, files: dict[str, str]) -> pa.Table:
    """`committed_bytes` read as a Parquet table."""
    return runs.table_of(committed_bytes(folder, name, files), f"{folder}: {name}")


def read_legacy(folder: Path, state: dict, config: EvolveConfig) -> Committed:
    """A checkpoint of brachiate 0.1 (no format in the record): checkpoint/population.parquet and the rest."""
    done = state["generation"]
    try:
        if state.get("finished") or not (folder / runs.CHECKPOINT / "individuals").is_dir():
            whole = runs.read_table(folder / runs.INDIVIDUALS)
        else:
            whole = pa.concat_tables([runs.read_table(folder / runs.part("individuals", g)) for g in range(done + 1)])
        population = numpy_columns(runs.read_table(folder / runs.CHECKPOINT / "population.parquet"))
        rows = [r for r in runs.read_table(folder / runs.GENERATIONS).to_pylist() if r["generation"] <= done]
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
    finished = state is not None and state["finished"] and "extension" not in state  # extended: keeps its parts
    d = folder / runs.CHECKPOINT / "populations"
    if d.is_dir():
        for p in sorted(d.iterdir()):
            if not (p.name.startswith("g") and p.name.endswith(".parquet") and p.name[1:-8].isdigit()):
                continue  # not ours: leave it
            g = int(p.name[1:-8])
            if g > done or (finished and g != done):
                runs.remove(p)
        if not any(d.iterdir()):
            runs.remove(d)
    d = folder / runs.CHECKPOINT
    if state is None and d.is_dir() and not any(d.iterdir()):
        runs.remove(d)


# --- extending a run (docs/evolution.md, "Extending a run") ---------------------------------------------


def history_of_finished(folder: Path, state: dict, config: EvolveConfig) -> Committed:
    """A finished run's generations as a resume takes them up: the history and summary rows from its final
    tables (hash-checked), the last population (with the algorithm's columns) from its part."""
    files = state["files"]
    done = state["generation"]
    whole = numpy_columns(committed_table(folder, runs.INDIVIDUALS, files))
    rows = committed_table(folder, runs.GENERATIONS, files).to_pylist()
    history = [{k: v[whole["generation"] == g] for k, v in whole.items() if k in INDIVIDUAL_SCHEMA.names}
               for g in range(done + 1)]
    if (len(rows) != done + 1 or any(r.get("generation") != g for g, r in enumerate(rows))
            or any(len(h["index"]) != config.population for h in history)):
        raise runs.RunFolderError(f"{folder}: its final tables do not hold generations 0..{done} in full")
    part = committed_table(folder, runs.part("populations", done), files)
    algo_state = (part.schema.metadata or {}).get(STATE_KEY)  # the earlier generations' went with their parts
    states = [None] * done + [None if algo_state is None else json.loads(algo_state)]
    return Committed(done, state["evaluations"], history, rows, numpy_columns(part), states)


def begin_extension(folder: Path, state: dict, config_bytes: bytes, generations: int,
                    finished: Committed | None) -> dict:
    """Steps 1 and 2 of an extension: a finished run's earlier generations written back as parts (from
    `finished`, its `history_of_finished`), then the record committed again with ``extension`` naming the
    new config.toml (its text and hash) and generation count. Until config.toml is replaced the run is what
    it was (finished, or resumable to its old count), and the record says how to go on."""
    if finished is not None:
        for g in range(finished.done):
            t = table([finished.history[g]], INDIVIDUAL_SCHEMA)
            t = t.replace_schema_metadata({SUMMARY_KEY: json.dumps(finished.rows[g]).encode()})
            runs.write_parquet(folder / runs.part("populations", g), t)
    record = {k: v for k, v in state.items() if k != "extension"}
    record["extension"] = {"generations": generations, "config": config_bytes.decode(),
                           "config_sha256": runs.sha256(config_bytes)}
    runs.write_json(folder / runs.CHECKPOINT_STATE, record)
    return record


def complete_extension(folder: Path, state: dict, config: EvolveConfig) -> dict:
    """Steps 3 to 5: config.toml replaced by the record's new one (unless a crash left it replaced already),
    the record of a run that has committed generation `done` of `config` (the new count), as `Writer`
    commits it, and a finished run's final files removed. The folder is then a resumable run like any other;
    `config` is the new config.toml's."""
    ext = state["extension"]
    data = ext["config"].encode()
    path = folder / runs.CONFIG
    if runs.sha256(path.read_bytes()) != ext["config_sha256"]:
        runs.atomic_write(path, data)
    done = state["generation"]
    last = runs.part("populations", done)
    part = runs.read_checked(folder, last, state["files"][last])
    Writer(folder, config, ext["config_sha256"])._commit(done, state["evaluations"], {last: part}, finished=False)
    if state["finished"]:
        for name in sorted(state["files"]):
            if name != last:
                runs.remove(folder / name)
    return read_state(folder)
