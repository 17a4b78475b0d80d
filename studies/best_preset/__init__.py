"""The preset `best` against the goals set for the stronger optimisers (writes a section of docs/best_preset.md
and results/best_preset/NAME.json).

    nice -n 10 .venv/bin/python -m studies.best_preset --seeds 30,31,32 --name best_preset_30
    nice -n 10 .venv/bin/python -m studies.best_preset --seeds 30,31 --set budget.unit=steps \
        --set budget.steps=6082002 --name best_preset_steps          # the paper's budget in RK4 steps
    nice -n 10 .venv/bin/python -m studies.best_preset --seeds 30,31 --from-runs runs/study/orbitcma \
        --name best_preset_30                                        # a sweep's finished runs, read back
    studies/best_preset/run_seeds.sh runs/best10 530 30 31           # ten times the budget, timed, then:
    nice -n 10 .venv/bin/python -m studies.best_preset --seeds 30,31 --set generations=530 \
        --from-runs runs/best10 --run-log runs/best10/log.txt --goal-hv 1 --name best_preset_10x

For each seed, one run of ``brachiate evolve --preset best`` (in memory), at the paper's budget
(100 × 53: 5196 simulations) unless `--set budget...` says otherwise. With `--from-runs DIR`, nothing is run:
the finished run of each seed in DIR (a sweep's folder of run folders, as `studies.study` makes them) is read
back, hash-checked, and refused unless its config is this arm's setting for setting (`--run-log`: the runs' wall and CPU
time and load average, from the log studies/best_preset/run_seeds.sh writes); its individuals.parquet
holds every individual of every generation, which is what an in-memory run is measured on too (results/best_preset/
from_runs_check.json: the same measures to the last bit on one seed). Measured on every individual of every
generation (each generation's population; a genome simulated but not kept is not seen: on seed 30 the front's HV
is 4e-6 below the whole archive's, results/optimisers/from_sweep_check.json):

- the non-dominated front's hypervolume as a fraction of the reference front's
  (results/fronts/torque_max_1.parquet; `brachiate.analysis.indicators.hypervolume`, on the normalised square
  of docs/optimisers.md), its members confirmed at dt/4 first (`brachiate.evolution.confirm.confirm`): a
  member that fails is dropped and the front taken again, until all of it holds ("front (unconfirmed)": the
  members of the final front, and those of the first front that failed);
- the longest confirmed 60-swing brachiator, and the longest confirmed 60-swing one at η >= 2 m/J;
- the goal: on every seed a confirmed 60-swing brachiator of >= 160 m at >= 5 m/J (the efficient gait
  family of the reference front), and a median hypervolume fraction >= 0.9; with `--goal-hv H` (the goal at
  ten times the budget, H = 1), a median hypervolume fraction >= H alone;
- what each run cost: generations, simulations, distinct genomes and RK4 steps (docs/optimisers.md, "A fair
  budget").

Each arm (`--name NAME`, default OUT's name) is the section NAME of OUT.md (the prose around it is left as
it is) and results/best_preset/NAME.json, with its provenance (commit, start and end, wall, load average).
Seeds 1-6 and 100-102 were used for tuning (docs/optimisers.md); measure on others (30-59: the study's
orbitcma arm, docs/study.md).

`--set KEY=VALUE` changes the preset as `brachiate evolve --set` does (e.g. to measure a variant). The gibbon
arm (arm 0.92 m), against its own reference front and 99% of its 110.4 m ceiling:

    nice -n 10 .venv/bin/python -m studies.best_preset --seeds 30,31 --set body.arm_length=0.92 \
        --reference results/fronts/gibbon_torque_max_1.parquet --goal-distance 109.3 --goal-eta 2 \
        --out docs/best_preset_gibbon --name best_preset_gibbon_30
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np
import pyarrow as pa

import brachiate
import studies
from brachiate import docsection, runs
from brachiate.analysis import indicators
from brachiate.analysis.fronts import load_front, nondominated
from brachiate.evolution import resolve
from brachiate.evolution.config import planned_simulations
from brachiate.evolution.confirm import confirm
from brachiate.evolution.run import is_finished, load_config
from brachiate.genome import GENE_NAMES

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "results" / "fronts" / "torque_max_1.parquet"
DATA = ROOT / "results" / "best_preset"
GOAL_D, GOAL_ETA, GOAL_HV = 160.0, 5.0, 0.9


def measure(seed: int, assignments: list[str], ref_hv: float, goal_d: float = GOAL_D,
            goal_eta: float = GOAL_ETA, from_runs: Path | None = None, run_log: dict | None = None) -> dict:
    """One seed's run, measured: run here in memory, or, with `from_runs`, the finished run of that seed in the
    folder `from_runs` read back (its config must be the one this arm asks for; `read_run`), its wall and CPU
    time and load average taken from `run_log` (`read_run_log`) where it holds the seed."""
    config = resolve(preset_name="best", overrides={"seed": seed}, assignments=assignments)
    t0 = time.time()
    if from_runs is None:
        run = brachiate.evolve(config)
        individuals, generations, wall, source = run.individuals, run.generations, time.time() - t0, None
    else:
        folder, individuals, generations = read_run(from_runs, config)
        timed = (run_log or {}).get(seed, {})
        wall, source = timed.get("wall_s"), f"{_runs_name(from_runs)}/{folder.name}"
    out = measure_tables(config, individuals, generations, ref_hv, goal_d, goal_eta)
    return {"seed": seed, **({"run": source} if source else {}), "evaluations": out.pop("evaluations"),
            "distinct": out.pop("distinct"), "steps": out.pop("steps"), "generations": out.pop("generations"),
            "wall_s": None if wall is None else round(wall, 1),
            **({"measure_wall_s": round(time.time() - t0, 1)} if from_runs is not None else {}),
            **({k: v for k, v in timed.items() if k != "wall_s"} if from_runs is not None else {}), **out}


_LOG = {"commit": re.compile(r"seed (\d+) commit (\S+)$"),
        "command": re.compile(r"seed (\d+) command (.+)$"),
        "start": re.compile(r"seed (\d+) start (\S+) load (\S+) (\S+) (\S+)$"),
        "time": re.compile(r"seed (\d+) time: wall (\S+) s user (\S+) s sys (\S+) s$"),
        "end": re.compile(r"seed (\d+) end (\S+) rc (\d+) load (\S+) (\S+) (\S+)$")}


def read_run_log(path: Path) -> dict[int, dict]:
    """The runs timed in the log that studies/best_preset/run_seeds.sh writes, by seed: its start and end (UTC),
    wall and CPU (user + system) seconds, load averages (1, 5, 15 min) at start and end, and the commit and
    command where the log names them. Only runs that ended with status 0 are kept (a run still going, killed
    or failed is no run here); a seed run again is its last run. Lines of other kinds are ignored."""
    runs_, done = {}, {}
    for line in Path(path).read_text().splitlines():
        for kind, rx in _LOG.items():
            m = rx.match(line.strip())
            if not m:
                continue
            seed, g = int(m.group(1)), m.groups()[1:]
            if kind == "commit":
                runs_[seed] = {"run_commit": g[0]}
            elif kind == "command":
                runs_.setdefault(seed, {})["run_command"] = g[0]
            elif kind == "start":
                r = runs_.setdefault(seed, {})
                r.update({"run_started": g[0], "load_average_start": [float(x) for x in g[1:]]})
            elif kind == "time":
                runs_.setdefault(seed, {}).update({"wall_s": float(g[0]), "cpu_s": round(float(g[1]) + float(g[2]), 2)})
            else:
                r = runs_.pop(seed, {})
                if int(g[1]) == 0 and "wall_s" in r:
                    done[seed] = {**r, "run_ended": g[0], "load_average_end": [float(x) for x in g[2:]]}
                else:
                    done.pop(seed, None)
            break
    return done


def read_run(folder: Path, config) -> tuple[Path, pa.Table, pa.Table]:
    """The finished run of `config`'s seed in `folder` (a sweep's folder of runs, each with its config.toml),
    read as every reader reads a run (`evolution.load_config`: hash-checked): its folder, individuals.parquet
    and generations.parquet. ValueError unless exactly one finished run there has that seed, and its config is
    `config`, setting for setting."""
    found = []
    for run in sorted(p for p in Path(folder).iterdir() if (p / "config.toml").is_file()):
        if load_config(run).seed == config.seed:
            found.append(run)
    if len(found) != 1:
        raise ValueError(f"{folder}: {len(found)} runs of seed {config.seed}, not one")
    run = found[0]
    theirs = load_config(run)
    if theirs.to_dict() != config.to_dict():
        diff = sorted(k for k in config.to_dict() if theirs.to_dict().get(k) != config.to_dict()[k])
        raise ValueError(f"{run}: not the run this arm asks for (its config differs in {', '.join(diff)})")
    _, record = runs.open_run(run)
    if not is_finished(run) or record is None or "files" not in record:
        raise ValueError(f"{run}: not a finished run")
    tables = [runs.table_of(runs.read_checked(run, name, record["files"][name]), str(run / name))
              for name in ("individuals.parquet", "generations.parquet")]
    return run, *tables


def measure_tables(config, individuals: pa.Table, generations: pa.Table, ref_hv: float, goal_d: float = GOAL_D,
                   goal_eta: float = GOAL_ETA) -> dict:
    """The measures of one run's tables (every individual of every generation, and the generations)."""
    ind = individuals.to_pydict()
    X = np.column_stack([ind[g] for g in GENE_NAMES])
    cost = {"evaluations": generations.column("evaluations")[-1].as_py(),
            "distinct": generations.column("distinct_evaluations")[-1].as_py(),
            "steps": generations.column("steps")[-1].as_py(), "generations": generations.num_rows}
    return {**cost, **measure_archive(config, X, ind["distance"], ind["efficiency"], ind["stop_reason"],
                                      ind["swings"], ref_hv, goal_d, goal_eta)}


