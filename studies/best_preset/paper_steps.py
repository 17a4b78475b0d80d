"""The paper's budget in RK4 steps: one run of the paper preset a seed (5,196 simulations), its steps and
distinct genomes (writes results/best_preset/paper_steps.json; the median is `config.PAPER_STEPS`).

    nice -n 10 .venv/bin/python -m studies.best_preset.paper_steps            # seeds 0..9
    nice -n 10 .venv/bin/python -m studies.best_preset.paper_steps --preset default --set algorithm=nsga2 \
        --out results/best_preset/steps_nsga2.json                              # another arm's steps
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import brachiate
from brachiate.evolution import resolve

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "best_preset" / "paper_steps.json"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default=",".join(map(str, range(10))))
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--set", dest="assignments", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    rows = []
    for seed in (int(s) for s in args.seeds.split(",")):
        t0 = time.time()
        run = brachiate.evolve(resolve(preset_name=args.preset, overrides={"seed": seed}, assignments=args.assignments))
        last = run.generations.to_pylist()[-1]
        rows.append({"seed": seed, "simulations": last["evaluations"], "distinct": last["distinct_evaluations"],
                     "steps": last["steps"], "wall_s": round(time.time() - t0, 1)})
        print(rows[-1], flush=True)
    steps = [r["steps"] for r in rows]
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    doc = {"command": "python -m studies.best_preset.paper_steps " + " ".join(argv or sys.argv[1:]),
           "commit": commit, "preset": args.preset, "settings": args.assignments, "runs": rows,
           "median_steps": int(statistics.median(steps)),
           "min_steps": min(steps), "max_steps": max(steps)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps({k: v for k, v in doc.items() if k != "runs"}))


if __name__ == "__main__":
    main()
