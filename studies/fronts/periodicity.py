"""The paper's claim at the front: periodicity of the stored fronts' members against a random population."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import brachiate
from brachiate.analysis import indicators
from brachiate.analysis.fronts import load_front
from brachiate.docsection import write_section
from brachiate.evolution.problem import normalise
from brachiate.genome import GenomeBounds, random_population

from .parts import FRONTS, name_of

RANDOM_SEED = 2026  # the random first-generation population of the periodicity study
RANDOM_SIZE = 1000


def _corr(x, y) -> dict:
    from brachiate.analysis.stats import correlate

    c = correlate(x, y)
    return {"n": c.n, "excluded": c.excluded, "spearman": c.spearman, "spearman_p": c.spearman_p}


def _periodicity(p) -> dict:
    p = np.asarray(p, float)
    f = p[np.isfinite(p)]
    return {
        "n": int(p.size),
        "inf": int(np.isposinf(p).sum()),
        "median": float(np.median(f)) if f.size else None,
        "quartiles": [float(q) for q in np.percentile(f, [25, 75])] if f.size else None,
        "max": float(f.max()) if f.size else None,
    }


def _front_rows(c: dict, ceiling: float, random_p: np.ndarray) -> dict:
    """Periodicity along one front: overall, of its 60-swing members, at its three ends, and against D and η."""
    d, e, p, comp = c["distance"], c["efficiency"], c["periodicity"], c["complete"]
    knee_score = np.prod(normalise(d, e, ceiling), axis=1)  # the member dominating the largest rectangle from (0, 0)
    points = {}
    for label, i in (
        ("longest", int(np.lexsort((-e, -d))[0])),
        ("most_efficient_complete", int(np.flatnonzero(comp)[np.argmax(e[comp])]) if comp.any() else None),
        ("knee", int(np.argmax(knee_score))),
    ):
        if i is not None:
            points[label] = {"distance": float(d[i]), "efficiency": float(e[i]), "periodicity": float(p[i]),
                             "complete": bool(comp[i]),
                             "periodicity_rank": int((p > p[i]).sum()) + 1}
    med = _periodicity(p[comp])["median"]
    return {
        "members": int(d.size),
        "complete": int(comp.sum()),
        "periodicity_all": _periodicity(p),
        "periodicity_complete": _periodicity(p[comp]),
        "periodicity_not_complete": _periodicity(p[~comp]),
        "points": points,
        # along a front D and η are in opposite order, so these two are each other's negatives
        "spearman_complete_periodicity_distance": _corr(p[comp], d[comp]),
        "spearman_complete_periodicity_efficiency": _corr(p[comp], e[comp]),
        "spearman_complete_periodicity_knee_score": _corr(p[comp], knee_score[comp]),
        "random_movers_above_complete_median": float(np.mean(random_p > med)) if med is not None else None,
    }


def periodicity_study(out: Path, images: Path, doc: Path) -> dict:
    """The paper's claim at the front: periodicity of the stored fronts' members against a random population.

    Writes docs/images/front_periodicity.png (200 dpi) and .svg, and
    results/fronts/periodicity.json with the numbers quoted in docs/optimisers.md.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    bounds = GenomeBounds()
    Xr = random_population(np.random.default_rng(RANDOM_SEED), RANDOM_SIZE, bounds)
    mr = brachiate.evaluate(Xr)
    paper_ceiling = indicators.distance_ceiling("paper")
    pos = mr["distance"] > 0
    comp_r = mr["stop_reason"] == "complete"
    rows: dict = {
        "random": {
            "population": f"random_population(default_rng({RANDOM_SEED}), {RANDOM_SIZE}, GenomeBounds()), paper body",
            "movers": int(pos.sum()),
            "complete": int(comp_r.sum()),
            "periodicity_movers": _periodicity(mr["periodicity"][pos]),
            "periodicity_complete": _periodicity(mr["periodicity"][comp_r]),
            "spearman_movers_periodicity_distance": _corr(mr["periodicity"][pos], mr["distance"][pos]),
            "spearman_movers_periodicity_efficiency": _corr(mr["periodicity"][pos], mr["efficiency"][pos]),
            "longest": float(mr["distance"].max()),
            "most_efficient": float(mr["efficiency"][pos].max()),
        }
    }
    fronts = []
    for body, t in FRONTS:
        name = name_of(body, t)
        f = load_front(out / f"{name}.parquet")
        ceiling = indicators.distance_ceiling(f.body, f.settings)
        fronts.append((name, body, t, f.columns, ceiling))
        rows[name] = _front_rows(f.columns, ceiling, mr["periodicity"][pos])

    fig = Figure(figsize=(11, 4.8), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    style = {"torque_max_1": ("C0", "o"), "torque_max_2": ("C1", "s"), "gibbon_torque_max_1": ("C2", "^")}
    finite_p = np.concatenate([c["periodicity"] for *_, c, _ in fronts] + [mr["periodicity"][pos]])
    finite_p = finite_p[np.isfinite(finite_p)]
    ptop = finite_p.max() * 2.0
    finite_e = np.concatenate([c["efficiency"] for *_, c, _ in fronts] + [mr["efficiency"][pos]])
    etop = finite_e[np.isfinite(finite_e)].max() * 2.0

    def edge(v, top):
        v = np.asarray(v, float)
        return np.where(np.isposinf(v), top, v)

    label_r = f"random first generation (paper body, ±1 N·m): the {int(pos.sum())} of {RANDOM_SIZE} with D > 0"
    kw_r = {"s": 6, "color": "0.6", "zorder": 1}
    axes[0].scatter(mr["distance"][pos] / paper_ceiling, edge(mr["periodicity"][pos], ptop), label=label_r, **kw_r)
    axes[1].scatter(edge(mr["efficiency"][pos], etop), edge(mr["periodicity"][pos], ptop), **kw_r)
    for name, body, t, c, ceiling in fronts:
        color, marker = style[name]
        comp = c["complete"]
        label = f"front, {body} body, ±{t:g} N·m: {len(comp)} members, {int(comp.sum())} of 60 swings (filled)"
        for sel, fc in ((comp, color), (~comp, "none")):
            kw = {"s": 16, "marker": marker, "edgecolors": color, "facecolors": fc, "linewidths": 0.8, "zorder": 3}
            axes[0].scatter(c["distance"][sel] / ceiling, edge(c["periodicity"][sel], ptop),
                            label=label if fc != "none" else None, **kw)
            axes[1].scatter(edge(c["efficiency"][sel], etop), edge(c["periodicity"][sel], ptop), **kw)
    axes[0].set_xlabel("distance D / ceiling 2 L × 60 (164.4 m paper body, 110.4 m gibbon)")
    axes[1].set_xlabel("efficiency η [m/J] (log)")
    axes[1].set_xscale("log")
    axes[0].set_ylabel("periodicity P (log)")
    for ax in axes:
        ax.set_yscale("log")
        ax.grid(True, which="major", alpha=0.3)
    n_inf = int(sum(np.isposinf(c["periodicity"]).sum() for *_, c, _ in fronts) + np.isposinf(mr["periodicity"]).sum())
    e_inf = int(sum(np.isposinf(c["efficiency"]).sum() for *_, c, _ in fronts)
                + np.isposinf(mr["efficiency"][pos]).sum())
    axes[1].set_title(f"+∞ drawn at the edge: {n_inf} periodicities, {e_inf} efficiencies", fontsize=8)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Periodicity at the reference fronts and in a random first generation", fontsize=11)
    images.mkdir(parents=True, exist_ok=True)
    fig.savefig(images / "front_periodicity.png", dpi=200)
    fig.savefig(images / "front_periodicity.svg", metadata={"Date": None})
    (out / "periodicity.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(json.dumps(rows, indent=1))
    write_section(doc, "front-periodicity", "\n" + periodicity_table(rows), missing="skip")
    return rows


def _p(s: dict | None) -> str:
    """A periodicity summary: median (quartiles), min–max."""
    if not s or not s.get("n"):
        return "–"
    q = s["quartiles"]
    return f"{s['median']:.3g} ({q[0]:.3g}–{q[1]:.3g}), max {s['max']:.4g}"


def _rho(c: dict) -> str:
    return "–" if c.get("spearman") is None else f"{c['spearman']:+.2f} (p = {c['spearman_p']:.1g}, n = {c['n']})"


def periodicity_table(rows: dict) -> str:
    """The table of docs/optimisers.md's "Periodicity at the front", from periodicity.json's rows."""
    names = [n for n in ("torque_max_1", "torque_max_2", "gibbon_torque_max_1") if n in rows]
    r = rows["random"]
    head = ["", "random first generation"] + [{"torque_max_1": "front ±1 N·m", "torque_max_2": "front ±2 N·m",
                                                "gibbon_torque_max_1": "gibbon front ±1 N·m"}[n] for n in names]

    def point(n, key):
        pt = rows[n]["points"].get(key)
        if pt is None:
            return "–"
        return (f"{pt['periodicity']:.3g} at {pt['distance']:.1f} m, {pt['efficiency']:.2f} m/J "
                f"({pt['periodicity_rank']} of {rows[n]['members']})")

    body = [
        ["brachiators (60-swing)", f"{r['movers']} with D > 0 ({r['complete']})"]
        + [f"{rows[n]['members']} ({rows[n]['complete']})" for n in names],
        ["P of the 60-swing ones: median (quartiles), max", _p(r["periodicity_complete"])]
        + [_p(rows[n]["periodicity_complete"]) for n in names],
        ["P of the others", _p(r["periodicity_movers"]) + " (all movers)"]
        + [_p(rows[n]["periodicity_not_complete"]) for n in names],
        ["Spearman ρ of P with D, 60-swing ones", _rho(r["spearman_movers_periodicity_distance"]) + " (all movers)"]
        + [_rho(rows[n]["spearman_complete_periodicity_distance"]) for n in names],
        ["P of the longest member (its rank)", f"longest {r['longest']:.1f} m"]
        + [point(n, "longest") for n in names],
        ["P of the most efficient 60-swing member (its rank)", f"most efficient {r['most_efficient']:.2f} m/J"]
        + [point(n, "most_efficient_complete") for n in names],
        ["random movers above the 60-swing members' median P", ""]
        + [f"{rows[n]['random_movers_above_complete_median']:.1%}" for n in names],
    ]
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return ("Written by `python -m studies.fronts --figure` from results/fronts/periodicity.json. Along a front "
            "D and η are in opposite order, so the ρ of P with η is the negative of the ρ with D.\n\n"
            + "\n".join(lines) + "\n")
