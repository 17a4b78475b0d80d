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

import dataclasses
import json
import platform
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import pyarrow as pa
import tomli_w

from .. import runs
from ..genome import GENE_NAMES
from ..runs import json_safe
from . import checkpoint, hv
from .algorithms import Population, generation_rng, make_algorithm
from .checkpoint import Committed
from .config import ConfigError, EvolveConfig, check_settings_read, from_dict, planned_simulations
from .confirm import confirm
from .problem import MEASURES, BrachiationProblem
from .selection import front_ranks, longest
from .tables import FRONT_SCHEMA, INDIVIDUAL_SCHEMA, columns, generations_table, population, table

#: A population is `collapsed` when at most this many of its brachiators reach half its longest distance.
COLLAPSED_AT_MOST = 2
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

    def _repr_html_(self) -> str | None:
        """In a notebook: the run's linked scatter, as its folder's `RunData` shows it (docs/explore.md), drawn by
        `HTML_VIEW`, which the package sets (this layer may not import the analysis); None where it is unset."""
        return None if HTML_VIEW is None else HTML_VIEW(self)


#: How a notebook shows an `EvolveRun` (a function of the run giving an HTML fragment): set by brachiate/__init__.py
#: to the linked scatter of `analysis.linked` (the same fragment as `RunData._repr_html_`).
HTML_VIEW: Callable[[EvolveRun], str] | None = None


def hypervolume(distance, efficiency, config: EvolveConfig) -> float:
    """The run tables' ``hypervolume``: the area the (distance, efficiency) points dominate on the capped
    normalisation (`hv.capped`: D / ceiling, min(η, cap) / cap with ``[hypervolume] efficiency_cap``,
    1 m/J; +inf counts as the cap), from the reference point (0 m, 0 m/J)."""
    cap = config.hypervolume.efficiency_cap
    return hv.hypervolume(hv.capped(distance, efficiency, ceiling=config.distance_ceiling, cap=cap))


def hypervolume_u(distance, efficiency, config: EvolveConfig) -> float:
    """The run tables' ``hypervolume_u``: the same area on the normalisation no front saturates
    (`hv.normalise`: D / ceiling, η / (η + 1 m/J), +inf -> 1; docs/optimisers.md)."""
    return hv.hypervolume(hv.normalise(distance, efficiency, config.distance_ceiling))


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


def _summary(generation: int, pop: Population, prev: Population | None, archive: np.ndarray, evaluations: int,
             config: EvolveConfig) -> dict:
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
    row["hypervolume_u"] = hypervolume_u(d, e, config)
    row["hypervolume_u_all"] = hypervolume_u(archive[:, 0], archive[:, 1], config)
    row.update(diagnosis(pop, prev, config))
    return row


def spent(config: EvolveConfig, problem: BrachiationProblem) -> bool:
    """Whether the run's ``[budget]`` ends it after the generation just run (`config.Budget`): never for the
    unit simulations, whose budget is the generations themselves."""
    b = config.budget
    if b.unit == "distinct":
        return problem.distinct >= (b.simulations or planned_simulations(config.population, config.generations))
    if b.unit == "steps":
        return problem.steps >= b.steps
    return False


def diagnosis(pop: Population, prev: Population | None, config: EvolveConfig) -> dict:
    """Why a population looks as it does (docs/evolution.md, "Diagnosis"): what the pool took in beyond the
    fronts, how many children descend from a 60-swing parent, how many genomes are distinct, and whether
    the population has collapsed (at most 2 brachiators reach half the longest distance)."""
    d = pop.measures["distance"]
    out = {
        "pool_size": int(pop.in_pool.sum()),
        "pool_beyond_fronts": int((pop.in_pool & (pop.rank > config.selection.fronts)).sum()),
        "children_of_stable": 0,
        "distinct_genomes": int(np.unique(pop.X, axis=0).shape[0]),
        "collapsed": int((d >= 0.5 * d.max()).sum() <= COLLAPSED_AT_MOST) if d.size else 0,
    }
    if prev is not None:
        stable = prev.measures["stop_reason"] == "complete"
        child = np.isin(pop.origin, ("child", "offspring"))
        parent_stable = np.zeros(len(pop), dtype=bool)
        for parents in (pop.parent_a, pop.parent_b):
            known = child & (parents >= 0)
            parent_stable[known] |= stable[parents[known]]
        out["children_of_stable"] = int(parent_stable.sum())
    return out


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


