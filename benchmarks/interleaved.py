"""Is the code as fast as a baseline commit? Both timed in turn, in one session (results/performance/interleaved.json).

    .venv/bin/python -m benchmarks.interleaved                   # against be4e0ba, 5 rounds
    .venv/bin/python -m benchmarks.interleaved --baseline REV --rounds 9

The baseline's source tree is taken with `git archive` into a temporary
folder and run with this venv's packages (PYTHONPATH), so the two differ
only in the package's code. Each round starts one fresh process for the
baseline and one for the working tree, in alternating order, and each
process warms its JIT before it times:

- `lanes`: a fixed population of 400 random genomes of the first-generation
  distribution (seed 7), simulated on one thread in SIMD lanes;
- `scalar`: one 60-swing brachiator (examples/reference.json), `simulate`;
- `paper`: the paper's experiment in memory (preset paper, seed 0), on all
  threads.

Every measure is the best of 3 inside a process; the report gives, per
measure, the median over the rounds of each side, their ratio (working tree
/ baseline: below 1 is faster) and the rounds' spread (max/min of each
side), which is the noise a ratio must be read against. Interleaving is what
makes the ratio fair on a shared machine: a burst of load hits both sides
alike. Also checks that both sides give the same distances, so the two trees
time the same work.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from brachiate.docsection import write_section

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "performance"  # the numbers; the tables go in docs/performance.md
DEFAULT_BASELINE = "be4e0ba"  # before the kernels were restructured (jitcache, lanes, named state)

CHILD = r"""
import json, sys, time
import numba
import numpy as np
import brachiate
try:  # the subpackage's name since the modules were renamed; a baseline before that calls it evolve
    from brachiate.evolution import preset
    from brachiate.evolution.run import evolve as run_evolve
except ImportError:
    from brachiate.evolve import preset
    from brachiate.evolve.run import evolve as run_evolve
from brachiate.genome import GenomeBounds, random_population

genome = json.loads(open(sys.argv[1]).read())["genome"]
pop = random_population(np.random.default_rng(7), 400, GenomeBounds())

def best(fn):
    out, times = None, []
    for _ in range(3):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out

threads = numba.get_num_threads()
numba.set_num_threads(1)
brachiate.evaluate(pop[:8]); brachiate.simulate(genome)  # the JIT, warm
lanes_s, m = best(lambda: brachiate.evaluate(pop))
scalar_s, r = best(lambda: brachiate.simulate(genome))
numba.set_num_threads(threads)
run_evolve(preset("paper"))
paper_s, run = best(lambda: run_evolve(preset("paper")))
print(json.dumps({"lanes": lanes_s, "scalar": scalar_s, "paper": paper_s,
                  "check": [float(np.sum(m["distance"])), float(r.distance)]}))
"""


def _tree(rev: str, into: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def _time(src: Path, script: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src), "BRACHIATE_JIT_HELPER": "0"}
    out = subprocess.run([sys.executable, str(script), str(ROOT / "examples" / "reference.json")], env=env,
                         cwd=src.parent, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"benchmarks.interleaved: the run of {src} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--baseline", default=DEFAULT_BASELINE, help="the commit to compare with")
    parser.add_argument("--rounds", type=int, default=5, help="processes of each side, alternating")
    args = parser.parse_args()
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.baseline], check=True,
                         capture_output=True, text=True).stdout.strip()
    here = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], check=True,
                          capture_output=True, text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "base").mkdir()
        base = _tree(rev, Path(d) / "base") / "src"
        script = Path(d) / "child.py"
        script.write_text(CHILD)
        sides = {"baseline": base, "working tree": ROOT / "src"}
        times: dict[str, list[dict]] = {k: [] for k in sides}
        load = []
        for i in range(args.rounds):
            order = list(sides) if i % 2 == 0 else list(sides)[::-1]
            for side in order:
                times[side].append(_time(sides[side], script))
                print(f"round {i + 1}/{args.rounds} {side}: {times[side][-1]}", file=sys.stderr, flush=True)
            load.append(os.getloadavg()[0])
    checks = {json.dumps(t["check"]) for side in times for t in times[side]}
    res = {
        "date": time.strftime("%Y-%m-%d %H:%M"), "machine": f"{platform.machine()}, {os.cpu_count()} cores",
        "baseline": rev, "working_tree": here + ("+" if _dirty() else ""), "rounds": args.rounds,
        "load_average_1min": load, "same_results": len(checks) == 1, "measures": {},
    }
    for m in ("lanes", "scalar", "paper"):
        med = {s: statistics.median(t[m] for t in times[s]) for s in sides}
        spread = {s: max(t[m] for t in times[s]) / min(t[m] for t in times[s]) for s in sides}
        res["measures"][m] = {"baseline_s": med["baseline"], "working_tree_s": med["working tree"],
                              "ratio": med["working tree"] / med["baseline"],
                              "spread_baseline": spread["baseline"], "spread_working_tree": spread["working tree"]}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "interleaved.json").write_text(json.dumps(res, indent=1) + "\n")
    lines = [
        "## Against a baseline commit, interleaved",
        "",
        f"`python -m benchmarks.interleaved --baseline {rev} --rounds {args.rounds}` on {res['date']} "
        f"({res['machine']}; load average {min(load):.1f}–{max(load):.1f}): {args.rounds} fresh processes "
        "of each tree, alternating, best of 3 inside each, medians over the rounds; ratio below 1 is faster. "
        f"Both trees gave the same distances: {'yes' if res['same_results'] else 'NO'}.",
        "",
        f"| measure | baseline {rev} | working tree {res['working_tree']} | ratio | spread (max/min) |",
        "|---|---|---|---|---|",
    ]
    what = {"lanes": "400 random genomes, SIMD lanes, 1 thread", "scalar": "one 60-swing brachiator",
            "paper": "the paper's experiment in memory"}
    for m, r in res["measures"].items():
        lines.append(f"| {what[m]} | {r['baseline_s']:.3f} s | {r['working_tree_s']:.3f} s | {r['ratio']:.3f} "
                     f"| {r['spread_baseline']:.2f} / {r['spread_working_tree']:.2f} |")
    print("\n".join(lines).rstrip())
    write_section(ROOT / "docs" / "performance.md", "benchmarks.interleaved", "\n".join(lines).rstrip())
    if not res["same_results"]:
        print("WARNING: the two trees gave different distances; the times are not of the same work", file=sys.stderr)


def _dirty() -> bool:
    return bool(subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "src"], capture_output=True,
                               text=True).stdout.strip())


if __name__ == "__main__":
    main()
