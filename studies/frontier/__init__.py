"""The periodicity–efficiency frontier: the highest efficiency reachable at each periodicity cap.

    .venv/bin/python -m studies.frontier                          # the frontier (resumable), its figure
    .venv/bin/python -m studies.frontier --measures steady --budget 600
    .venv/bin/python -m studies.frontier --figure                 # the figure again from frontier.parquet
    .venv/bin/python -m studies.frontier --assemble               # frontier.parquet again from the parts
    .venv/bin/python -m studies.frontier --interventions          # results/frontier/interventions.json

For each distance band D >= b × C (C = 2 L × 60, the ceiling) and each cap P <= c of a periodicity
measure (`paper`: the paper's, from the genome's start; `steady`: its last 20 steps), the most
efficient brachiator found, by two searches, each for every seed:

- ``eps``: the capped ε-constraint objective (`brachiate.evolution.algorithms.epscma.eps_constraint_fitness`
  with ``periodicity_cap``), one CMA-ES run a (band, finite cap) point, caps from the loosest to the tightest:
  half its budget at a large step (SIGMA_WIDE) from the pool's best for the point, half at a small one
  (SIGMA0) from the best after that;
- ``map-elites``: MAP-Elites (`brachiate.evolution.illumination`) over (log10 P, D / C).

Both start from the same pool: every member of the reference front (results/fronts/<name>.parquet, found
by the searches of studies/fronts) and RANDOM_START random genomes drawn from the seed. η_max of a point
is the most efficient genome the part simulated that meets the point's band and cap and holds at dt/4
(`brachiate.evolution.confirm.confirm`), so that within a part η_max can only fall as the cap tightens.

Each (search, measure, seed) is a part, runs/frontier/<part>.json, written when done; a run of the command
reads the parts already there and computes only the rest (resumable). Writes results/frontier/
frontier.parquet (a row a (search, measure, seed, band, cap)), results/frontier/frontier.json (the
command, commit, wall time of every part) and docs/images/frontier.png. Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "frontier"
WORK = ROOT / "runs" / "frontier"
IMAGE = ROOT / "docs" / "images" / "frontier.png"

BANDS = (0.6, 0.9, 0.97)
CAPS = (math.inf, 300.0, 100.0, 30.0, 10.0, 3.0)
SEEDS = (1, 2, 3)
BUDGET = 1000  # simulations a (band, cap) point of the ε-constraint search
ME_BUDGET = 8000  # simulations a MAP-Elites run
RANDOM_START = 500
SIGMA_WIDE = 0.2
GRID = {"log_periodicity": (0.0, 4.0), "distance": (0.5, 1.0), "cells": (16, 50)}


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class BadInput(ValueError):
    pass


def parse_floats(text: str, what: str, check) -> tuple[float, ...]:
    out = []
    for t in text.split(","):
        try:
            v = float(t)
        except ValueError:
            raise BadInput(f"{what} {t!r} is not a number") from None
        check(v)
        out.append(v)
    return tuple(out)


def _check_band(v: float) -> None:
    if not 0.0 < v <= 1.0:
        raise BadInput(f"band {v!r} is out of range: a fraction of the distance ceiling in (0, 1]")


def _check_cap(v: float) -> None:
    from brachiate.evolution.algorithms.epscma import check_periodicity_cap

    try:
        check_periodicity_cap(v)
    except ValueError as e:
        raise BadInput(str(e)) from None


def _start(front, seed: int, measure: str):
    import brachiate
    from brachiate.genome import random_population

    from .search import periodicity_of

    R = random_population(np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(99,))), RANDOM_START,
                          front.bounds)
    mr = brachiate.evaluate(R, body=front.body, settings=front.settings)
    X = np.vstack([front.X, R])
    m = {k: np.concatenate([np.asarray(front.measures[k]), np.asarray(mr[k])]) for k in front.measures}
    return X, m, periodicity_of(X, m, measure, front.body, front.settings)


def _row(best) -> dict:
    from brachiate.genome import GENE_NAMES

    if best is None:
        return {"found": False, **{g: float("nan") for g in GENE_NAMES}}
    m = best["measures"]
    return {"found": True, **{g: float(x) for g, x in zip(GENE_NAMES, best["genome"], strict=True)},
            "distance": float(m["distance"]), "efficiency": float(m["efficiency"]),
            "periodicity": float(m["periodicity"]), "periodicity_measure": best["capped"],
            "swings": int(m["swings"]), "stop_reason": str(m["stop_reason"]),
            "confirm_distance": float(best["confirm"]["confirm_distance"]),
            "confirmed": bool(best["confirm"]["confirmed"])}


def run_part(method: str, measure: str, seed: int, args, front, ceiling: float) -> dict:
    from brachiate.evolution.illumination import Grid
    from brachiate.runs import json_safe

    from .search import SIGMA0, best_points, eps_part, me_part

    name = f"{method}_{measure}_s{seed}"
    path = args.work / f"{args.front}_{name}.json"
    spec = {"method": method, "measure": measure, "seed": seed, "bands": list(args.bands),
            "caps": [str(c) for c in args.caps], "budget": args.budget if method == "eps" else args.me_budget,
            "front": args.front, "random_start": RANDOM_START}
    if path.exists():
        doc = json.loads(path.read_text())
        if doc.get("spec") == spec:
            log(f"  {name}: read from {path}")
            return doc
    log(f"  {name}: searching")
    t = time.perf_counter()
    start = _start(front, seed, measure)
    kw = {"body": front.body, "settings": front.settings, "bounds": front.bounds, "ceiling": ceiling, "log": log}
    if method == "eps":
        half = args.budget // 2
        pool = eps_part(start, measure=measure, bands=args.bands, caps=args.caps, seed=seed, budget=half,
                        sigma=SIGMA_WIDE, **kw)
        X, m, p = pool.arrays()
        pool = eps_part((X, m, p), measure=measure, bands=args.bands, caps=args.caps, seed=seed + 10_000,
                        budget=args.budget - half, sigma=SIGMA0, **kw)
    else:
        pool = me_part(start, measure=measure, seed=seed, budget=args.me_budget, grid=Grid(**GRID), **kw)
    simulated = sum(len(x) for x in pool.X) - len(start[0])
    best = best_points(pool, bands=args.bands, caps=args.caps, body=front.body, settings=front.settings,
                       ceiling=ceiling)
    rows = [{"method": method, "measure": measure, "seed": seed, "band": b, "band_distance": b * ceiling,
             "periodicity_cap": c, **_row(best[(b, c)])} for b in args.bands for c in args.caps]
    doc = {"spec": spec, "simulated": simulated, "wall_s": time.perf_counter() - t, "rows": json_safe(rows)}
    args.work.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc))
    tmp.replace(path)
    log(f"  {name}: {simulated} simulated in {doc['wall_s']:.0f} s")
    return doc


def _unsafe(v):
    return float(v) if v in ("inf", "-inf", "nan") else v


def stored_parts(args) -> list[dict]:
    """Every part in the work folder made for this front, bands and caps (of any measure, search, seed)."""
    docs = []
    for p in sorted(args.work.glob(f"{args.front}_*.json")):
        d = json.loads(p.read_text())
        s = d.get("spec", {})
        if s.get("front") == args.front and s.get("bands") == list(args.bands) and \
                s.get("caps") == [str(c) for c in args.caps]:
            docs.append(d)
    return docs


def write_frontier(docs: list[dict], args, wall: float) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from brachiate.genome import GENE_NAMES

    from .. import git_commit

    rows = [{k: _unsafe(v) for k, v in r.items()} for d in docs for r in d["rows"]]
    cols = ["method", "measure", "seed", "band", "band_distance", "periodicity_cap", "found", *GENE_NAMES,
            "distance", "efficiency", "periodicity", "periodicity_measure", "swings", "stop_reason",
            "confirm_distance", "confirmed"]
    types = {"method": pa.string(), "measure": pa.string(), "stop_reason": pa.string(), "seed": pa.int64(),
             "swings": pa.int64(), "found": pa.bool_(), "confirmed": pa.bool_()}
    missing = {"stop_reason": "", "swings": 0, "confirmed": False}
    arrays = [pa.array([r.get(c, missing.get(c, float("nan"))) for r in rows], type=types.get(c, pa.float64()))
              for c in cols]
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    path = out / "frontier.parquet"
    tmp = path.with_name(".frontier.parquet.tmp")
    pq.write_table(pa.Table.from_arrays(arrays, names=cols), tmp, compression="zstd")
    tmp.replace(path)
    meta = {"command": "python -m studies.frontier " + " ".join(sys.argv[1:]), "commit": git_commit(),
            "front": args.front, "bands": list(args.bands), "caps": [str(c) for c in args.caps],
            "wall_s_this_command": wall,
            "parts": [{**d["spec"], "simulated": d["simulated"], "wall_s": d["wall_s"]} for d in docs]}
    (out / "frontier.json").write_text(json.dumps(meta, indent=1) + "\n")
    return path


def figure(path: Path = OUT / "frontier.parquet", out: Path = IMAGE) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pyarrow.parquet as pq

    t = pq.read_table(path).to_pandas()
    methods = sorted(set(t["method"]))
    measures = [m for m in ("paper", "steady", "period") if m in set(t["measure"])]
    fig, axes = plt.subplots(len(methods), len(measures), figsize=(4.0 * len(measures), 3.2 * len(methods)),
                             sharey=True, squeeze=False)
    for (r, method), (c, measure) in itertools.product(enumerate(methods), enumerate(measures)):
        ax = axes[r][c]
        sub = t[(t["method"] == method) & (t["measure"] == measure)]
        ax.set_title(f"{method}, cap on the {measure} P", fontsize=10)
        ax.grid(alpha=0.3)
        if sub.empty:
            ax.text(0.5, 0.5, "not run", transform=ax.transAxes, ha="center")
            ax.set_xticks([])
            continue
        caps = sorted(set(sub["periodicity_cap"]))
        finite = [c for c in caps if math.isfinite(c)]
        xinf = max(finite) * 10 if finite else 1.0
        for band, colour in zip(sorted(set(sub["band"])), ("C0", "C1", "C2", "C3"), strict=False):
            b = sub[sub["band"] == band]
            xs, med, lo, hi = [], [], [], []
            for cap in caps:
                e = b[b["periodicity_cap"] == cap]["efficiency"].fillna(0.0).to_numpy()
                xs.append(cap if math.isfinite(cap) else xinf)
                med.append(np.median(e))
                lo.append(e.min())
                hi.append(e.max())
            n = b["seed"].nunique()
            ax.plot(xs, med, "o-", color=colour, ms=4, label=f"D ≥ {band:g} C ({n} seed{'s' * (n > 1)})")
            ax.fill_between(xs, lo, hi, color=colour, alpha=0.2)
        ax.set_xscale("log")
        ax.set_xticks([*finite, xinf], [*(f"{c:g}" for c in finite), "none"])
        ax.set_xlabel("cap")
        ax.legend(fontsize=7, loc="upper left")
    for r in range(len(methods)):
        axes[r][0].set_ylabel("η_max [m/J]")
    fig.suptitle("η_max: median over seeds (band: their range); a seed that found none counts as 0", fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.frontier", description=__doc__.splitlines()[0])
    ap.add_argument("--front", default="torque_max_1", help="the reference front whose members start the pool")
    ap.add_argument("--bands", default=",".join(f"{b:g}" for b in BANDS))
    ap.add_argument("--caps", default=",".join(f"{c:g}" for c in CAPS))
    ap.add_argument("--measures", default="paper")
    ap.add_argument("--methods", default="eps,map-elites")
    ap.add_argument("--seeds", default=",".join(str(s) for s in SEEDS))
    ap.add_argument("--budget", type=int, default=BUDGET)
    ap.add_argument("--me-budget", type=int, default=ME_BUDGET)
    ap.add_argument("--work", type=Path, default=WORK, help="where the parts are kept (resumable)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--figure", action="store_true", help="only the figure, from frontier.parquet")
    ap.add_argument("--assemble", action="store_true",
                    help="only frontier.parquet and .json again from the parts stored, then the figure")
    ap.add_argument("--interventions", action="store_true",
                    help="only the interventions (studies/frontier/interventions.py): interventions.json")
    ap.add_argument("--projected-only", action="store_true",
                    help="with --interventions: only the projection of the frontier's low-P brachiators again")
    args = ap.parse_args(argv)
    try:
        args.bands = parse_floats(args.bands, "band", _check_band)
        args.caps = parse_floats(args.caps, "periodicity cap", _check_cap)
        from .search import MEASURE_NAMES

        measures = args.measures.split(",")
        for m in measures:
            if m not in MEASURE_NAMES:
                raise BadInput(f"measure {m!r} is not one of {', '.join(MEASURE_NAMES)}")
        methods = args.methods.split(",")
        for m in methods:
            if m not in ("eps", "map-elites"):
                raise BadInput(f"method {m!r} is not one of eps, map-elites")
        try:
            seeds = [int(s) for s in args.seeds.split(",")]
        except ValueError:
            raise BadInput(f"seeds {args.seeds!r} are not integers") from None
        if args.budget < 48 or args.me_budget < 48:
            raise BadInput(f"budgets {args.budget}, {args.me_budget} are out of range: at least 48 simulations")
        if args.figure:
            log(f"wrote {figure(args.out / 'frontier.parquet')}")
            if args.out == OUT:
                write_tables()
            return 0
        if args.interventions:
            from .interventions import rerun_projected
            from .interventions import run as interventions

            log(f"wrote {(rerun_projected if args.projected_only else interventions)(ROOT, args.out, log)}")
            if args.out == OUT:
                write_tables()
            return 0
        from brachiate.analysis import indicators
        from brachiate.analysis.fronts import FrontError, load_front

        try:
            front = load_front(ROOT / "results" / "fronts" / f"{args.front}.parquet")
        except FrontError as e:
            raise BadInput(str(e)) from None
    except BadInput as e:
        print(f"python -m studies.frontier: error: {e}", file=sys.stderr)
        return 2
    if args.assemble:
        path = write_frontier(stored_parts(args), args, 0.0)
        log(f"wrote {path} and {figure(path, IMAGE if args.out == OUT else args.out / 'frontier.png')}")
        if args.out == OUT:
            write_tables()
        return 0
    ceiling = indicators.distance_ceiling(front.body, front.settings)
    t0 = time.perf_counter()
    for measure in measures:
        for method in methods:
            for seed in seeds:
                run_part(method, measure, seed, args, front, ceiling)
                write_frontier(stored_parts(args), args, time.perf_counter() - t0)
    path = write_frontier(stored_parts(args), args, time.perf_counter() - t0)
    log(f"wrote {path} and {figure(path, IMAGE if args.out == OUT else args.out / 'frontier.png')}")
    if args.out == OUT:
        write_tables()
    return 0


def _cell(values) -> str:
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    if not v.size:
        return "—"
    if v.size == 1 or v.min() == v.max():
        return f"{np.median(v):.3f} ({v.size})"
    return f"{np.median(v):.3f} [{v.min():.3f}–{v.max():.3f}] ({v.size})"


def frontier_table(path: Path = OUT / "frontier.parquet") -> str:
    """The frontier as Markdown: a row a (search, measure, band), a column a cap; each cell the median η_max
    over the seeds that found a confirmed brachiator, [its range], (how many seeds found one)."""
    import pyarrow.parquet as pq

    t = pq.read_table(path).to_pandas()
    caps = sorted(set(t["periodicity_cap"]), reverse=True)
    head = "| search | measure | band | " + " | ".join("no cap" if not math.isfinite(c) else f"P ≤ {c:g}"
                                                      for c in caps) + " |"
    lines = [head, "|" + " --- |" * (3 + len(caps))]
    for (method, measure, band), sub in t.groupby(["method", "measure", "band"], sort=True):
        cells = [_cell(sub[(sub["periodicity_cap"] == c) & sub["found"]]["efficiency"]) for c in caps]
        lines.append(f"| {method} | {measure} | D ≥ {band:g} C | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_tables(out: Path = OUT, page: Path = ROOT / "docs" / "periodicity.md") -> None:
    from brachiate.docsection import write_section

    if (out / "frontier.parquet").exists():
        write_section(page, "frontier-table", frontier_table(out / "frontier.parquet"))
    if (out / "interventions.json").exists():
        from .interventions import figure as intervention_figure
        from .interventions import tables

        doc = json.loads((out / "interventions.json").read_text())
        for name, body in tables(doc).items():
            write_section(page, name, body)
        intervention_figure(doc, ROOT / "docs" / "images" / "frontier_interventions.png")