def best_record(pop: Population, generation: int, config: EvolveConfig, confirmed: dict | None = None) -> dict:
    """best.json: the longest-distance brachiator of `pop`, with its body and measures; with `confirmed`
    (`confirm` of every member, for --confirm-dt), the longest of those confirmed at dt/4, and its check."""
    d, e = pop.measures["distance"], pop.measures["efficiency"]
    ok = None if confirmed is None else np.asarray(confirmed["confirmed"], dtype=bool)
    if ok is not None and ok.any():
        rows = np.flatnonzero(ok)
        i = int(rows[longest(d[rows], e[rows])])
    else:
        i = longest(d, e)
    # Typed as individuals.parquet types them (NSGA-II's pymoo population holds swings as floats); the
    # measures only, as `simulate --json` gives them: what a simulation cost (problem.COSTS) is the tables'.
    measures = {k: (int(v[i]) if k == "swings" else v[i].item() if hasattr(v[i], "item") else v[i])
                for k, v in pop.measures.items() if k in MEASURES}
    record = {
        "genome": [float(x) for x in pop.X[i]],
        "generation": generation,
        "index": int(i),
        "body": config.body.to_dict(),
        "simulation": config.simulation.to_dict(),
        "measures": measures,
    }
    if confirmed is not None:  # only then: the record of a run without --confirm-dt is as it was
        record["confirm"] = {k: (v[i].item() if hasattr(v[i], "item") else v[i]) for k, v in confirmed.items()}
    return json_safe(record)


def confirm_front(pop: Population, generation: int, config: EvolveConfig) -> tuple[dict, pa.Table]:
    """--confirm-dt: every member of the final population re-simulated at dt/4 (`confirm.confirm`), and the
    table of its front (rank 1 in distance and efficiency): its rows of individuals.parquet with the
    confirm columns (front.parquet)."""
    c = confirm(pop.X, body=config.body, settings=config.simulation, measures=pop.measures)
    front = front_ranks(pop.measures["distance"], pop.measures["efficiency"]) == 1
    cols = {k: v[front] for k, v in columns(generation, pop).items()}
    cols.update({k: np.asarray(v)[front] for k, v in c.items()})
    return c, table([cols], FRONT_SCHEMA)


def _take_up(algo, start: Committed, folder: Path | None,
             what: str = "the checkpoint cannot be taken up") -> Population:
    """`algo` restored to where `start` (a resume's committed generations) left off; its last population.
    RunFolderError ("FOLDER: `what` (why)") if the algorithm cannot take them up."""
    prev = population(start.population)
    states = start.states or [None] * (start.done + 1)
    prev.state = states[-1]
    past = [population(h) for h in start.history]
    for p, s in zip(past, states, strict=True):
        p.state = s
    try:
        algo.restore(prev, start.done, history=past)
    except ValueError as e:
        raise runs.RunFolderError(f"{folder}: {what} ({e})") from None
    return prev


def _run(config, writer, start: Committed | None, problem, algo, on_generation) -> EvolveRun:
    history = [] if start is None else start.history
    rows = [] if start is None else start.rows
    prev = None if start is None else _take_up(algo, start, writer.folder)
    first = 0 if start is None else start.done + 1
    if start is not None:  # the budget's tallies as committed, and the genomes measured so far
        counted = "steps" in rows[-1]  # else committed before the tallies: -1, not counted
        for r in rows:
            r.setdefault("steps", -1)
            r.setdefault("distinct_evaluations", -1)
        problem.steps = max(0, int(rows[-1]["steps"]))
        for h in history:
            problem.note(np.column_stack([np.asarray(h[g], dtype=float) for g in GENE_NAMES]))
        if counted:
            problem.distinct = int(rows[-1]["distinct_evaluations"])
    archive = np.zeros((0, 2))
    for h in history:  # resumed: the front of everything simulated before
        archive = archive_front(archive, h["distance"], h["efficiency"])
    for g in range(first, config.generations):
        if g > 0 and spent(config, problem):  # checked before each generation: a resume may find it spent
            break
        rng = generation_rng(config.seed, g)
        pop = algo.first(rng) if g == 0 else algo.next(prev, g, rng)
        history.append(columns(g, pop))
        archive = archive_front(archive, pop.measures["distance"], pop.measures["efficiency"])
        rows.append(_summary(g, pop, prev if g > 0 else None, archive, problem.evaluations, config))
        rows[-1].update(steps=problem.steps, distinct_evaluations=problem.distinct)
        writer.generation(g, rows[-1], pop, problem.evaluations)
        if on_generation is not None:
            on_generation(rows[-1])
        prev = pop
    last = len(rows) - 1
    confirmed, front = (None, None)
    if config.confirm_dt:
        confirmed, front = confirm_front(prev, last, config)
    best = best_record(prev, last, config, confirmed)
    individuals = table(history, INDIVIDUAL_SCHEMA)
    writer.finish(last, individuals, rows, best, problem.evaluations, front=front)
    return EvolveRun(config=config, folder=writer.folder, individuals=individuals,
                     generations=generations_table(rows), best=best)


