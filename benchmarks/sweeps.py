"""How fast a sweep of paper-sized runs goes, against the compute of one run in this process.

    .venv/bin/python -m benchmarks.sweeps                # 12 runs (100 x 53), --local 2 and in-process
    .venv/bin/python -m benchmarks.sweeps --runs 24

Measures, in one session: one paper-sized run in this process (warm JIT), in
memory and into a run folder; then the same grid of runs as a sweep on a
local Dask cluster of 2 workers and as a sweep in this process
(`brachiate.sweep.run` without a cluster). Reports runs a minute and the
efficiency: (runs × one run's in-process compute) / (wall × cores). Writes
docs/sweeps.json and prints a table for docs/performance.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=12, help="runs in each sweep (seeds 0..N-1)")
    parser.add_argument("--local", type=int, default=2, help="local Dask workers")
    args = parser.parse_args()

    import brachiate
    from brachiate import sweep
    from brachiate.cluster import client
    from brachiate.evolve import preset

    cores = os.cpu_count() or 1
    config = preset("paper")
    brachiate.evolve(config)  # the JIT, warm
    t = time.perf_counter()
    brachiate.evolve(dataclasses.replace(config, seed=1))
    in_memory = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        brachiate.evolve(dataclasses.replace(config, seed=1), out=Path(d) / "one")
        folder = time.perf_counter() - t
        f = Path(d) / "s.toml"
        f.write_text(f'preset = "paper"\n[grid]\nseed = {list(range(args.runs))}\n')
        points = sweep.read_sweep(f)
        t = time.perf_counter()
        sweep.run(points, Path(d) / "dask", cluster=lambda: client(local=args.local))
        dask_s = time.perf_counter() - t
        t = time.perf_counter()
        sweep.run(points, Path(d) / "here")
        here_s = time.perf_counter() - t
    res = {
        "date": time.strftime("%Y-%m-%d"), "cores": cores, "runs": args.runs,
        "one_run_in_memory_s": in_memory, "one_run_into_a_folder_s": folder,
        "dask_local": {"workers": args.local, "wall_s": dask_s, "runs_per_minute": 60 * args.runs / dask_s,
                       "efficiency": args.runs * in_memory / (dask_s * cores)},
        "in_process": {"wall_s": here_s, "runs_per_minute": 60 * args.runs / here_s,
                       "efficiency": args.runs * in_memory / (here_s * cores)},
    }
    (ROOT / "docs" / "sweeps.json").write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))
    print(f"| sweep of {args.runs} paper-sized runs | wall | runs a minute | efficiency |\n|---|---|---|---|")
    for name in ("dask_local", "in_process"):
        r = res[name]
        print(f"| {name} | {r['wall_s']:.1f} s | {r['runs_per_minute']:.1f} | {r['efficiency']:.0%} |")


if __name__ == "__main__":
    main()