def measure_archive(config, X, distance, efficiency, stop_reason, swings, ref_hv: float, goal_d: float = GOAL_D,
                    goal_eta: float = GOAL_ETA) -> dict:
    """The measures of `measure` on an archive of simulated genomes X (rows may repeat) and their measures,
    simulated under `config`'s body and settings: the front confirmed at dt/4, its hypervolume fraction, the
    longest confirmed 60-swing brachiator and the goal (also for a search that `brachiate.evolve` does not run,
    studies/routes)."""
    d, e = np.asarray(distance, float), np.asarray(efficiency, float)
    X, idx = np.unique(np.asarray(X, float), axis=0, return_index=True)  # survivors repeat across generations
    d, e = d[idx], e[idx]
    stop = np.asarray(stop_reason, dtype=object)[idx]
    swings = np.asarray(swings)[idx]
    # confirm every 60-swing candidate for the goals, and the front: a front member that fails at dt/4 is
    # dropped and the front taken again among the rest, until every member of it holds
    ok = np.zeros(len(d), dtype=bool)
    checked = np.zeros(len(d), dtype=bool)
    want = (stop == "complete") & ((d >= goal_d) | (e >= goal_eta))
    first_front = nondominated(d, e)
    while True:
        alive = np.flatnonzero(~checked | ok)
        front = np.zeros(len(d), dtype=bool)
        front[alive] = nondominated(d[alive], e[alive])
        rows = np.flatnonzero((front | want) & ~checked)
        if not rows.size:
            break
        m = {"distance": d[rows], "swings": swings[rows], "stop_reason": stop[rows]}
        ok[rows] = confirm(X[rows], body=config.body, settings=config.simulation, measures=m)["confirmed"]
        checked[rows] = True
        want[:] = False
    ceiling = config.distance_ceiling
    cf = front & ok
    hv = indicators.hypervolume(d[cf], e[cf], ceiling)
    complete = (stop == "complete") & ok
    at_goal = complete & (e >= goal_eta)
    return {
        "front": int(cf.sum()),
        "front_unconfirmed": int((first_front & checked & ~ok).sum()),
        "hypervolume": hv,
        "hypervolume_fraction": hv / ref_hv,
        "longest_60": float(d[complete].max()) if complete.any() else 0.0,
        "longest_60_eta": float(e[complete][np.argmax(d[complete])]) if complete.any() else 0.0,
        "longest_60_at_2": float(d[at_goal].max()) if at_goal.any() else 0.0,
        "best_eta_at_160": float(e[complete & (d >= goal_d)].max()) if (complete & (d >= goal_d)).any() else 0.0,
        "goal": bool((at_goal & (d >= goal_d)).any()),
    }


