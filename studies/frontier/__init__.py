"""The periodicity–efficiency frontier: the highest efficiency reachable at each periodicity cap.

    .venv/bin/python -m studies.frontier                          # the frontier (resumable), its figure
    .venv/bin/python -m studies.frontier --measures steady --budget 600
    .venv/bin/python -m studies.frontier --figure                 # the figure again from frontier.parquet
    .venv/bin/python -m studies.frontier --assemble               # frontier.parquet again from the parts
    .venv/bin/python -m studies.frontier --interventions          # results/frontier/interventions.json
    .venv/bin/python -m studies.frontier --table stability --measures spectral_radius --methods eps
    .venv/bin/python -m studies.frontier --table gibbon --front gibbon_torque_max_1 --methods eps
    .venv/bin/python -m studies.frontier --table random_start --start random --methods eps
    .venv/bin/python -m studies.frontier --table seed_fronts --start torque_max_1_seed2026 --seeds 1 --methods eps
    .venv/bin/python -m studies.frontier --table elites --methods map-elites   # + elites_archive.parquet (the elites)

For each distance band D >= b × C (C = 2 L × 60, the ceiling) and each cap P <= c of a periodicity
measure (`paper`: the paper's, from the genome's start; `steady`: its last 20 steps), the most
efficient brachiator found, by two searches, each for every seed:

- ``eps``: the capped ε-constraint objective (`brachiate.evolution.algorithms.epscma.eps_constraint_fitness`
  with ``periodicity_cap``), one CMA-ES run a (band, finite cap) point, caps from the loosest to the tightest:
  half its budget at a large step (SIGMA_WIDE) from the pool's best for the point, half at a small one
  (SIGMA0) from the best after that;
- ``map-elites``: MAP-Elites (`brachiate.evolution.illumination`) over (log10 P, D / C).

Both start from the same pool: every member of the reference front (results/fronts/<name>.parquet, found
by the searches of studies/fronts) and RANDOM_START random genomes drawn from the seed; with ``--start
random``, from as many random genomes of the seed (the front's members and RANDOM_START) and nothing of the
front, a start independent of the reference front's searches (the front's body, settings and bounds).

The ``spectral_radius`` measure caps the stability of the gait instead: ρ = max |μ| of the multipliers of the
torques' one-swing fixed point reached from the genome's start (`brachiate.return_map.start_orbits`), ρ <= c
by ``eps_constraint_fitness(..., spectral_radius=, spectral_radius_cap=)``; a genome without a fixed point in
the bounds is infeasible under every finite cap. Its caps default to RHO_CAPS, and it runs alone. η_max of a point
is the most efficient genome the part simulated that meets the point's band and cap and holds at dt/4
(`brachiate.evolution.confirm.confirm`), so that within a part η_max can only fall as the cap tightens.

Each (search, measure, start, seed) is a part, runs/frontier/<part>.json, written when done; a run of the
command reads the parts already there and computes only the rest (resumable). Writes results/frontier/
<table>.parquet (``--table``, default frontier: a row a (search, measure, start, seed, band, cap)),
results/frontier/<table>.json (the command, commit, wall time of every part) and its figure,
docs/images/frontier.png for the default table, docs/images/frontier_<table>.png for another. A MAP-Elites
part also keeps its archive's elites that hold at dt/4; the table's elites go to
results/frontier/<table>_archive.parquet, in the format of the reference fronts
(`brachiate.analysis.fronts.write_front`, read by `load_front`), and the figure draws them. Progress goes
to stderr.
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
RHO_CAPS = (math.inf, 1.0, 0.9, 0.5)
STARTS = ("front", "random")
#: One search's own confirmed front (studies/fronts, `search`): a start not merged with the other seeds'.
SEED_FRONTS = ROOT / "results" / "fronts" / "seeds"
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


def _check_rho_cap(v: float) -> None:
    from brachiate.evolution.algorithms.epscma import check_spectral_radius_cap

    try:
        check_spectral_radius_cap(v)
    except ValueError as e:
        raise BadInput(str(e)) from None


def _start(front, seed: int, measure: str, start: str = "front"):
    import brachiate
    from brachiate.genome import random_population

    from .search import periodicity_of

    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(99,)))
    if start not in STARTS:  # one search's own front (results/fronts/seeds/), not the merged reference front
        from brachiate.analysis.fronts import load_front

        front = _Pool(load_front(SEED_FRONTS / f"{start}.parquet"), front)
    if start == "random":  # as many genomes as the front's pool, none of them the front's
        X = random_population(rng, len(front.X) + RANDOM_START, front.bounds)
        m = brachiate.evaluate(X, body=front.body, settings=front.settings)
        m = {k: np.asarray(m[k]) for k in front.measures}
    else:
        R = random_population(rng, RANDOM_START, front.bounds)
        mr = brachiate.evaluate(R, body=front.body, settings=front.settings)
        X = np.vstack([front.X, R])
        m = {k: np.concatenate([np.asarray(front.measures[k]), np.asarray(mr[k])]) for k in front.measures}
    return X, m, periodicity_of(X, m, measure, front.body, front.settings, front.bounds)


class _Pool:
    """The members of one search's front as the start pool, with the reference front's body, settings and
    bounds (a seed front's own are the same; checked)."""

    def __init__(self, seeds, ref) -> None:
        if (seeds.body, seeds.settings) != (ref.body, ref.settings) or \
                seeds.bounds.to_dict() != ref.bounds.to_dict():
            raise BadInput("the seed front's body, settings or bounds are not the reference front's")
        self.X, self.measures = seeds.X, seeds.measures
        self.body, self.settings, self.bounds = ref.body, ref.settings, ref.bounds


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

    from .search import SIGMA0, best_points, confirmed_elites, eps_part, me_part

    name = f"{method}_{measure}_s{seed}" if args.start == "front" else f"{method}_{measure}_{args.start}_s{seed}"
    if args.table != "frontier":
        name = f"{args.table}_{name}"
    path = args.work / f"{args.front}_{name}.json"
    spec = {"method": method, "measure": measure, "seed": seed, "bands": list(args.bands),
            "caps": [str(c) for c in args.caps], "budget": args.budget if method == "eps" else args.me_budget,
            "front": args.front, "random_start": RANDOM_START}
    if args.table != "frontier" or args.start != "front":  # the specs of the stored frontier's parts unchanged
        spec.update({"table": args.table, "start": args.start})
    if path.exists():
        doc = json.loads(path.read_text())
        if doc.get("spec") == spec:
            log(f"  {name}: read from {path}")
            return doc
    log(f"  {name}: searching")
    t = time.perf_counter()
    start = _start(front, seed, measure, args.start)
    kw = {"body": front.body, "settings": front.settings, "bounds": front.bounds, "ceiling": ceiling, "log": log}
    if method == "eps":
        half = args.budget // 2
        pool = eps_part(start, measure=measure, bands=args.bands, caps=args.caps, seed=seed, budget=half,
                        sigma=SIGMA_WIDE, **kw)
        X, m, p = pool.arrays()
        pool = eps_part((X, m, p), measure=measure, bands=args.bands, caps=args.caps, seed=seed + 10_000,
                        budget=args.budget - half, sigma=SIGMA0, **kw)
    else:
        pool, elites = me_part(start, measure=measure, seed=seed, budget=args.me_budget, grid=Grid(**GRID), **kw)
    simulated = sum(len(x) for x in pool.X) - len(start[0])
    best = best_points(pool, bands=args.bands, caps=args.caps, body=front.body, settings=front.settings,
                       ceiling=ceiling)
    rows = [{"method": method, "measure": measure, "start": args.start, "seed": seed, "band": b,
             "band_distance": b * ceiling, "periodicity_cap": c, **_row(best[(b, c)])}
            for b in args.bands for c in args.caps]
    doc = {"spec": spec, "simulated": simulated, "wall_s": time.perf_counter() - t, "rows": json_safe(rows),
           "command": "python -m studies.frontier " + " ".join(sys.argv[1:])}
    if method == "map-elites":
        e = confirmed_elites(elites, body=front.body, settings=front.settings)
        doc["elites"] = elites_doc(e)
        doc["wall_s"] = time.perf_counter() - t
        log(f"  {name}: {len(e['X'])} elites hold at dt/4, {e['rejected']} do not")
    args.work.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc))
    tmp.replace(path)
    log(f"  {name}: {simulated} simulated in {doc['wall_s']:.0f} s")
    return doc


