"""Whether `--from-sweep` measures what an in-memory run measures: one seed of an arm run here, in memory
(through the harness's recording evaluator, as `studies.optimisers.one_run`), against the finished run of that
seed in a sweep's folder (writes results/optimisers/from_sweep_check.json, one entry an arm).

    nice -n 10 .venv/bin/python -m studies.optimisers.from_sweep_check --from-sweep nsga2=runs/study/optimisers \\
        --from-sweep epscma=runs/study/optimisers --from-sweep best=runs/study/orbitcma --seed 30

Three measures of the same run, compared: ``archive`` (everything the in-memory run simulated: what
studies.optimisers measures of its own runs), ``survivors_here`` (the distinct genomes of the in-memory run's
individuals table) and ``survivors_sweep`` (the same of the sweep's run, read back: what `--from-sweep`
measures). The tables themselves are compared first: the in-memory run's individuals and generations against
the folder's, column by column where they differ (runs of a sweep made before the run loop counted its work
lack its ``steps`` and ``distinct_evaluations``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from studies.optimisers import FRONT, RESULTS, measure_archive, run_config
from studies.optimisers import sweep as sw

OUT = RESULTS / "from_sweep_check.json"
#: The measures compared (what the tables of docs/optimisers.md show).
COMPARED = ("hv_fraction", "igd_plus", "epsilon", "longest_complete", "best_efficiency_100", "front_size",
            "rejected_at_dt4")


def check(arm: str, folder: Path, seed: int, front: Path) -> dict:
    import brachiate
    from brachiate.analysis.archive import Recorder

    runs_, _ = sw.arm_runs(arm, folder)
    run = next((r for r, c in runs_ if c.seed == seed), None)
    if run is None:
        raise ValueError(f"{folder}: no finished run of arm {arm} at seed {seed}")
    config = run_config(arm, seed, 100, 53)
    rec = Recorder()
    t0 = time.time()
    mine = brachiate.evolve(config, evaluator=rec)
    run_wall = time.time() - t0
    X, m = rec.archive()
    steps = int(mine.generations.column("steps")[-1].as_py())
    archive = measure_archive(config, X, m, str(front), arm=arm, budget="paper", evaluations=mine.evaluations,
                              recorded=int(sum(len(x) for x in rec.X)), distinct=len(X), steps=steps)
    Xs, ms = sw.archive_of(mine.individuals)
    here = measure_archive(config, Xs, ms, str(front), arm=arm, budget="paper", evaluations=mine.evaluations,
                           recorded=mine.evaluations, distinct=len(X), steps=steps)
    there = sw.measure_run(arm, str(run), str(front))
    individuals, generations, _ = sw.read_tables(run)
    common = [c for c in mine.individuals.schema.names if c in individuals.schema.names]
    differing = {}
    for name in mine.generations.schema.names:
        if name not in generations.schema.names:
            differing[name] = "not in the sweep's table"
        elif mine.generations.column(name).to_pylist() != generations.column(name).to_pylist():
            differing[name] = "other values"
    return {
        "arm": arm, "seed": seed, "run": sw.shown(run), "in_memory_run_wall_s": round(run_wall, 1),
        "individuals_equal": mine.individuals.equals(individuals),
        "individuals_equal_on_common_columns": mine.individuals.select(common).equals(individuals.select(common)),
        "individuals_columns_missing_in_sweep": [c for c in mine.individuals.schema.names
                                                 if c not in individuals.schema.names],
        "generations_columns_differing": differing,
        "archive_distinct": len(X), "survivors_distinct": len(Xs),
        "survivors_are_the_archive": len(Xs) == len(X),
        "survivors_here_equal_sweep": all(here[k] == there[k] for k in COMPARED),
        "archive_equal_survivors": all(archive[k] == here[k] for k in COMPARED),
        "steps": steps, "evaluations": mine.evaluations,
        "measures": {k: {"archive": archive[k], "survivors_here": here[k], "survivors_sweep": there[k]}
                     for k in COMPARED},
    }


def main(argv: list[str] | None = None) -> int:
    from studies.best_preset import _provenance, commit

    started, load, code = time.time(), os.getloadavg(), commit()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from-sweep", action="append", required=True, metavar="ARM=DIR")
    ap.add_argument("--seed", type=int, default=30)
    ap.add_argument("--front", type=Path, default=FRONT)
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    entries = []
    for spec in a.from_sweep:
        arm, _, folder = spec.partition("=")
        try:
            entries.append(check(arm, Path(folder), a.seed, a.front))
        except ValueError as e:
            ap.exit(2, f"python -m studies.optimisers.from_sweep_check: error: {e}\n")
        print(json.dumps({k: v for k, v in entries[-1].items() if k != "measures"}), flush=True)
    from brachiate.runs import json_safe

    doc = {"command": "python -m studies.optimisers.from_sweep_check "
                      + " ".join(f"--from-sweep {s.partition('=')[0]}={sw.shown(Path(s.partition('=')[2]))}"
                                 for s in a.from_sweep) + f" --seed {a.seed}",
           **_provenance(started, load, code), "checks": entries}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(json_safe(doc), indent=1) + "\n")
    return 0 if all(e["survivors_here_equal_sweep"] for e in entries) else 1


if __name__ == "__main__":
    raise SystemExit(main())