def budget_words(config) -> str:
    """The budget of `config`'s runs, as the section's first sentence names it."""
    if config.budget.unit == "steps":
        return f"the paper's budget in RK4 steps ({config.budget.steps:,})"
    if config.budget.unit == "simulations" and not config.budget.simulations and config.population == 100:
        if config.generations == 53:
            return "the paper's budget"
        if config.generations % 53 == 0:
            return (f"{config.generations // 53} times the paper's budget (100 × {config.generations}, "
                    f"{planned_simulations(100, config.generations):,} simulations)")
    return f"a budget of {config.population} × {config.generations} ({config.budget.unit})"


def write(out: Path, data: Path, results: list[dict], assignments: list[str], ref_hv: float, command: str,
          reference: Path = REFERENCE, goal_d: float = GOAL_D, goal_eta: float = GOAL_ETA, *, name: str | None = None,
          provenance: dict | None = None, goal_hv: float | None = None) -> None:
    """DATA/NAME.json (the runs, the summary and `provenance`), and the section NAME of OUT.md (its table),
    the rest of the page left as it is (`brachiate.docsection`); NAME is OUT's name unless given. The goal is
    the goal brachiator on every seed and a median hypervolume fraction >= 0.9, or, with `goal_hv`, a median
    hypervolume fraction >= `goal_hv` alone (the goal at ten times the budget)."""
    name = name or out.name
    fractions = [r["hypervolume_fraction"] for r in results]
    median = statistics.median(fractions)
    hv_goal = GOAL_HV if goal_hv is None else goal_hv
    reached = median >= hv_goal and (goal_hv is not None or all(r["goal"] for r in results))
    summary = {
        "command": command,
        "settings": assignments,
        **(provenance or {}),
        "reference_hypervolume": ref_hv,
        "median_hypervolume_fraction": median,
        "seeds_at_goal": sum(r["goal"] for r in results),
        "seeds": len(results),
        **({} if goal_hv is None else {"goal": f"median hypervolume fraction >= {goal_hv:g}"}),
        "goal_reached": reached,
        "runs": results,
    }
    data.mkdir(parents=True, exist_ok=True)
    (data / f"{name}.json").write_text(json.dumps(summary, indent=1) + "\n")
    config = resolve(preset_name="best", assignments=assignments)
    budget = budget_words(config)
    goal = (f"Goal: on every seed a confirmed 60-swing brachiator of >= {goal_d:g} m at >= {goal_eta:g} m/J, and a "
            f"median hypervolume >= {GOAL_HV:.0%} of the reference front's" if goal_hv is None else
            f"Goal: a median hypervolume >= {goal_hv:.0%} of the reference front's")
    timed = any("cpu_s" in r for r in results)
    # with a median-only goal, a seed's own column is the goal brachiator, which is then not the goal
    column = "goal" if goal_hv is None else f"60-swing >= {goal_d:g} m at >= {goal_eta:g} m/J"
    seeds = studies.seed_ranges([r["seed"] for r in results], dash="-")
    lines = [
        f"`{command}` (studies/best_preset; {studies.shown(data / f'{name}.json')}): one `--preset best` run a seed at "
        f"{budget}, seeds {seeds}, measured on every individual of every generation, each front member "
        f"confirmed at dt/4 first. {goal} ({ref_hv:.3f}, {studies.shown(reference)}).",
        "",
        f"Settings beyond the preset: {', '.join(assignments) or 'none'}. Median hypervolume fraction "
        f"{median:.3f}; seeds with a confirmed 60-swing brachiator of >= {goal_d:g} m "
        f"at >= {goal_eta:g} m/J: {summary['seeds_at_goal']} of {len(results)}. Goal reached: "
        f"{'yes' if reached else 'no'}.",
        "",
        f"| seed | HV fraction | longest 60-swing [m] (its η [m/J]) | best η at D >= {goal_d:g} m [m/J] | {column} | "
        "front (unconfirmed) | generations | simulations | distinct genomes | RK4 steps [10^6] | wall [s] |"
        + (" CPU [s] | load (start, end) |" if timed else ""),
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |" + (" --- | --- |" if timed else ""),
    ]
    for r in results:
        steps = f"{r['steps'] / 1e6:.1f}" if "steps" in r else "not counted"
        wall = "–" if r.get("wall_s") is None else f"{r['wall_s']:.0f}"
        lines.append(f"| {r['seed']} | {r['hypervolume_fraction']:.3f} | {r['longest_60']:.2f} "
                     f"({r['longest_60_eta']:.2f}) | {r['best_eta_at_160']:.2f} | {'yes' if r['goal'] else 'no'} | "
                     f"{r['front']} ({r['front_unconfirmed']}) | {r.get('generations', '–')} | {r['evaluations']:,} | "
                     f"{r.get('distinct', '–')} | {steps} | {wall} |" + (_timed_cells(r) if timed else ""))
    lines.append("")
    if any(r.get("wall_s") is None for r in results):
        lines.append("Wall \"–\": the run was read back from its folder (`--from-runs`), not run here; its folder "
                     "records no wall time of its own.")
    lines.append("Wall times are on a shared, loaded machine: not timings.")
    docsection.write_section(out.with_suffix(".md"), name, "\n".join(lines))