#: What one individual of the working population takes beside its rows: its genome and measures in the
#: algorithm's and the evaluator's arrays, several times over (a rough lower bound).
WORKING_BYTES = 4096


def memory_estimate(config: EvolveConfig) -> int:
    """About how many bytes a run of `config` holds at its end, at least: every generation's rows of
    individuals.parquet (kept in memory, then the table built from them, a float or pointer a column), and
    the working population."""
    rows = config.population * config.generations
    return 2 * rows * 8 * len(INDIVIDUAL_SCHEMA) + config.population * WORKING_BYTES


def check_memory(config: EvolveConfig) -> None:
    """`limits.ResourceLimitError`, before anything is written, if `memory_estimate(config)` exceeds what the
    address-space limit leaves or the machine's memory and swap."""
    from ..limits import check_memory as check

    check(needed=memory_estimate(config),
          what=f"a run of population {config.population:,} over {config.generations:,} generations")


def _problem(config: EvolveConfig, evaluator=None) -> BrachiationProblem:
    from .algorithms import NORMALISED

    return BrachiationProblem(body=config.body, settings=config.simulation, bounds=config.genome,
                              energy=config.selection.energy, normalised=config.algorithm in NORMALISED,
                              evaluator=evaluator)


def evolve(
    config: EvolveConfig | None = None,
    *,
    out: str | Path | None = None,
    on_generation: Callable[[dict], None] | None = None,
    evaluator=None,
) -> EvolveRun:
    """Run an evolution experiment (docs/evolution.md) from its first generation.

    With ``out``, the run folder is written (it must not exist, or be empty)
    under an exclusive lock, and committed after every generation; without,
    the run stays in memory. A run folder that was stopped (killed, even) is
    continued by `resume` (``brachiate.evolution.resume(folder)``, also
    ``brachiate.resume``), not by this function. ``on_generation`` is called
    with each generation's summary row. ``evaluator`` runs the simulations
    (default: `brachiate.evaluate` on this machine's threads;
    `brachiate.cluster.DaskEvaluator` spreads them over a cluster); it does
    not change the results. `limits.ResourceLimitError` if the run would not
    fit in memory (`check_memory`), before anything is written.

    ConfigError for a setting that would change nothing (`config.check_settings_read`:
    ``[mutation] rate`` with ``[mutation] kind = "none"``); RunFolderError for an ``out`` that is not
    empty, cannot be written or is held by another process; both before anything is written.
    """
    config = config or EvolveConfig()
    check_settings_read(config, "config")
    check_memory(config)
    problem = _problem(config, evaluator)
    algo = make_algorithm(config, problem)
    if out is None:
        return _run(config, checkpoint.Writer(None, config, None), None, problem, algo, on_generation)
    folder = Path(out)
    advice = {"other": "give out= another folder",
              "resume": f"continue it with brachiate.evolution.resume({str(folder)!r})"}
    runs.check_new_folder(folder, **advice)
    runs.create_folder(folder)
    with runs.FolderLock(folder):
        runs.check_new_folder(folder, **advice)  # again, under the lock: another writer may have come first
        checkpoint.tidy(folder, None)
        data = config_toml(config)
        runs.atomic_write(folder / runs.CONFIG, data)
        writer = checkpoint.Writer(folder, config, runs.sha256(data))
        return _run(config, writer, None, problem, algo, on_generation)


def load_config(folder: str | Path) -> EvolveConfig:
    """The config of the run in `folder` (its config.toml), read as every reader reads a run (`runs.open_run`):
    with read access alone, and RunFolderError unless config.toml and every file the commit record names are
    the files it committed (hash-checked)."""
    folder = Path(folder)
    data, _ = runs.open_run(folder)
    where = str(folder / runs.CONFIG)
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{where}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{where}: not valid TOML ({e})") from None
    return from_dict(doc, where)


def is_finished(folder: str | Path) -> bool:
    """Whether the run in `folder` has committed its end (False for anything unreadable)."""
    try:
        state = checkpoint.read_state(Path(folder))
    except runs.RunFolderError:
        return False
    return bool(state and state["finished"] and "extension" not in state)  # an extension begun: not finished


