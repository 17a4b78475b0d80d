"""Sweeps: a grid of evolution runs spread over a Dask cluster, resumable, each run its own folder.

A sweep file names a base (``preset = "paper"`` or ``config = "base.toml"``),
any evolve setting applied to every run, and a ``[grid]`` whose every
combination is one run::

    preset = "paper"
    generations = 3
    population = 20
    [mutation]
    rate = 0.2
    [grid]
    seed = [0, 1, 2, 3]
    arm_length = [0.92, 1.37]     # or "body.arm_length"; a bare name must be unambiguous

Each run is exactly what ``brachiate evolve --no-report`` with the same
settings writes, in ``DIR/<name>``; its folder is written atomically and
checkpointed every generation (brachiate.runs), so it is always either
finished or resumable. A run task that finds its folder finished returns at
once, one that finds a checkpoint resumes it: re-running a sweep skips what
is done and finishes what was interrupted, and a task rescheduled by Dask
after its worker died takes up the dead worker's checkpoint.

The run folders are written by the workers: on a cluster, DIR must be on a
file system every worker sees (docs/cluster.md).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import re
from dataclasses import dataclass, fields
from pathlib import Path

import pyarrow as pa

from . import runs
from .cluster import check_open_files, check_scheduler
from .evolution.config import (
    SECTIONS,
    TOP_KEYS,
    ConfigError,
    EvolveConfig,
    check_settings_belong,
    read_toml,
    resolve_doc,
)


@dataclass(frozen=True)
class Point:
    """One run of a sweep: its name (its folder), its grid values and its resolved config; `old_name`, the
    name a sweep gave it before names said ``key=value`` (`folder_names` reads old sweeps' folders by it)."""

    name: str
    values: dict
    config: EvolveConfig
    old_name: str | None = None


def _grid_target(key: str, source: str) -> tuple[str | None, str]:
    """Where a grid key goes: (section or None for top level, field)."""
    if "." in key:
        section, name = key.split(".", 1)
        if section not in SECTIONS or name not in {f.name for f in fields(SECTIONS[section])}:
            raise ConfigError(f"{source}: [grid] {key!r} is not a setting")
        return section, name
    if key in TOP_KEYS:
        return None, key
    owners = [s for s, cls in SECTIONS.items() if key in {f.name for f in fields(cls)}]
    if not owners:
        raise ConfigError(f"{source}: [grid] {key!r} is not a setting")
    if len(owners) > 1:
        raise ConfigError(f"{source}: [grid] {key!r} is ambiguous; "
                          f"write one of {', '.join(o + '.' + key for o in owners)}")
    return owners[0], key


def _slug(v) -> str:
    s = json.dumps(v) if not isinstance(v, str) else v
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", s).strip("_")


def read_sweep(path: str | Path) -> list[Point]:
    """Every run of the sweep file, its config resolved and validated (ConfigError naming the problem)."""
    path = Path(path)
    doc = read_toml(path)
    source = str(path)
    grid = doc.pop("grid", {})
    if not isinstance(grid, dict) or not grid:
        raise ConfigError(f"{source}: needs a [grid] table with at least one key, e.g. seed = [0, 1, 2]")
    if "config" in doc:
        base_file = doc.pop("config")
        if not isinstance(base_file, str):
            raise ConfigError(f"{source}: config must be a file name")
        base_path = (path.parent / base_file) if not Path(base_file).is_absolute() else Path(base_file)
        base = read_toml(base_path)
        for k, v in doc.items():  # the sweep file's own settings override the base config's
            if isinstance(v, dict) and isinstance(base.get(k), dict):
                base[k] = {**base[k], **v}
            else:
                base[k] = v
        doc = base
    targets = {}
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"{source}: [grid] {key} must be a non-empty list")
        if len(set(map(json.dumps, values))) != len(values):
            raise ConfigError(f"{source}: [grid] {key} lists a value twice")
        targets[key] = _grid_target(key, source)
    keys = list(grid)
    points = []
    for i, combo in enumerate(itertools.product(*(grid[k] for k in keys))):
        point_doc = {k: (dict(v) if isinstance(v, dict) else v) for k, v in doc.items()}
        values = dict(zip(keys, combo, strict=True))
        for key, value in values.items():
            section, name = targets[key]
            if section is None:
                point_doc[name] = value
            else:
                point_doc.setdefault(section, {})
                point_doc[section][name] = value
        where = f"{source} (run {', '.join(f'{k} = {v}' for k, v in values.items())})"
        config = resolve_doc(point_doc, where)
        check_settings_belong(point_doc, config, where)  # a grid may change the algorithm per run
        name = f"{i:03d}-" + "-".join(f"{k.split('.')[-1]}={_slug(v)}" for k, v in values.items())
        old = f"{i:03d}-" + "-".join(f"{k.split('.')[-1]}{_slug(v)}" for k, v in values.items())
        points.append(Point(name=name, values=values, config=config, old_name=old))
    return points


