"""How fast a sweep of paper-sized runs goes, against the compute of the same runs in this process.

    .venv/bin/python -m benchmarks.sweeps                # 12 runs (100 x 53), --local 2 and in-process
    .venv/bin/python -m benchmarks.sweeps --runs 24

Measures, in one session:

- the compute of each run of the grid (seeds 0..N-1 of the paper preset), in
  memory in this process on one thread (warm JIT), as CPU time: what the
  runs cost with no sweep around them. Runs differ by an order of magnitude:
  a run whose population collapses simulates few 60-swing brachiators;
- one run into a run folder against the same run in memory (the folder's
  cost: Parquet, fsync, the commit record);
- the grid as a sweep on a local Dask cluster of `--local` workers, and as a
  sweep in this process (`brachiate.sweep.run` without a cluster, all threads).

Reports runs a minute and the efficiency: (the runs' summed one-thread
compute) / (wall × cores), 100% being a sweep with no overhead and perfect
balance. Writes results/performance/sweeps.json and prints a table for docs/performance.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path

from brachiate.docsection import write_section

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "performance"  # the numbers; the tables go in docs/performance.md


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=12, help="runs in each sweep (seeds 0..N-1)")
    parser.add_argument("--local", type=int, default=2, help="local Dask workers")
    args = parser.parse_args()

    import numba

    from brachiate import sweep
    from brachiate.cluster import client
    from brachiate.evolution import preset
    from brachiate.evolution.run import evolve as run_evolve

    cores = os.cpu_count() or 1
    config = preset("paper")
    run_evolve(config)  # the JIT, warm
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    compute = []
    for seed in range(args.runs):
        t = time.process_time()
        run_evolve(dataclasses.replace(config, seed=seed))
        compute.append(time.process_time() - t)
        print(f"seed {seed}: {compute[-1]:.2f} s of compute", flush=True)
    in_memory = compute[0]
    with tempfile.TemporaryDirectory() as d:
        t = time.process_time()
        run_evolve(config, out=Path(d) / "one")
        folder = time.process_time() - t
        numba.set_num_threads(threads)
        f = Path(d) / "s.toml"
        f.write_text(f'preset = "paper"\n[grid]\nseed = {list(range(args.runs))}\n')
        points = sweep.read_sweep(f)
        t = time.perf_counter()
        sweep.run(points, Path(d) / "dask", cluster=lambda: client(local=args.local))
        dask_s = time.perf_counter() - t
        t = time.perf_counter()
        sweep.run(points, Path(d) / "here")
        here_s = time.perf_counter() - t
    total = sum(compute)
    res = {
        "date": time.strftime("%Y-%m-%d"), "cores": cores, "runs": args.runs,
        "load_average_1min_at_end": os.getloadavg()[0],
        "compute_s": {"per_run": compute, "mean": total / args.runs, "min": min(compute), "max": max(compute)},
        "seed0_in_memory_cpu_s": in_memory, "seed0_into_a_folder_cpu_s": folder,
        "dask_local": {"workers": args.local, "wall_s": dask_s, "runs_per_minute": 60 * args.runs / dask_s,
                       "efficiency": total / (dask_s * cores)},
        "in_process": {"wall_s": here_s, "runs_per_minute": 60 * args.runs / here_s,
                       "efficiency": total / (here_s * cores)},
        "ideal_wall_s_for_600_runs": 600 * total / args.runs / cores,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "sweeps.json").write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps(res, indent=1))
    lines = [
        "## Sweeps of paper-sized runs",
        "",
        f"`python -m benchmarks.sweeps --runs {args.runs} --local {args.local}` on {res['date']} ({cores} cores; "
        f"load average {res['load_average_1min_at_end']:.1f} at the end): seeds 0–{args.runs - 1} of the paper "
        "preset (100 × 53). Their compute, one thread, in memory in this process: "
        f"mean {total / args.runs:.2f} s a run, {min(compute):.2f} to {max(compute):.2f} s; "
        f"600 such runs need {res['ideal_wall_s_for_600_runs'] / 60:.1f} min on {cores} cores with no overhead. "
        f"Seed 0 into a run folder: {folder:.2f} s of CPU against {in_memory:.2f} s in memory.",
        "",
        f"| sweep of {args.runs} runs | wall | runs a minute | efficiency |",
        "|---|---|---|---|",
    ]
    for name, label in (("dask_local", f"`--local {args.local}` (Dask)"), ("in_process", "in this process")):
        r = res[name]
        lines.append(f"| {label} | {r['wall_s']:.1f} s | {r['runs_per_minute']:.1f} | {r['efficiency']:.0%} |")
    lines += ["", "Efficiency: the runs' summed one-thread compute / (wall × cores)."]
    print("\n".join(lines).rstrip())
    write_section(ROOT / "docs" / "performance.md", "benchmarks.sweeps", "\n".join(lines).rstrip())


if __name__ == "__main__":
    main()