def elites_doc(e: dict) -> dict:
    """The confirmed elites of `search.confirmed_elites` as a part's JSON keeps them (`write_elites` reads it)."""
    from brachiate.runs import json_safe

    return json_safe({"X": e["X"].tolist(), "measures": {k: v.tolist() for k, v in e["measures"].items()},
                      "confirmed": {k: v.tolist() for k, v in e["confirmed"].items()}, "rejected": e["rejected"]})


def _unsafe(v):
    return float(v) if v in ("inf", "-inf", "nan") else v


def stored_parts(args) -> list[dict]:
    """Every part in the work folder made for this table, front, bands and caps (of any measure, search,
    start, seed)."""
    docs = []
    for p in sorted(args.work.glob(f"{args.front}_*.json")):
        d = json.loads(p.read_text())
        s = d.get("spec", {})
        if s.get("front") == args.front and s.get("bands") == list(args.bands) and \
                s.get("caps") == [str(c) for c in args.caps] and s.get("table", "frontier") == args.table:
            docs.append(d)
    return docs


def write_frontier(docs: list[dict], args, wall: float) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from brachiate.genome import GENE_NAMES

    from .. import git_commit

    rows = [{k: _unsafe(v) for k, v in r.items()} for d in docs for r in d["rows"]]
    cols = ["method", "measure", "start", "seed", "band", "band_distance", "periodicity_cap", "found", *GENE_NAMES,
            "distance", "efficiency", "periodicity", "periodicity_measure", "swings", "stop_reason",
            "confirm_distance", "confirmed"]
    types = {"method": pa.string(), "measure": pa.string(), "start": pa.string(), "stop_reason": pa.string(),
             "seed": pa.int64(),
             "swings": pa.int64(), "found": pa.bool_(), "confirmed": pa.bool_()}
    missing = {"stop_reason": "", "swings": 0, "confirmed": False, "start": "front"}
    arrays = [pa.array([r.get(c, missing.get(c, float("nan"))) for r in rows], type=types.get(c, pa.float64()))
              for c in cols]
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{args.table}.parquet"
    tmp = path.with_name(f".{args.table}.parquet.tmp")
    pq.write_table(pa.Table.from_arrays(arrays, names=cols), tmp, compression="zstd")
    tmp.replace(path)
    meta = {"command": "python -m studies.frontier " + " ".join(sys.argv[1:]), "commit": git_commit(),
            "front": args.front, "bands": list(args.bands), "caps": [str(c) for c in args.caps],
            "wall_s_this_command": wall,
            "parts": [{**d["spec"], "simulated": d["simulated"], "wall_s": d["wall_s"],
                       **({"command": d["command"]} if "command" in d else {})} for d in docs]}
    (out / f"{args.table}.json").write_text(json.dumps(meta, indent=1) + "\n")
    write_elites(docs, args, meta)
    return path


