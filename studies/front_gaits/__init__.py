"""The paper's claim at the front, in full: periodicity variants and gaits of the front members.

    nice -n 10 .venv/bin/python -m studies.front_gaits        # writes results/fronts/gaits.json, two figures,
                                                                   # and a marked section of docs/optimisers.md

`python -m studies.fronts --figure` gives the paper's periodicity P of the
reference fronts' members against a random first generation. This adds what
the issue asks beside it:

- **the variants** of the study (`brachiate.periodicity`: ``paper``,
  ``steady`` over the last 20 swings, ``scaled`` by the widths of the search
  bounds), of every member of the three fronts, by re-simulating it;
- **evolved populations**: the last generation of runs at the paper's budget
  (100 × 53) of the ``default`` preset (the paper's rules with mutation),
  NSGA-II, and ε-constraint CMA-ES when the registry has it (``epscma``),
  seeds 0-2 each, on the paper body at ±1 N·m (the front ``torque_max_1``'s
  problem), beside the random first generation of fronts.py
  (`random_population(default_rng(2026), 1000, GenomeBounds())`);
  every group is compared on its 60-swing brachiators;
- **fixed points and multipliers** of each front's 60-swing members
  (`brachiate.return_map.fixed_points_of`: Newton on the swing map from
  the genome's start and from its run's grab states; the fixed point nearest
  the start), their spectral radius, stability, and whether the member's run
  has settled on it (its last grab state within 0.01 of it).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from brachiate.docsection import write_section

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
RESULTS = ROOT / "results"
FRONTS = ("torque_max_1", "torque_max_2", "gibbon_torque_max_1")
RANDOM_SEED, RANDOM_SIZE = 2026, 1000  # as studies/fronts's periodicity study
EVOLVED_SEEDS = (0, 1, 2)
SECTION = "front-gaits"  # of docs/optimisers.md


def evolved_arms() -> dict[str, tuple[str, str]]:
    from brachiate.evolution.config import ALGORITHMS

    out = {"default": ("default", "paper"), "nsga2": ("default", "nsga2")}
    if "epscma" in ALGORITHMS:
        out["epscma"] = ("default", "epscma")
    return out


def _group(X, m, body, settings, ceiling) -> dict[str, np.ndarray]:
    """Columns of a group of brachiators: D, D / ceiling, η, complete, and the three periodicity variants."""
    from brachiate.periodicity import variants

    X = np.asarray(X, float)
    v = variants(X, body=body, settings=settings) if len(X) else {k: np.zeros(0) for k in ("paper", "steady",
                                                                                          "scaled")}
    return {"X": X, "distance": np.asarray(m["distance"], float), "d_rel": np.asarray(m["distance"], float) / ceiling,
            "efficiency": np.asarray(m["efficiency"], float),
            "complete": np.asarray(m["stop_reason"], dtype=object) == "complete",
            "stored_periodicity": np.asarray(m["periodicity"], float), **{f"P_{k}": x for k, x in v.items()}}


def random_group():
    import brachiate
    from brachiate.genome import GenomeBounds, random_population

    X = random_population(np.random.default_rng(RANDOM_SEED), RANDOM_SIZE, GenomeBounds())
    m = brachiate.evaluate(X)
    keep = m["distance"] > 0
    body, settings = brachiate.get_body("paper"), brachiate.Settings()
    return _group(X[keep], {k: v[keep] for k, v in m.items()}, body, settings, 2 * body.arm_length * 60)


def evolved_group(preset_name: str, algorithm: str, seeds) -> dict:
    """The last generation's distinct movers of each seed's run, pooled."""
    import dataclasses

    import brachiate
    from brachiate.evolution import preset
    from brachiate.genome import GENE_NAMES

    Xs, ms = [], []
    for s in seeds:
        config = dataclasses.replace(preset(preset_name), algorithm=algorithm, seed=s)
        t = brachiate.evolve(config).individuals.to_pydict()
        g = np.asarray(t["generation"])
        last = g == g.max()
        X = np.column_stack([np.asarray(t[n], float)[last] for n in GENE_NAMES])
        _, first = np.unique(X, axis=0, return_index=True)
        first.sort()
        rows = first[np.asarray(t["distance"])[last][first] > 0]
        Xs.append(X[rows])
        ms.append({k: np.asarray(t[k], dtype=object if k == "stop_reason" else float)[last][rows]
                   for k in ("distance", "efficiency", "stop_reason", "periodicity")})
    m = {k: np.concatenate([p[k] for p in ms]) for k in ms[0]}
    return _group(np.vstack(Xs), m, config.body, config.simulation, config.distance_ceiling)


def front_group(name: str) -> tuple[dict, object]:
    from brachiate.analysis.fronts import load_front
    from brachiate.analysis.indicators import distance_ceiling

    f = load_front(RESULTS / "fronts" / f"{name}.parquet")
    return _group(f.X, f.columns, f.body, f.settings, distance_ceiling(f.body, f.settings)), f


def gaits(front, rows: np.ndarray) -> list[dict]:
    """The fixed point nearest each member's start, its multipliers, and whether the member's run settles on it."""
    from brachiate.return_map import fixed_points_of

    out = []
    for i in rows:
        search = fixed_points_of(front.X[i], body=front.body, settings=front.settings)
        fp = search.nearest()[0]
        d = fp.to_dict()
        d.update(row=int(i), distance=float(front.columns["distance"][i]),
                 efficiency=float(front.columns["efficiency"][i]),
                 settled=bool(fp.converged and search.settled() is fp), found=len(search.found),
                 start_distance=float(np.linalg.norm(front.X[i, :3] - fp.state)) if fp.converged else None)
        out.append(d)
    return out


def _summary(p: np.ndarray) -> dict:
    p = np.asarray(p, float)
    f = p[np.isfinite(p)]
    if not f.size:
        return {"n": int(p.size), "inf": int(np.isposinf(p).sum()), "median": None, "quartiles": None,
                "min": None, "max": None}
    return {"n": int(p.size), "inf": int(np.isposinf(p).sum()), "median": float(np.median(p)),
            "quartiles": [float(q) for q in np.percentile(p, [25, 75])], "min": float(p.min()), "max": float(f.max())}


def _spearman(x, y) -> dict:
    from brachiate.analysis.stats import correlate

    c = correlate(x, y)
    return {"n": c.n, "rho": c.spearman, "p": c.spearman_p}


def compare(groups: dict[str, dict], fronts: dict[str, tuple], gait_rows: dict[str, list]) -> dict:
    from scipy.stats import mannwhitneyu

    out: dict = {"groups": {}, "fronts_vs": {}, "gaits": {}}
    for name, g in groups.items():
        c = g["complete"]
        row = {"movers": int(len(c)), "complete": int(c.sum())}
        for v in ("P_paper", "P_steady", "P_scaled"):
            row[v] = _summary(g[v][c])
            row[f"{v}_vs_distance"] = _spearman(g[v][c], g["distance"][c])
            row[f"{v}_vs_efficiency"] = _spearman(g[v][c], g["efficiency"][c])
        out["groups"][name] = row
    for f in fronts:
        fc = groups[f]["complete"]
        for other in [k for k in groups if k not in fronts]:
            oc = groups[other]["complete"]
            for v in ("P_paper", "P_steady", "P_scaled"):
                a, b = groups[f][v][fc], groups[other][v][oc]
                if not (a.size and b.size):
                    continue
                res = mannwhitneyu(a, b, alternative="two-sided")
                out["fronts_vs"].setdefault(f, {}).setdefault(other, {})[v] = {
                    "a12": float(res.statistic) / (a.size * b.size), "p": float(res.pvalue),
                    "front_above_max": float(np.mean(a > np.max(b[np.isfinite(b)]))) if np.isfinite(b).any()
                    else None}
    for f, rows in gait_rows.items():
        conv = [r for r in rows if r["converged"]]
        sr = np.array([r["spectral_radius"] for r in conv])
        out["gaits"][f] = {
            "members": len(rows), "converged": len(conv), "stable": sum(r["stable"] for r in conv),
            "settled": sum(r["settled"] for r in rows),
            "spectral_radius": _summary(sr) if sr.size else None,
            "rotation_deg": _summary(np.array([r["rotation_deg"] for r in conv])) if conv else None,
            "spectral_radius_vs_distance": _spearman(sr, [r["distance"] for r in conv]) if sr.size > 2 else None,
            "spectral_radius_vs_P": _spearman(sr, [groups[f]["P_paper"][r["row"]] for r in conv])
            if sr.size > 2 else None,
        }
    return out


def figures(groups: dict[str, dict], fronts: tuple, gait_rows: dict, images: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    colours = {"random": "0.6", "default": "C4", "nsga2": "C5", "epscma": "C6", "torque_max_1": "C0",
               "torque_max_2": "C1", "gibbon_torque_max_1": "C2"}
    labels = {"random": "random first generation", "default": "evolved: default preset",
              "nsga2": "evolved: NSGA-II", "epscma": "evolved: ε-constraint CMA-ES",
              "torque_max_1": "front, paper body ±1 N·m", "torque_max_2": "front, paper body ±2 N·m",
              "gibbon_torque_max_1": "front, gibbon arm ±1 N·m"}
    fig = Figure(figsize=(10.5, 11), layout="constrained")
    axes = fig.subplots(3, 2, sharey="row")
    for r, v in enumerate(("P_paper", "P_steady", "P_scaled")):
        for name, g in groups.items():
            c = g["complete"]
            p = g[v][c]
            top = 1e5
            p = np.where(np.isposinf(p), top, p)
            kw = {"s": 8 if name in fronts else 5, "color": colours.get(name, "k"), "alpha": 0.9 if name in fronts
                  else 0.5, "label": f"{labels.get(name, name)} ({int(c.sum())})", "zorder": 3 if name in fronts else 1}
            axes[r, 0].scatter(g["d_rel"][c], p, **kw)
            e = g["efficiency"][c]
            axes[r, 1].scatter(np.where(np.isposinf(e), 100.0, e), p, **kw)
        axes[r, 0].set_ylabel(f"periodicity, {v[2:]} variant (log)")
        for ax in axes[r]:
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
        axes[r, 1].set_xscale("log")
    axes[2, 0].set_xlabel("distance D / ceiling 2 L × 60")
    axes[2, 1].set_xlabel("efficiency η [m/J] (log)")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle("60-swing brachiators: periodicity variants at the fronts, in evolved and in random populations",
                 fontsize=11)
    images.mkdir(parents=True, exist_ok=True)
    fig.savefig(images / "front_periodicity_variants.png", dpi=200, metadata={"Software": None})
    fig.savefig(images / "front_periodicity_variants.svg", metadata={"Date": None})

    fig = Figure(figsize=(10.5, 4.4), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for f, rows in gait_rows.items():
        conv = [x for x in rows if x["converged"]]
        sr = [x["spectral_radius"] for x in conv]
        kw = {"s": 10, "color": colours[f], "label": f"{labels[f]}: {len(conv)} of {len(rows)} converged"}
        axes[0].scatter([x["efficiency"] for x in conv], sr, **kw)
        axes[1].scatter([groups[f]["P_paper"][x["row"]] for x in conv], sr, **kw)
    for ax in axes:
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].set_xlabel("efficiency η [m/J] (log; the 60-swing members all lie at 0.95-1 of the ceiling but the "
                       "gibbon's few at 0.54)", fontsize=8)
    axes[0].set_xscale("log")
    axes[1].set_xlabel("periodicity P (paper's, log)")
    axes[1].set_xscale("log")
    axes[0].set_ylabel("spectral radius of DP at the nearest fixed point (log)")
    axes[0].legend(fontsize=7)
    fig.suptitle("Fixed points of the fronts' 60-swing members: below the dashed line the gait is stable", fontsize=11)
    fig.savefig(images / "front_multipliers.png", dpi=200, metadata={"Software": None})
    fig.savefig(images / "front_multipliers.svg", metadata={"Date": None})


def _q(s: dict | None, digits: int = 2) -> str:
    if not s or s["median"] is None:
        return "–"

    def f(v):
        return "∞" if not math.isfinite(v) else f"{v:.{digits}g}" if abs(v) < 100 else f"{v:.0f}"

    return f"{f(s['median'])} ({f(s['quartiles'][0])}–{f(s['quartiles'][1])})"


def markdown(res: dict, wall: float) -> str:
    c = res["compare"]
    names = list(c["groups"])
    lines = ["", f"Written by `python -m studies.front_gaits` ({res['date']}, {wall:.0f} s on the shared "
             "2-core machine; not timed under controlled load). Evolved populations: the last generation of "
             f"runs at 100 × 53, seeds {', '.join(map(str, res['evolved_seeds']))}, paper body at ±1 N·m. "
             "Every row is of the group's 60-swing brachiators; P medians (quartiles).", "",
             "![periodicity variants of 60-swing brachiators](images/front_periodicity_variants.png)", "",
             "| group | 60-swing | P paper | P steady | P scaled | ρ(P, D) paper / steady / scaled | "
             "ρ(P, η) paper / steady / scaled |", "| --- | ---: | ---: | ---: | ---: | --- | --- |"]
    for n in names:
        g = c["groups"][n]

        def rho(key, g=g):
            vals = [g[f"{v}_{key}"]["rho"] for v in ("P_paper", "P_steady", "P_scaled")]
            return " / ".join("–" if r is None or not math.isfinite(r) else f"{r:+.2f}" for r in vals)

        lines.append(f"| {n} | {g['complete']} | {_q(g['P_paper'])} | {_q(g['P_steady'])} | {_q(g['P_scaled'])} | "
                     f"{rho('vs_distance')} | {rho('vs_efficiency')} |")
    lines += ["", "Each front's 60-swing members against each other group's (two-sided Mann–Whitney; A = the chance "
              "that a front member is more periodic; 'above' = the share of front members more periodic than every "
              "member of the group):", "", "| front | against | A paper / steady / scaled | p (largest) | "
              "above, paper / steady / scaled |", "| --- | --- | --- | ---: | --- |"]
    for f, others in c["fronts_vs"].items():
        for o, v in others.items():
            vs = [v[k] for k in ("P_paper", "P_steady", "P_scaled") if k in v]
            a12 = " / ".join(f"{x['a12']:.2f}" for x in vs)
            above = " / ".join("–" if x["front_above_max"] is None else f"{x['front_above_max']:.0%}" for x in vs)
            lines.append(f"| {f} | {o} | {a12} | {max(x['p'] for x in vs):.1e} | {above} |")
    lines += ["", "![spectral radius of the fronts' fixed points](images/front_multipliers.png)", "",
              "| front | 60-swing members | fixed point converged | stable (all multipliers inside the unit "
              "circle) | run settled on it | spectral radius, median (quartiles) | rotation per swing [°] | "
              "ρ(spectral radius, P) |", "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for f, g in c["gaits"].items():
        rp = g["spectral_radius_vs_P"]
        rho_p = "–" if not rp or rp["rho"] is None else f"{rp['rho']:+.2f} (p = {rp['p']:.0e})"
        lines.append(f"| {f} | {g['members']} | {g['converged']} | {g['stable']} | {g['settled']} | "
                     f"{_q(g['spectral_radius'])} | {_q(g['rotation_deg'])} | {rho_p} |")
    lines += ["", "Every fixed point, with its multipliers, is in results/fronts/gaits.json.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.front_gaits", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--members", type=int, default=None, help="only the first N members of each front (a test)")
    parser.add_argument("--seeds", type=int, default=len(EVOLVED_SEEDS), help="evolved runs per arm")
    parser.add_argument("--docs", type=Path, default=DOCS, help="where the figures and optimisers.md go")
    parser.add_argument("--results", type=Path, default=RESULTS, help="where fronts/gaits.json goes")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    groups: dict[str, dict] = {"random": random_group()}
    for name, (p, a) in evolved_arms().items():
        print(f"evolving {name} ...", file=sys.stderr, flush=True)
        groups[name] = evolved_group(p, a, range(args.seeds))
    gait_rows = {}
    for f in FRONTS:
        print(f"front {f} ...", file=sys.stderr, flush=True)
        g, front = front_group(f)
        if args.members is not None:
            g = {k: v[:args.members] for k, v in g.items()}
        groups[f] = g
        gait_rows[f] = gaits(front, np.flatnonzero(g["complete"]))
    res = {"date": time.strftime("%Y-%m-%d"), "evolved_seeds": list(range(args.seeds)),
           "random": f"random_population(default_rng({RANDOM_SEED}), {RANDOM_SIZE}, GenomeBounds())",
           "evolved_arms": {k: list(v) for k, v in evolved_arms().items()}}
    res["compare"] = compare(groups, FRONTS, gait_rows)
    res["fixed_points"] = gait_rows
    res["members"] = {f: {"distance": groups[f]["distance"].tolist(), "efficiency": groups[f]["efficiency"].tolist(),
                          **{v: groups[f][v].tolist() for v in ("P_paper", "P_steady", "P_scaled")}} for f in FRONTS}
    figures(groups, FRONTS, gait_rows, args.docs / "images")
    from brachiate.runs import json_safe

    (args.results / "fronts").mkdir(parents=True, exist_ok=True)
    (args.results / "fronts" / "gaits.json").write_text(json.dumps(json_safe(res), indent=1) + "\n")
    wall = time.perf_counter() - t0
    text = markdown(res, wall)
    write_section(args.docs / "optimisers.md", SECTION, text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