def _timed_cells(r: dict) -> str:
    """A run's CPU seconds and 1-minute load average at its start and end, as table cells."""
    if "cpu_s" not in r:
        return " – | – |"
    return f" {r['cpu_s']:.0f} | {r['load_average_start'][0]:.1f}, {r['load_average_end'][0]:.1f} |"


def commit() -> str:
    """The commit of the code that makes the numbers (src, studies), marked if that code has changes not
    committed: taken when the study starts, since a commit made while it runs is not the code it ran."""
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "src", "studies"], cwd=ROOT,
                           capture_output=True, text=True).stdout.strip()
    return head + (" (with uncommitted changes to the code)" if dirty else "")


def _provenance(started: float, load: tuple, code: str) -> dict:
    return {"commit": code,
            "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started)),
            "ended": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "wall_s": round(time.time() - started, 1), "cpus": os.cpu_count(),
            "load_average_start": [round(x, 2) for x in load],
            "load_average_end": [round(x, 2) for x in os.getloadavg()]}


def _runs_name(path: Path) -> str:
    """A folder of runs as results and docs may name it: relative to the repository where it lies inside it,
    else its last three parts (a study's sweep folder, ``runs/study/NAME`` as `studies.study --out runs/study`
    makes it), never a machine's own path."""
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else "/".join(path.parts[-3:])


