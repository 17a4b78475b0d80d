"""The start from the orbit: `return_map.project_starts` (batched, in the CPU lanes) against Newton one genome
at a time by `return_map.fixed_point` (the scalar path), on the same genomes (writes
results/projection/benchmark.json).

    nice -n 10 .venv/bin/python -m benchmarks.projection [--genomes 200] [--scalar 20]

Not a test: nothing here asserts a time. Both find the same fixed points (to 1e-9) where both converge;
the ratio is what carries over between machines.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

from brachiate.genome import GenomeBounds, random_population
from brachiate.return_map import fixed_point, project_starts, swing_map

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "projection" / "benchmark.json"


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--genomes", type=int, default=200)
    ap.add_argument("--scalar", type=int, default=20, help="of them, projected one at a time too")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    X = random_population(np.random.default_rng(args.seed), args.genomes, GenomeBounds())
    swing_map(X[:2, :3], X[:2, 3:])  # compiled, or loaded from the cache, before timing
    t0, c0 = time.perf_counter(), time.process_time()
    pr = project_starts(X)
    batched_wall, batched_cpu = time.perf_counter() - t0, time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    agree, both = 0, 0
    for i in range(args.scalar):
        fp = fixed_point(X[i, 3:], X[i, :3])
        if fp.converged and pr.moved[i]:
            both += 1
            agree += bool(np.allclose(fp.state, pr.genomes[i, :3], atol=1e-9))
    scalar_wall, scalar_cpu = time.perf_counter() - t0, time.process_time() - c0
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    doc = {
        "command": "python -m benchmarks.projection " + " ".join(argv or []), "commit": commit,
        "threads": os.cpu_count(), "genomes": args.genomes, "scalar_genomes": args.scalar,
        "batched_wall_s_per_genome": batched_wall / args.genomes,
        "batched_cpu_s_per_genome": batched_cpu / args.genomes,
        "scalar_wall_s_per_genome": scalar_wall / args.scalar, "scalar_cpu_s_per_genome": scalar_cpu / args.scalar,
        "cpu_ratio": (scalar_cpu / args.scalar) / (batched_cpu / args.genomes),
        "moved": int(pr.moved.sum()), "swings_per_genome": float(pr.swings.mean()),
        "steps_per_genome": float(pr.steps.mean()), "both_converged": both, "same_fixed_point": agree,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(doc, indent=1) + "\n")
    print(json.dumps(doc, indent=1))
    return doc


if __name__ == "__main__":
    main()