def folder_names(points: list[Point], folder: Path) -> list[Point]:
    """The points with the names their folders have in `folder`: a sweep written before names said
    ``key=value`` (``000-seed0-stable_ruleliteral``, a run folder of that name there and none of the new names)
    keeps its names for every run, so it resumes and reads as it was; else the new names
    (``000-seed=0-stable_rule=literal``)."""
    folder = Path(folder)
    renamed = [p for p in points if p.old_name and p.old_name != p.name]
    old = (any((folder / p.old_name).is_dir() for p in renamed)
           and not any((folder / p.name).exists() for p in renamed))
    return [dataclasses.replace(p, name=p.old_name) if old and p in renamed else p for p in points]


def run_status(folder: Path) -> str:
    """``finished`` (its end committed), ``resumable`` (a config to go on from), or ``new``."""
    from .evolution.run import is_finished

    if is_finished(folder):
        return "finished"
    if (folder / runs.CONFIG).is_file():
        return "resumable"
    return "new"


def check_folder(folder: Path) -> None:
    """RunFolderError unless `folder` can hold the sweep: an existing folder that can be written, or one that
    can be created (`runs.check_new_folder`, what ``evolve`` checks of a new run folder); nothing is created."""
    folder = Path(folder)
    if not folder.exists() and not folder.is_symlink():
        runs.check_new_folder(folder)
        return
    if not folder.is_dir():
        raise runs.RunFolderError(f"{folder}: exists and is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):  # a read-only file system too, for root as for anyone
        raise runs.RunFolderError(f"{folder}: not writable")


def _first_difference(a: dict, b: dict, prefix: str = "") -> str | None:
    for k in sorted(set(a) | set(b)):
        x, y = a.get(k), b.get(k)
        if isinstance(x, dict) and isinstance(y, dict):
            found = _first_difference(x, y, f"{prefix}{k}.")
            if found:
                return found
        elif x != y:
            return f"{prefix}{k}: {json.dumps(x)} in the run, {json.dumps(y)} in the sweep file"
    return None


def check_configs(points: list[Point], folder: Path) -> None:
    """RunFolderError if a run folder of the sweep, finished or not, holds a run with other settings than its
    point's (the sweep file was changed since): checked before anything runs, finished runs included."""
    from .evolution.run import load_config

    for p in points:
        f = Path(folder) / p.name
        if (f / runs.CONFIG).is_file():
            held = load_config(f)
            if held != p.config:
                what = _first_difference(held.to_dict(), p.config.to_dict())
                raise runs.RunFolderError(f"{f}: holds a run with other settings than this sweep's"
                                          + (f" ({what})" if what else "")
                                          + "; give another folder, or restore the sweep file")


def run_point(config: EvolveConfig, folder: str) -> dict:
    """A Dask task: finish the run in `folder` (start, resume, or nothing if finished); its last generation."""
    from .evolution import evolve, resume
    from .evolution.run import load_config

    f = Path(folder)
    status = run_status(f)
    if status == "new":
        evolve(config, out=f)  # refuses a folder that holds anything but an interrupted start
    else:
        if load_config(f) != config:
            raise runs.RunFolderError(f"{f}: holds a run with other settings than this sweep's")
        resume(f)  # a finished run is only checked and tidied
    return final_row(f)


def final_row(folder: Path) -> dict:
    """The last row of a finished run's generations.parquet."""
    return runs.read_table(folder / runs.GENERATIONS).to_pylist()[-1]


@dataclass
class Outcome:
    """What a sweep ended with: each finished run's last generation, each failed run's error."""

    finals: dict[str, dict]
    errors: dict[str, str]


def run(points: list[Point], folder: Path, *, cluster=None, on_progress=None, poll_s: float = 0.2) -> Outcome:
    """Finish every run of the sweep in `folder`; sweep.parquet rewritten whenever a run ends.

    With `cluster`, a function that returns a context manager of a
    `distributed.Client` (`brachiate.cluster.client`, say), each unfinished
    run is one task on that cluster; without, they run one after another in
    this process. The sweep folder's lock is taken first, so a second writer
    is refused before any cluster starts (each run's folder is locked by the
    process that writes it); a folder that cannot be written, or a run folder
    whose settings are no longer its point's, is refused (RunFolderError)
    before any run starts. ``on_progress(done, total, running, failed)`` is
    called as runs end. An exception (Ctrl-C's `Interrupted` among them) cancels what
    is still pending; every run folder stays finished or resumable.
    """
    check_folder(folder)
    points = folder_names(points, folder)
    runs.create_folder(folder)
    with runs.FolderLock(folder):
        for p in runs.leftovers(folder):  # of an interrupted sweep.parquet write
            runs.remove(p)
        check_configs(points, folder)
        finals = {p.name: run_point(p.config, str(folder / p.name)) for p in points
                  if run_status(folder / p.name) == "finished"}  # checked, and tidied if a crash left parts
        errors: dict[str, str] = {}
        todo = [p for p in points if p.name not in finals]

        def report(running: int) -> None:
            write_sweep_table(folder, points, finals, errors)
            if on_progress is not None:
                on_progress(len(finals) + len(errors), len(points), running, len(errors))

        if cluster is None:
            for p in todo:
                if on_progress is not None:
                    on_progress(len(finals) + len(errors), len(points), 1, len(errors))
                try:
                    finals[p.name] = run_point(p.config, str(folder / p.name))
                except (runs.RunFolderError, ValueError, OSError) as e:
                    errors[p.name] = f"{type(e).__name__}: {runs.one_line(str(e))}"
                report(0)
            if not todo:
                report(0)
            return Outcome(finals, errors)
        if todo:
            with cluster() as client:
                _on_cluster(client, todo, folder, finals, errors, report, poll_s)
        else:  # every run finished already (resumed, or folders moved in): the table still says so
            report(0)
        return Outcome(finals, errors)


def _on_cluster(client, todo, folder, finals, errors, report, poll_s) -> None:
    import time

    futures = {client.submit(run_point, p.config, str(folder / p.name), pure=False,
                             key=f"brachiate-{p.name}-{id(client)}"): p.name for p in todo}
    pending = set(futures)
    report(len(pending))
    try:
        while pending:
            time.sleep(poll_s)
            done = {f for f in pending if f.done()}
            pending -= done
            for f in done:
                name = futures[f]
                if f.status == "finished":
                    finals[name] = f.result()
                else:
                    e = f.exception()
                    errors[name] = f"{type(e).__name__}: {runs.one_line(str(e))}"
            if done:
                report(sum(len(v) for v in client.processing().values()))
    except BaseException:
        client.cancel(list(pending))
        raise


SWEEP_TABLE = "sweep.parquet"
FINAL_COLUMNS = (
    "evaluations", "max_distance", "efficiency_of_longest", "best_complete_efficiency", "complete",
    "max_efficiency", "mean_distance", "mean_periodicity", "hypervolume", "hypervolume_all",
)


def sweep_table(points: list[Point], finals: dict[str, dict], errors: dict[str, str]) -> pa.Table:
    """One row per run: its name, grid values, main settings, final measures and status."""
    cols: dict[str, list] = {"run": [], "status": [], "error": []}
    grid_keys = list(points[0].values) if points else []
    for k in grid_keys:
        cols[f"grid.{k}"] = []
    for k in ("preset", "algorithm", "seed", "population", "generations", "arm_length"):
        cols[k] = []
    for k in FINAL_COLUMNS:
        cols[k] = []
    for p in points:
        final = finals.get(p.name)
        cols["run"].append(p.name)
        cols["status"].append("finished" if final else ("failed" if p.name in errors else "unfinished"))
        cols["error"].append(errors.get(p.name, ""))
        for k in grid_keys:
            cols[f"grid.{k}"].append(str(p.values[k]))
        c = p.config
        for k, v in (("preset", c.preset), ("algorithm", c.algorithm), ("seed", c.seed),
                     ("population", c.population), ("generations", c.generations),
                     ("arm_length", c.body.arm_length)):
            cols[k].append(v)
        for k in FINAL_COLUMNS:
            v = final.get(k) if final else None
            cols[k].append(None if v is None else float(v))
    return pa.table(cols)


def write_sweep_table(out: Path, points, finals, errors) -> None:
    runs.write_parquet(out / SWEEP_TABLE, sweep_table(points, finals, errors))


@dataclass(frozen=True)
class Plan:
    """A sweep checked and ready to run, with nothing written yet: its points, its folder and each run's
    status there (`run_status`)."""

    points: list[Point]
    folder: Path
    status: dict[str, str]

    @property
    def todo(self) -> list[Point]:
        """The points whose run is not finished."""
        return [p for p in self.points if self.status[p.name] != "finished"]


def plan(sweep_file: str | Path, *, out: str | Path | None = None, scheduler: str | None = None,
         local: int | None = None) -> Plan:
    """The sweep of `sweep_file` into ``out`` (default ``runs/STEM``), checked before anything is written:
    the file (ConfigError), the folder and the runs already in it, which must be of the same points
    (RunFolderError), the scheduler's address, or the open files a local cluster of ``local`` workers needs
    (ClusterError)."""
    points = read_sweep(sweep_file)
    folder = Path(out) if out is not None else Path("runs") / Path(sweep_file).stem
    check_folder(folder)
    points = folder_names(points, folder)  # an old sweep's runs keep their folders' names
    check_configs(points, folder)  # a changed sweep file is refused, finished or not
    if scheduler is not None:
        check_scheduler(scheduler)
    result = Plan(points, folder, {p.name: run_status(folder / p.name) for p in points})
    if result.todo and scheduler is None:
        check_open_files(local or 1)
    return result