def main(argv: list[str] | None = None) -> int:
    started, load, code = time.time(), os.getloadavg(), commit()
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default=",".join(str(s) for s in range(1, 11)), help="comma-separated seeds")
    p.add_argument("--set", dest="assignments", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "best_preset",
                   help="the page OUT.md, whose section NAME gets the table")
    p.add_argument("--name", default=None, help="the arm's name: its section of OUT.md and DATA/NAME.json "
                                                "(default: OUT's name)")
    p.add_argument("--data", type=Path, default=DATA, help="the folder of the JSON (default results/best_preset)")
    p.add_argument("--reference", type=Path, default=REFERENCE, help="the reference front to measure against")
    p.add_argument("--goal-distance", type=float, default=GOAL_D, help="the goal's 60-swing distance [m]")
    p.add_argument("--goal-eta", type=float, default=GOAL_ETA, help="the goal's efficiency [m/J]")
    p.add_argument("--from-runs", type=Path, default=None, metavar="DIR",
                   help="run nothing: measure the finished runs of these seeds in DIR (a sweep's folder of run "
                        "folders), each of whose config must be this arm's")
    p.add_argument("--run-log", type=Path, default=None, metavar="FILE",
                   help="with --from-runs: the runs' wall and CPU time and load average, from this log of "
                        "studies/best_preset/run_seeds.sh")
    p.add_argument("--goal-hv", type=float, default=None, metavar="H",
                   help="the goal is a median hypervolume fraction >= H alone (at ten times the budget: 1); "
                        "default: the goal brachiator on every seed and a median >= 0.9")
    p.add_argument("--rescore", action="store_true",
                   help="run nothing: measure NAME.json's runs against the reference front again (a run's own "
                        "hypervolume does not depend on it) and rewrite its section and its JSON")
    p.add_argument("--merge", action="append", default=[], metavar="FILE.json",
                   help="run nothing: merge the runs of these JSON files of this study (seeds run in several "
                        "processes), rescored as --rescore does")
    a = p.parse_args(argv)
    name = a.name or a.out.name
    seeds = [int(s) for s in a.seeds.split(",")]
    ref = load_front(a.reference)
    ref_hv = indicators.hypervolume(ref.columns["distance"], ref.columns["efficiency"],
                                    indicators.distance_ceiling(ref.body, ref.settings))
    if a.rescore or a.merge:
        parts = [json.loads(Path(f).read_text()) for f in a.merge] or [json.loads((a.data / f"{name}.json")
                                                                                  .read_text())]
        results = sorted([{**r, "hypervolume_fraction": r["hypervolume"] / ref_hv,
                           "goal": r["best_eta_at_160"] >= a.goal_eta and r["longest_60"] >= a.goal_distance}
                          for old in parts for r in old["runs"]], key=lambda r: r["seed"])
        commands = " and ".join(old["command"].split(" (rescored")[0] for old in parts)
        command = (commands if len(parts) == 1 else f"{commands}, merged") + \
            f" (rescored against {studies.shown(a.reference)} at >= {a.goal_distance:g} m, >= {a.goal_eta:g} m/J" \
            " by --rescore)"
        keys = ("commit", "started", "ended", "wall_s", "cpus", "load_average_start", "load_average_end")
        provenance = {"parts": [{"command": old["command"], **{k: old[k] for k in keys if k in old}} for old in parts]}
        write(a.out, a.data, results, parts[0]["settings"], ref_hv, command, a.reference, a.goal_distance, a.goal_eta,
              name=name, provenance=provenance, goal_hv=a.goal_hv)
        return 0
    if a.run_log is not None and a.from_runs is None:
        p.exit(2, "python -m studies.best_preset: error: --run-log needs --from-runs (it times runs read back)\n")
    try:
        run_log = None if a.run_log is None else read_run_log(a.run_log)
    except OSError as e:
        p.exit(2, f"python -m studies.best_preset: error: {e}\n")
    results = []
    for seed in seeds:
        try:
            results.append(measure(seed, a.assignments, ref_hv, a.goal_distance, a.goal_eta, a.from_runs, run_log))
        except (ValueError, OSError) as e:  # a folder of runs that is not this arm's (RunFolderError included)
            p.exit(2, f"python -m studies.best_preset: error: {e}\n")
        print(json.dumps(results[-1]), flush=True)
    command = f"python -m studies.best_preset --seeds {a.seeds}" + "".join(f" --set {s}" for s in a.assignments)
    if a.reference != REFERENCE:
        command += (f" --reference {studies.shown(a.reference)} --goal-distance {a.goal_distance:g}"
                    f" --goal-eta {a.goal_eta:g}")
    if a.from_runs is not None:
        command += f" --from-runs {_runs_name(a.from_runs)}"
    if a.run_log is not None:
        command += f" --run-log {_runs_name(a.run_log)}"
    if a.goal_hv is not None:
        command += f" --goal-hv {a.goal_hv:g}"
    if a.out.resolve() != (ROOT / "docs" / "best_preset").resolve():
        command += f" --out {studies.shown(a.out)}"
    if a.name:
        command += f" --name {a.name}"
    write(a.out, a.data, results, a.assignments, ref_hv, command, a.reference, a.goal_distance, a.goal_eta,
          name=name, provenance=_provenance(started, load, code), goal_hv=a.goal_hv)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
