"""Whether `--from-runs` measures what an in-memory run measures: one seed of `--preset best` run here, in
memory, against the finished run of that seed in a sweep's folder, table by table and measure by measure
(writes results/best_preset/from_runs_check.json).

    nice -n 10 .venv/bin/python -m studies.best_preset.from_runs_check --from-runs runs/study/orbitcma --seed 30
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import brachiate
from brachiate.analysis import indicators
from brachiate.analysis.fronts import load_front
from brachiate.evolution import resolve
from studies import best_preset as bp

OUT = bp.DATA / "from_runs_check.json"


def main(argv: list[str] | None = None) -> int:
    started, load, code = time.time(), os.getloadavg(), bp.commit()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from-runs", type=Path, required=True, metavar="DIR")
    ap.add_argument("--seed", type=int, default=30)
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    ref = load_front(bp.REFERENCE)
    ref_hv = indicators.hypervolume(ref.columns["distance"], ref.columns["efficiency"],
                                    indicators.distance_ceiling(ref.body, ref.settings))
    config = resolve(preset_name="best", overrides={"seed": a.seed})
    t0 = time.time()
    run = brachiate.evolve(config)
    run_wall = time.time() - t0
    folder, individuals, generations = bp.read_run(a.from_runs, config)
    here = bp.measure_tables(config, run.individuals, run.generations, ref_hv)
    there = bp.measure_tables(config, individuals, generations, ref_hv)
    columns = {}  # generations.parquet column by column: its type, and its values
    for name in run.generations.schema.names:
        mine, theirs = run.generations.column(name), generations.column(name)
        columns[name] = {"same_type": mine.type == theirs.type,
                         "same_values": mine.to_pylist() == theirs.to_pylist()} | (
            {} if mine.type == theirs.type else {"types": [str(mine.type), str(theirs.type)]})
    doc = {
        "command": f"python -m studies.best_preset.from_runs_check --from-runs {bp._runs_name(a.from_runs)} "
                   f"--seed {a.seed}",
        **bp._provenance(started, load, code),
        "run": f"{bp._runs_name(a.from_runs)}/{folder.name}",
        "in_memory_run_wall_s": round(run_wall, 1),
        "individuals_equal": run.individuals.equals(individuals),
        "generations_equal": run.generations.equals(generations),
        "generations_columns_differing": {k: v for k, v in columns.items()
                                          if not (v["same_type"] and v["same_values"])},
        "measures_equal": here == there,
        "in_memory": here,
        "from_runs": there,
    }
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps({k: v for k, v in doc.items() if k not in ("in_memory", "from_runs")}, indent=1))
    return 0 if doc["measures_equal"] and doc["individuals_equal"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