def write_elites(docs: list[dict], args, meta: dict) -> Path | None:
    """The MAP-Elites parts' elites that hold at dt/4, in the format of the reference fronts
    (`brachiate.analysis.fronts.write_front`; `method` names the part: ``map-elites <measure> s<seed>``), as
    results/frontier/<table>_archive.parquet. Nothing without a MAP-Elites part."""
    from brachiate.analysis.fronts import load_front, write_front

    parts = [d for d in docs if "elites" in d and d["elites"]["X"]]
    if not parts:
        return None
    front = load_front(ROOT / "results" / "fronts" / f"{args.front}.parquet")
    X = np.vstack([np.asarray(d["elites"]["X"], float) for d in parts])
    keys = parts[0]["elites"]["measures"].keys()
    m = {k: np.concatenate([np.asarray([_unsafe(v) for v in d["elites"]["measures"][k]],
                                       dtype=object if k == "stop_reason" else float) for d in parts]) for k in keys}
    m["swings"] = m["swings"].astype(np.int64)
    ckeys = parts[0]["elites"]["confirmed"].keys()
    c = {k: np.concatenate([np.asarray([_unsafe(v) for v in d["elites"]["confirmed"][k]]) for d in parts])
         for k in ckeys}
    method = np.concatenate([np.full(len(d["elites"]["X"]), f"map-elites {d['spec']['measure']} s{d['spec']['seed']}",
                                     dtype=object) for d in parts])
    prov = {"command": meta["command"], "commit": meta["commit"],
            "parts": [{**d["spec"], "elites": len(d["elites"]["X"]), "rejected": d["elites"]["rejected"]}
                      for d in parts]}
    return write_front(args.out / f"{args.table}_archive.parquet", X, m, c, method,
                       torque_max=front.torque_max, body=front.body, settings=front.settings, bounds=front.bounds,
                       provenance=prov)


def _runs(t):
    """The table with a `start` column (the stored frontier's rows predate it: all from the front) and a
    `search` label a row of panels: the method, and its start where it is not the front's."""
    t = t.copy()
    if "start" not in t:
        t["start"] = "front"
    t["search"] = [m if s == "front" else f"{m}, {s} start" for m, s in zip(t["method"], t["start"], strict=True)]
    return t


