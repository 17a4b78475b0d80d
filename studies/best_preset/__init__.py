"""The preset `best` against the goals set for the stronger optimisers (writes docs/best_preset.md and
results/best_preset/).

    nice -n 10 .venv/bin/python -m studies.best_preset                 # seeds 1..10
    nice -n 10 .venv/bin/python -m studies.best_preset --seeds 1,2,3 --set epscma.constraint=complete

For each seed, one run of ``brachiate evolve --preset best`` (in memory), at the paper's budget
(100 × 53: 5196 simulations). Measured on everything the run simulated (its archive):

- the non-dominated front's hypervolume as a fraction of the reference front's
  (results/fronts/torque_max_1.parquet; `brachiate.analysis.indicators.hypervolume`, on the normalised square
  of docs/optimisers.md), its members confirmed at dt/4 first (`brachiate.evolution.confirm.confirm`): a
  member that fails is dropped and the front taken again, until all of it holds ("front (unconfirmed)": the
  members of the final front, and those of the first front that failed);
- the longest confirmed 60-swing brachiator, and the longest confirmed 60-swing one at η >= 2 m/J;
- the goal: on every seed a confirmed 60-swing brachiator of >= 160 m at >= 5 m/J (the efficient gait
  family of the reference front), and a median hypervolume fraction >= 0.9;
- what each run cost: simulations, distinct genomes and RK4 steps (docs/optimisers.md, "A fair budget").

Seeds 100-102 are the tuning seeds of the algorithm settings (docs/optimisers.md); measure on others.

`--set KEY=VALUE` changes the preset as `brachiate evolve --set` does (e.g. to measure a variant). The gibbon
arm (the body `gibbon`, arm 0.92 m), against its own reference front and 99% of its 110.4 m ceiling:

    nice -n 10 .venv/bin/python -m studies.best_preset --set body.arm_length=0.92 \
        --reference results/fronts/gibbon_torque_max_1.parquet --goal-distance 109.3 --goal-eta 0 \
        --out docs/best_preset_gibbon
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np

import brachiate
from brachiate.analysis import indicators
from brachiate.analysis.fronts import load_front, nondominated
from brachiate.evolution import resolve
from brachiate.evolution.confirm import confirm
from brachiate.genome import GENE_NAMES

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = ROOT / "results" / "fronts" / "torque_max_1.parquet"
DATA = ROOT / "results" / "best_preset"
GOAL_D, GOAL_ETA, GOAL_HV = 160.0, 5.0, 0.9


def measure(seed: int, assignments: list[str], ref_hv: float, goal_d: float = GOAL_D,
            goal_eta: float = GOAL_ETA) -> dict:
    config = resolve(preset_name="best", overrides={"seed": seed}, assignments=assignments)
    t0 = time.time()
    run = brachiate.evolve(config)
    wall = time.time() - t0
    ind = run.individuals.to_pydict()
    X = np.column_stack([ind[g] for g in GENE_NAMES])
    cost = {"evaluations": run.evaluations, "distinct": run.generations.column("distinct_evaluations")[-1].as_py(),
            "steps": run.generations.column("steps")[-1].as_py(), "generations": run.generations.num_rows,
            "wall_s": round(wall, 1)}
    return {"seed": seed, **cost, **measure_archive(config, X, ind["distance"], ind["efficiency"], ind["stop_reason"],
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


def write(out: Path, data: Path, results: list[dict], assignments: list[str], ref_hv: float, command: str,
          reference: Path = REFERENCE, goal_d: float = GOAL_D, goal_eta: float = GOAL_ETA) -> None:
    fractions = [r["hypervolume_fraction"] for r in results]
    summary = {
        "command": command,
        "settings": assignments,
        "reference_hypervolume": ref_hv,
        "median_hypervolume_fraction": statistics.median(fractions),
        "seeds_at_goal": sum(r["goal"] for r in results),
        "seeds": len(results),
        "goal_reached": all(r["goal"] for r in results) and statistics.median(fractions) >= GOAL_HV,
        "runs": results,
    }
    data.mkdir(parents=True, exist_ok=True)
    (data / f"{out.name}.json").write_text(json.dumps(summary, indent=1) + "\n")
    lines = [
        "# The preset `best` against the goals",
        "",
        f"`{command}` (studies/best_preset): one `--preset best` run a seed at the paper's budget,",
        "measured on everything it simulated, each front member confirmed at dt/4 first. Goal: on",
        f"every seed a confirmed 60-swing brachiator of >= {goal_d:g} m at >= {goal_eta:g} m/J, and a median",
        f"hypervolume >= {GOAL_HV:.0%} of the reference front's ({ref_hv:.3f}, {_name(reference)}).",
        "",
        f"Settings beyond the preset: {', '.join(assignments) or 'none'}. Median hypervolume fraction "
        f"{summary['median_hypervolume_fraction']:.3f}; seeds with a confirmed 60-swing brachiator of >= {goal_d:g} m "
        f"at >= {goal_eta:g} m/J: {summary['seeds_at_goal']} of {len(results)}. Goal reached: "
        f"{'yes' if summary['goal_reached'] else 'no'}.",
        "",
        f"| seed | HV fraction | longest 60-swing [m] (its η [m/J]) | best η at D >= {goal_d:g} m [m/J] | goal | "
        "front (unconfirmed) | simulations | distinct genomes | RK4 steps [10^6] | wall [s] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in results:
        steps = f"{r['steps'] / 1e6:.1f}" if "steps" in r else "not counted"
        lines.append(f"| {r['seed']} | {r['hypervolume_fraction']:.3f} | {r['longest_60']:.2f} "
                     f"({r['longest_60_eta']:.2f}) | {r['best_eta_at_160']:.2f} | {'yes' if r['goal'] else 'no'} | "
                     f"{r['front']} ({r['front_unconfirmed']}) | {r['evaluations']:,} | {r.get('distinct', '–')} | "
                     f"{steps} | {r['wall_s']:.0f} |")
    lines += ["", "Wall times are on a shared, loaded machine: not timings.", ""]
    out.with_suffix(".md").write_text("\n".join(lines))


def _name(path: Path) -> str:
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default=",".join(str(s) for s in range(1, 11)), help="comma-separated seeds")
    p.add_argument("--set", dest="assignments", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", type=Path, default=ROOT / "docs" / "best_preset", help="OUT.md (and DATA/<its name>.json)")
    p.add_argument("--data", type=Path, default=DATA, help="the folder of the JSON (default results/best_preset)")
    p.add_argument("--reference", type=Path, default=REFERENCE, help="the reference front to measure against")
    p.add_argument("--goal-distance", type=float, default=GOAL_D, help="the goal's 60-swing distance [m]")
    p.add_argument("--goal-eta", type=float, default=GOAL_ETA, help="the goal's efficiency [m/J]")
    p.add_argument("--rescore", action="store_true",
                   help="run nothing: measure OUT.json's runs against the reference front again (a run's own "
                        "hypervolume does not depend on it) and rewrite OUT.md and its JSON")
    p.add_argument("--merge", action="append", default=[], metavar="FILE.json",
                   help="run nothing: merge the runs of these JSON files of this study (seeds run in several "
                        "processes), rescored as --rescore does")
    a = p.parse_args(argv)
    seeds = [int(s) for s in a.seeds.split(",")]
    ref = load_front(a.reference)
    ref_hv = indicators.hypervolume(ref.columns["distance"], ref.columns["efficiency"],
                                    indicators.distance_ceiling(ref.body, ref.settings))
    if a.rescore or a.merge:
        parts = [json.loads(Path(f).read_text()) for f in a.merge] or [json.loads((a.data / f"{a.out.name}.json")
                                                                                  .read_text())]
        results = sorted([{**r, "hypervolume_fraction": r["hypervolume"] / ref_hv,
                           "goal": r["best_eta_at_160"] >= a.goal_eta and r["longest_60"] >= a.goal_distance}
                          for old in parts for r in old["runs"]], key=lambda r: r["seed"])
        commands = " and ".join(old["command"].split(" (rescored")[0] for old in parts)
        command = (commands if len(parts) == 1 else f"{commands}, merged") + \
            f" (rescored against {_name(a.reference)} at >= {a.goal_distance:g} m, >= {a.goal_eta:g} m/J by --rescore)"
        write(a.out, a.data, results, parts[0]["settings"], ref_hv, command, a.reference, a.goal_distance, a.goal_eta)
        return 0
    results = []
    for seed in seeds:
        results.append(measure(seed, a.assignments, ref_hv, a.goal_distance, a.goal_eta))
        print(json.dumps(results[-1]), flush=True)
    command = f"python -m studies.best_preset --seeds {a.seeds}" + "".join(f" --set {s}" for s in a.assignments)
    if a.reference != REFERENCE:
        command += f" --reference {_name(a.reference)} --goal-distance {a.goal_distance:g} --goal-eta {a.goal_eta:g}"
    write(a.out, a.data, results, a.assignments, ref_hv, command, a.reference, a.goal_distance, a.goal_eta)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
