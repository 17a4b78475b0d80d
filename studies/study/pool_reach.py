"""How far beats_chance's random pool reaches, and at what cost (docs/study.md, "The random pool of
beats_chance"): the pool of the paper's preset (±1 N·m) built as `brachiate study` builds it, each level of its
subset simulation (threshold, seeds, lineages, acceptance, simulations), the distance bands that hold the
k = 20 matches of beats_chance within ±2.5 m, and whether the evolved brachiators that the pool does not
reach lie inside the support of the first-population distribution at all; into results/study/pool/ and
docs/study.md.

    .venv/bin/python -m studies.study.pool_reach --sweep runs/study/optimisers --sweep runs/study/best \\
        --sweep runs/study/orbitcma
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pyarrow as pa

from brachiate import runs
from brachiate.docsection import write_section
from studies import git_commit, shown

ROOT = Path(__file__).resolve().parents[2]
SECTION = "pool-reach"
#: The distance bands reported (m): where plain draws thin out, up to the evolved range.
BANDS = tuple(range(80, 171, 10))
#: Evolved brachiators at least this long are checked against the generator's support.
LONG = 140.0


def largest_step(genomes: np.ndarray, torque_max: float) -> np.ndarray:
    """Each genome's largest change of a torque curve from one knot to the next, in units of the torque bound."""
    from brachiate.genome import KNOTS

    g = np.atleast_2d(genomes)
    curves = [g[:, 3:3 + KNOTS], g[:, 3 + KNOTS:3 + 2 * KNOTS]]
    return np.max([np.abs(np.diff(c, axis=1)).max(axis=1) for c in curves], axis=0) / torque_max


def step_bound(bounds) -> float:
    """The largest knot-to-knot step (in torque bounds) the first-population generator can make: its initial
    slope plus every turbulence in one direction (clipping and reflection only shorten a step)."""
    from brachiate.genome import KNOTS

    return bounds.walk_slope + (KNOTS - 1) * bounds.walk_turbulence


def coverage(distance: np.ndarray, *, k: int, band: float) -> tuple[np.ndarray, np.ndarray]:
    """On a 0.5 m grid, whether k pool states lie within ±band of each distance."""
    d = np.sort(distance)
    grid = np.arange(20.0, 170.01, 0.5)
    held = np.searchsorted(d, grid + band, side="right") - np.searchsorted(d, grid - band)
    return grid, held >= k


def evolved_long(folder: Path, bound: float) -> dict:
    """The sweep's last-generation distinct 60-swing brachiators: the longest, and those at LONG m or beyond
    with their share outside the generator's support (a knot-to-knot step over `bound`)."""
    from brachiate.analysis.claims import Context
    from brachiate.analysis.data import load_run
    from brachiate.analysis.study import read_sweep_runs
    from brachiate.genome import GENE_NAMES

    d, steps = [], []
    for name in read_sweep_runs(folder).finished:
        run = load_run(folder / name)
        rows = Context(run).distinct_complete()
        X = np.column_stack([run.individuals[g][rows] for g in GENE_NAMES])
        d.append(run.individuals["distance"][rows])
        steps.append(largest_step(X, run.config.genome.torque_max) if len(rows) else np.zeros(0))
    d, steps = np.concatenate(d), np.concatenate(steps)
    far = d >= LONG
    return {"sweep": folder.name, "brachiators": int(d.size), "longest": float(d.max()) if d.size else float("nan"),
            "at_least_140m": int(far.sum()),
            "outside_support": int((steps[far] > bound).sum()),
            "median_step": float(np.median(steps[far])) if far.any() else float("nan")}