def resume(
    folder: str | Path, *, generations: int | None = None, on_generation: Callable[[dict], None] | None = None,
    evaluator=None,
) -> EvolveRun:
    """Continue the run in `folder` from its last commit; a finished run is only read back (and tidied).

    With ``generations``, the run is first set to that many generations, a finished run reopened: it
    ends with the same files, byte for byte, as a run asked for that many from the start (docs/evolution.md,
    "Extending a run"). An extension a crash interrupted is completed by any resume of the folder.

    Takes the folder's lock; RunFolderError if another process holds it, if
    the folder is not a run or its checkpoint is damaged, or if ``generations``
    is fewer than the run has committed or its algorithm cannot be extended;
    ConfigError if it is out of range; `limits.ResourceLimitError` if the run
    would not fit in memory (`check_memory`).
    """
    folder = Path(folder)
    runs.check_run_folder(folder)  # a writer's: the folder must be writable too
    config = load_config(folder)
    with runs.FolderLock(folder):
        config_bytes = (folder / runs.CONFIG).read_bytes()
        state = checkpoint.read_state(folder)
        target = target_generations(folder, generations, config=config, state=state)
        check_memory(dataclasses.replace(config, generations=target))
        if state is None and target != config.generations:  # nothing committed names config.toml: replace it
            config = dataclasses.replace(config, generations=target)
            config_bytes = config_toml(config)
            runs.atomic_write(folder / runs.CONFIG, config_bytes)
        elif state is not None and (target != config.generations or "extension" in state):
            config, state = _extend(folder, state, config, config_bytes, target, evaluator)
            config_bytes = (folder / runs.CONFIG).read_bytes()
        problem = _problem(config, evaluator)
        algo = make_algorithm(config, problem)
        writer = checkpoint.Writer(folder, config, runs.sha256(config_bytes))
        if state is None:  # stopped before its first generation was committed: start again
            checkpoint.tidy(folder, None)
            return _run(config, writer, None, problem, algo, on_generation)
        checkpoint.check_state(folder, state, config, config_bytes)
        if state["finished"]:
            return _finished(folder, config, state)
        if "format" in state:
            start = checkpoint.read(folder, state, config)
            checkpoint.tidy(folder, state)
        else:  # brachiate 0.1's layout: recommit generation `done` in this one, then go on
            start = checkpoint.read_legacy(folder, state, config)
            _recommit(writer, start, config)
        problem.evaluations = start.evaluations
        return _run(config, writer, start, problem, algo, on_generation)


def target_generations(folder: str | Path, generations: int | None = None, *, config: EvolveConfig | None = None,
                       state: dict | None = None) -> int:
    """How many generations `resume(folder, generations=...)` runs to (reads only): ``generations``, or the
    count of an extension begun, or the run's own. RunFolderError for fewer than the run has committed, or
    a count other than that of an extension begun; ConfigError for a count out of range."""
    folder = Path(folder)
    config = config or load_config(folder)
    state = checkpoint.read_state(folder) if state is None else state
    pending = None if state is None else state.get("extension")
    if pending is not None:
        if generations is not None and generations != pending["generations"]:
            raise runs.RunFolderError(f"{folder}: an extension to {pending['generations']} generations was begun; "
                                      f"finish it first (resume it with {pending['generations']} generations)")
        return pending["generations"]
    if generations is None or generations == config.generations:
        return config.generations
    dataclasses.replace(config, generations=generations)  # ConfigError if out of range
    committed = 0 if state is None else state["generation"] + 1
    if generations < committed:
        raise runs.RunFolderError(f"{folder}: the run has committed {committed} generations; it cannot be cut to "
                                  f"{generations} (give {committed} or more)")
    if state is not None and "format" not in state:
        raise runs.RunFolderError(f"{folder}: a run folder of brachiate 0.1 cannot be extended"
                                  + ("" if state["finished"] else "; resume it once first, then extend it"))
    return generations


def _extend(folder: Path, state: dict, config: EvolveConfig, config_bytes: bytes, target: int, evaluator):
    """Reopen the run in `folder` with `target` generations, by the protocol of `checkpoint.begin_extension`
    and `checkpoint.complete_extension`; (the new config, the new record). Before anything is written, the
    algorithm is shown to take the run up (epscma, whose schedule depends on the generation count and which
    needs every generation's state, cannot)."""
    checkpoint.check_state(folder, state, config, config_bytes)
    pending = state.get("extension")
    if pending is None:
        new = dataclasses.replace(config, generations=target)
        finished = checkpoint.history_of_finished(folder, state, config) if state["finished"] else None
        start = finished if finished is not None else checkpoint.read(folder, state, config)
        _take_up(make_algorithm(new, _problem(new, evaluator)), start, folder,
                 what=f"this {config.algorithm} run cannot be extended to {target} generations")
        state = checkpoint.begin_extension(folder, state, config_toml(new), target, finished)
    else:
        new = from_dict(tomllib.loads(pending["config"]), f"{folder}: {runs.CHECKPOINT_STATE} extension")
    return new, checkpoint.complete_extension(folder, state, new)