def figure(path: Path = OUT / "frontier.parquet", out: Path = IMAGE) -> Path:
    """η_max against the cap, a panel a (search, measure), a curve a band; the elites of the table's
    MAP-Elites parts (<table>_archive.parquet, else those of the elites pass, elites_archive.parquet, read
    back with `load_front`), where there are any, as dots at their own (P, η) in the panels of MAP-Elites
    on the paper's measure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pyarrow.parquet as pq

    t = _runs(pq.read_table(path).to_pandas())
    elites = None
    archive = path.with_name(f"{path.stem}_archive.parquet")
    if not archive.exists():  # the elites pass's (``--table elites``) for a table without its own
        archive = path.with_name("elites_archive.parquet")
    if archive.exists():
        from brachiate.analysis.fronts import load_front
        from brachiate.analysis.indicators import distance_ceiling

        elites = load_front(archive)
        elites_c = distance_ceiling(elites.body, elites.settings)
    methods = sorted(set(t["search"]))
    measures = [m for m in ("paper", "steady", "period", "spectral_radius") if m in set(t["measure"])]
    fig, axes = plt.subplots(len(methods), len(measures), figsize=(4.0 * len(measures) + 1, 3.2 * len(methods)),
                             sharey=True, squeeze=False)
    for (r, method), (c, measure) in itertools.product(enumerate(methods), enumerate(measures)):
        ax = axes[r][c]
        sub = t[(t["search"] == method) & (t["measure"] == measure)]
        what = "ρ" if measure == "spectral_radius" else f"the {measure} P"
        ax.set_title(f"{method}, cap on {what}", fontsize=10)
        ax.grid(alpha=0.3)
        if sub.empty:
            ax.text(0.5, 0.5, "not run", transform=ax.transAxes, ha="center")
            ax.set_xticks([])
            continue
        caps = sorted(set(sub["periodicity_cap"]))
        finite = [c for c in caps if math.isfinite(c)]
        xinf = max(finite) * (2 if measure == "spectral_radius" else 10) if finite else 1.0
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
            if elites is not None and method == "map-elites" and measure == "paper":
                d = np.asarray(elites.measures["distance"])
                ok = d >= band * elites_c
                ax.plot(np.clip(np.asarray(elites.measures["periodicity"])[ok], None, xinf),
                        np.asarray(elites.measures["efficiency"])[ok], ".", color=colour, ms=2, alpha=0.5)
        if elites is not None and method == "map-elites" and measure == "paper":
            ax.plot([], [], ".", color="0.4", label=f"elites at their P ({len(elites)}, dt/4)")
        ax.set_xscale("log")
        ax.set_xticks([*finite, xinf], [*(f"{c:g}" for c in finite), "none"])
        ax.minorticks_off()
        ax.set_xlabel("cap")
        ax.legend(fontsize=7, loc="upper left")
    for r in range(len(methods)):
        axes[r][0].set_ylabel("η_max [m/J]")
    fig.suptitle("η_max: median over seeds (band: their range);" + (" " if len(measures) > 1 else "\n")
                 + "a seed that found none counts as 0", fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.frontier", description=__doc__.splitlines()[0])
    ap.add_argument("--front", default="torque_max_1", help="the reference front whose members start the pool")
    ap.add_argument("--bands", default=",".join(f"{b:g}" for b in BANDS))
    ap.add_argument("--caps", default=None, help="the cap ladder (default: CAPS; for spectral_radius, RHO_CAPS)")
    ap.add_argument("--measures", default="paper")
    ap.add_argument("--methods", default="eps,map-elites")
    ap.add_argument("--seeds", default=",".join(str(s) for s in SEEDS))
    ap.add_argument("--budget", type=int, default=BUDGET)
    ap.add_argument("--me-budget", type=int, default=ME_BUDGET)
    ap.add_argument("--start", default="front", help="the pool the searches start from: front (its members and "
                    "random genomes), random (random genomes only) or NAME, the members of one search's front "
                    "results/fronts/seeds/NAME.parquet and random genomes")
    ap.add_argument("--table", default="frontier", help="the table's name: results/frontier/<table>.parquet")
    ap.add_argument("--work", type=Path, default=WORK, help="where the parts are kept (resumable)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--figure", action="store_true", help="only the figure, from frontier.parquet")
    ap.add_argument("--assemble", action="store_true",
                    help="only frontier.parquet and .json again from the parts stored, then the figure")
    ap.add_argument("--interventions", action="store_true",
                    help="only the interventions (studies/frontier/interventions.py): interventions.json")
    ap.add_argument("--reads", metavar="TABLE", default=None,
                    help="only the best brachiators of results/frontier/TABLE.parquet read through their orbits "
                         "(studies/frontier/reads.py): TABLE_reads.json")
    ap.add_argument("--projected-only", action="store_true",
                    help="with --interventions: only the projection of the frontier's low-P brachiators again")
    args = ap.parse_args(argv)
    try:
        args.bands = parse_floats(args.bands, "band", _check_band)
        from .search import MEASURE_NAMES, STABILITY

        measures = args.measures.split(",")
        for m in measures:
            if m not in MEASURE_NAMES:
                raise BadInput(f"measure {m!r} is not one of {', '.join(MEASURE_NAMES)}")
        if STABILITY in measures and len(measures) > 1:
            raise BadInput(f"measure {STABILITY} caps ρ, not a periodicity: run it alone")
        if STABILITY in measures:
            args.caps = parse_floats(args.caps or ",".join(f"{c:g}" for c in RHO_CAPS), "spectral radius cap",
                                     _check_rho_cap)
        else:
            args.caps = parse_floats(args.caps or ",".join(f"{c:g}" for c in CAPS), "periodicity cap", _check_cap)
        if args.start not in STARTS and not (SEED_FRONTS / f"{args.start}.parquet").is_file():
            raise BadInput(f"start {args.start!r} is not one of {', '.join(STARTS)} nor a front of "
                           f"{SEED_FRONTS.relative_to(ROOT)}")
        if not args.table.replace("_", "").isalnum():
            raise BadInput(f"table {args.table!r} is not a name of letters, digits and _")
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
            log(f"wrote {figure(args.out / f'{args.table}.parquet', image_of(args))}")
            if args.out == OUT:
                write_tables()
            return 0
        if args.reads is not None:
            if args.reads not in TABLES or not (args.out / f"{args.reads}.parquet").exists():
                stored = [t for t in TABLES if (args.out / f"{t}.parquet").exists()]
                raise BadInput(f"table {args.reads!r} is not one of those stored in {args.out}: "
                               f"{', '.join(stored) or '(none)'}")
            from .reads import run as reads

            log(f"wrote {reads(args.out / f'{args.reads}.parquet', args.out, log)}")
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
        log(f"wrote {path} and {figure(path, image_of(args))}")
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
    log(f"wrote {path} and {figure(path, image_of(args))}")
    if args.out == OUT:
        write_tables()
    return 0


def image_of(args) -> Path:
    name = "frontier" if args.table == "frontier" else f"frontier_{args.table}"
    return IMAGE.with_name(f"{name}.png") if args.out == OUT else args.out / f"{name}.png"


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

    t = _runs(pq.read_table(path).to_pandas())
    caps = sorted(set(t["periodicity_cap"]), reverse=True)
    sym = "ρ" if set(t["measure"]) == {"spectral_radius"} else "P"
    head = "| search | measure | band | " + " | ".join("no cap" if not math.isfinite(c) else f"{sym} ≤ {c:g}"
                                                      for c in caps) + " |"
    lines = [head, "|" + " --- |" * (3 + len(caps))]
    for (method, measure, band), sub in t.groupby(["search", "measure", "band"], sort=True):
        cells = [_cell(sub[(sub["periodicity_cap"] == c) & sub["found"]]["efficiency"]) for c in caps]
        lines.append(f"| {method} | {measure} | D ≥ {band:g} C | " + " | ".join(cells) + " |")
    return "\n".join(lines)


#: The tables of results/frontier/ and the section of docs/periodicity.md each fills.
TABLES = {"frontier": "frontier-table", "stability": "stability-table", "gibbon": "gibbon-table",
          "random_start": "random-start-table", "seed_fronts": "seed-fronts-table", "elites": "elites-table"}


def write_tables(out: Path = OUT, page: Path = ROOT / "docs" / "periodicity.md") -> None:
    from brachiate.docsection import write_section

    from .reads import components_markdown, markdown

    for table, section in TABLES.items():
        if (out / f"{table}.parquet").exists():
            write_section(page, section, frontier_table(out / f"{table}.parquet"), missing="skip")
        if (out / f"{table}_reads.json").exists():
            write_section(page, f"{section.removesuffix('-table')}-reads",
                          markdown(json.loads((out / f"{table}_reads.json").read_text())), missing="skip")
            if table == "gibbon":
                write_section(page, "gibbon-components",
                              components_markdown(json.loads((out / f"{table}_reads.json").read_text())),
                              missing="skip")
    if (out / "interventions.json").exists():
        from .interventions import figure as intervention_figure
        from .interventions import tables

        doc = json.loads((out / "interventions.json").read_text())
        for name, body in tables(doc).items():
            write_section(page, name, body)
        intervention_figure(doc, ROOT / "docs" / "images" / "frontier_interventions.png")