def main() -> None:
    from brachiate.analysis.claims import BAND, MATCHES
    from brachiate.analysis.study import (
        POOL_SIMULATIONS,
        genomes_from_uniforms,
        matched_reach,
        null_pool,
        uniform_width,
    )
    from brachiate.evolution.config import preset

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pool", type=int, default=20_000, help="plain draws (as `brachiate study`)")
    parser.add_argument("--cover", type=float, default=170.0, help="extend the pool toward this distance (m)")
    parser.add_argument("--simulations", type=int, default=POOL_SIMULATIONS, help="the pool's cost cap")
    parser.add_argument("--sweep", type=Path, action="append", default=[], help="an evolved sweep (repeatable)")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "study" / "pool")
    parser.add_argument("--no-doc", action="store_true")
    args = parser.parse_args()
    t0, c0 = time.perf_counter(), time.process_time()
    config = preset("paper")
    trace: list = []
    pool = null_pool(config, samples=args.pool, cover=args.cover, max_simulations=args.simulations, trace=trace)
    cpu = time.process_time() - c0
    levels = [dict(lv.__dict__) for lv in trace]
    grid, ok = coverage(pool["distance"], k=MATCHES, band=BAND)
    reach = matched_reach(pool["distance"])
    bands = []
    for lo, hi in zip(BANDS[:-1], BANDS[1:], strict=True):
        m = (pool["distance"] >= lo) & (pool["distance"] < hi)
        g = (grid >= lo) & (grid < hi)
        bands.append({"band": f"{lo}-{hi} m", "states": int(m.sum()),
                      "distinct": int(np.unique(pool["distance"][m]).size),
                      "lineages": int(np.unique(pool["lineage"][m]).size),
                      "matched_share": float(ok[g].mean())})
    bound = step_bound(config.genome)
    u = np.random.default_rng(20_001).random((args.pool, uniform_width(config.genome)))
    plain_steps = largest_step(genomes_from_uniforms(u, config.genome), config.genome.torque_max)
    support = [evolved_long(s, bound) for s in args.sweep]
    wall = time.perf_counter() - t0
    runs.make_dirs(args.out)
    runs.write_parquet(args.out / "levels.parquet", pa.Table.from_pylist(levels))
    runs.write_parquet(args.out / "bands.parquet", pa.Table.from_pylist(bands))
    if support:
        runs.write_parquet(args.out / "support.parquet", pa.Table.from_pylist(support))
    command = ("python -m studies.study.pool_reach " + " ".join(
        [f"--pool {args.pool}", f"--cover {args.cover:g}", f"--simulations {args.simulations}"]
        + [f"--sweep {shown(s)}" for s in args.sweep]))
    spent = trace[-1].simulations if trace else args.pool
    (args.out / "provenance.json").write_text(json.dumps({
        "command": command, "commit": git_commit(),
        "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "wall_s": round(wall, 1),
        "pool_cpu_s": round(cpu, 1), "simulations": int(spent), "states": int(pool["distance"].size),
        "longest": float(pool["distance"].max()), "reach": reach}, indent=1) + "\n")
    text = ["", f"Written by `{command}` on {time.strftime('%Y-%m-%d %H:%M')} UTC ({wall:.0f} s of wall time, the "
            f"pool {cpu:.0f} s of CPU, on the shared 2-core machine); results/study/pool/. The pool: "
            f"{args.pool} plain draws and {len(trace)} levels, {spent} simulations in all, "
            f"{pool['distance'].size} states (repeats of a chain included), the longest "
            f"{pool['distance'].max():.1f} m. "
            f"Every distance from 30 m up to {reach:.1f} m has its {MATCHES} matches within ±{BAND} m.", "",
            "| level | threshold (m) | seeds | lineages | steps | pCN step | acceptance | simulations | longest (m) |",
            "|---|---|---|---|---|---|---|---|---|"]
    text += [f"| {lv.level} | {lv.threshold:.1f} | {lv.seeds} | {lv.lineages} | {lv.steps} | {lv.step:.3f} | "
             f"{lv.acceptance:.3f} | {lv.simulations} | {lv.longest:.1f} |" for lv in trace]
    text += ["", "| band | states | distinct | lineages | distances with 20 matches |", "|---|---|---|---|---|"]
    text += [f"| {b['band']} | {b['states']} | {b['distinct']} | {b['lineages']} | {b['matched_share']:.0%} |"
             for b in bands]
    text += ["", f"The generator's largest knot-to-knot torque step is {bound:.1f} torque bounds by construction "
             f"(`walk_slope` + {10} `walk_turbulence`); over {args.pool} first-population draws the largest is "
             f"{plain_steps.max():.2f} (99.9th percentile {np.quantile(plain_steps, 0.999):.2f})."]
    if support:
        text += ["", f"| sweep | distinct 60-swing brachiators | longest (m) | at ≥ {LONG:g} m | of them outside the "
                 f"generator's support (a step over {bound:.1f}) | their median largest step |",
                 "|---|---|---|---|---|---|"]
        text += [f"| {s['sweep']} | {s['brachiators']} | {s['longest']:.1f} | {s['at_least_140m']} | "
                 f"{s['outside_support']} | {s['median_step']:.2f} |" for s in support]
    text.append("")
    if not args.no_doc:
        write_section(ROOT / "docs" / "study.md", SECTION, "\n".join(text), missing="error")
    print("\n".join(text))


if __name__ == "__main__":
    main()