def _recommit(writer: checkpoint.Writer, start: Committed, config: EvolveConfig) -> None:
    """A brachiate 0.1 checkpoint written again in this layout, and committed; then its old files go."""
    for g in range(start.done):
        t = table([start.history[g]], INDIVIDUAL_SCHEMA)
        t = t.replace_schema_metadata({checkpoint.SUMMARY_KEY: json.dumps(start.rows[g]).encode()})
        runs.write_parquet(writer.folder / runs.part("populations", g), t)
    writer.generation(start.done, start.rows[-1], population(start.population), start.evaluations)
    runs.remove(writer.folder / runs.CHECKPOINT / "population.parquet")
    runs.remove_tree(writer.folder / runs.CHECKPOINT / "individuals")
    runs.remove(writer.folder / runs.GENERATIONS)


def _finished(folder: Path, config: EvolveConfig, state: dict) -> EvolveRun:
    """A finished run read back from its final files (hash-checked where the record names them)."""
    files = state.get("files", {})
    tables = {name: checkpoint.committed_table(folder, name, files) for name in (runs.INDIVIDUALS, runs.GENERATIONS)}
    try:
        best = json.loads(checkpoint.committed_bytes(folder, runs.BEST, files))
    except ValueError as e:
        raise runs.RunFolderError(f"{folder}: {runs.BEST} unreadable ({e})") from None
    checkpoint.tidy(folder, state)
    return EvolveRun(config=config, folder=folder, individuals=tables[runs.INDIVIDUALS],
                     generations=tables[runs.GENERATIONS], best=best)


@dataclass(frozen=True)
class Plan:
    """An evolve run checked and ready to start or go on, with nothing written yet (`plan`, `carry_out`).

    ``config`` is the run's settings (a resumed run's own, with the generations it runs to); ``extend_to``
    the generations asked of a resume (None: the run's own); ``finished``: a resumed run that has already
    committed its end and is asked for no more, so that carrying it out only reads it back.
    """

    config: EvolveConfig
    folder: Path
    resuming: bool
    extend_to: int | None = None
    finished: bool = False


def plan(
    *, resume: str | Path | None = None, generations: int | None = None, preset: str | None = None,
    config_file: str | Path | None = None, overrides: dict | None = None, assignments: list[str] | None = None,
    out: str | Path | None = None,
) -> Plan:
    """The run that `brachiate evolve` starts, checked before anything is written.

    With ``resume``, the run folder there, with ``generations`` the count to extend it to (its own
    settings are read back; the other arguments must be left out, which the caller checks); else a new run
    of ``preset`` (default: the config file's, else paper), ``config_file``, ``overrides`` (settings by
    field name, None for unset) and ``assignments`` (``"KEY=VALUE"``, as in a config file), into ``out``
    (default ``runs/NAME``). ConfigError for bad settings, RunFolderError for a folder that cannot take the
    run, `limits.ResourceLimitError` for a run that would not fit in memory (`check_memory`).
    """
    from .config import resolve

    if resume is not None:
        folder = Path(resume)
        runs.check_run_folder(folder)
        config = load_config(folder)
        target = target_generations(folder, generations)  # an extension checked before anything is written
        finished = is_finished(folder) and target == config.generations
        result = Plan(dataclasses.replace(config, generations=target), folder, True, generations, finished)
    else:
        overrides = dict(overrides or {})
        overrides.setdefault("generations", generations)
        config = resolve(preset_name=preset, config_file=config_file, overrides=overrides, assignments=assignments)
        folder = Path(out) if out is not None else Path("runs") / config.name
        runs.check_new_folder(folder)
        result = Plan(config, folder, False)
    check_memory(result.config)
    return result


def carry_out(plan: Plan, *, on_generation: Callable[[dict], None] | None = None, evaluator=None) -> EvolveRun:
    """Run `plan` (`evolve` or `resume`), a stopping signal (SIGINT, SIGTERM, SIGHUP) raising
    `runs.Interrupted` once what was committed is safe: the run folder is then resumable."""
    with runs.signals_interrupt():
        if plan.resuming:
            return resume(plan.folder, generations=plan.extend_to, on_generation=on_generation,
                          evaluator=evaluator)
        return evolve(plan.config, out=plan.folder, on_generation=on_generation, evaluator=evaluator)
