"""Interventions on front gaits, the stability cap, and the gibbon arm's aperiodic near-ceiling members.

    .venv/bin/python -m studies.frontier --interventions       # writes results/frontier/interventions.json

- ``torques``: the most efficient 60-swing members of the ±1 N·m front (TOP), each torque knot vector
  moved in DIRECTIONS random directions (unit vectors in knots scaled by their bound's width) at each
  size of SIZES; for each: the paper's and the steady periodicity, η, the swings, and what
  `brachiate.orbit_periodicity.read_gait` says of the fixed point (found, stable, spectral radius) and of
  the run from the start projected onto it;
- ``projected``: the frontier's most efficient low-periodicity brachiators (the paper's P <= LOW_P):
  their start projected onto their torques' fixed point, and whether η changes;
- ``stability``: every member of the reference fronts read (`read_gait`): η_max among the members whose
  orbit's spectral radius is <= each of RHO_CAPS, at each band (of the members, not of a search);
- ``gibbon``: the gibbon front's members at D >= 0.97 C: their best period, orbit and the lagged
  periodicity that reads a period-k gait.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

TOP = 6
DIRECTIONS = 6
SIZES = (1e-4, 1e-3, 3e-3, 1e-2, 3e-2)
LOW_P = 10.0
RHO_CAPS = (1.0, 0.9, 0.5)


def _read(X, front, log, what: str) -> list[dict]:
    from brachiate.orbit_periodicity import read_gait
    from brachiate.runs import json_safe

    out, t = [], time.perf_counter()
    for j, x in enumerate(X):
        out.append(json_safe(read_gait(x, body=front.body, settings=front.settings).to_dict()))
        if (j + 1) % 50 == 0:
            log(f"    {what}: read {j + 1} of {len(X)} gaits, {time.perf_counter() - t:.0f} s")
    return out


def torque_perturbations(front, log) -> list[dict]:
    import brachiate
    from brachiate.genome import TORQUES

    c = front.columns
    comp = np.flatnonzero(c["complete"])
    top = comp[np.argsort(-c["efficiency"][comp], kind="stable")[:TOP]]
    rng = np.random.default_rng(2026)
    width = (front.bounds.upper - front.bounds.lower)[TORQUES]
    rows, X = [], []
    for i in top:
        for size in (0.0, *SIZES):
            for k in range(DIRECTIONS if size > 0 else 1):
                u = rng.standard_normal(width.size)
                u /= np.linalg.norm(u)
                x = front.X[i].copy()
                x[TORQUES] = np.clip(x[TORQUES] + size * u * width, front.bounds.lower[TORQUES],
                                     front.bounds.upper[TORQUES])
                X.append(x)
                rows.append({"member": int(i), "size": size, "direction": k})
    X = np.array(X)
    m = brachiate.evaluate(X, body=front.body, settings=front.settings)
    reads = _read(X, front, log, "torque perturbations")
    for r, j in zip(rows, range(len(X)), strict=True):
        r.update(efficiency=float(m["efficiency"][j]), distance=float(m["distance"][j]), swings=int(m["swings"][j]),
                 **{f"gait_{k}": v for k, v in reads[j].items()})
    return rows


def projected(frontier_path: Path, front, log) -> list[dict]:
    import pyarrow.parquet as pq

    from brachiate.genome import GENE_NAMES

    if not frontier_path.exists():
        return []
    t = pq.read_table(frontier_path).to_pandas()
    t = t[t["found"] & (t["periodicity"] <= LOW_P)].sort_values("efficiency", ascending=False)
    t = t.drop_duplicates(subset=list(GENE_NAMES)).head(12)
    X = t[list(GENE_NAMES)].to_numpy(float)
    reads = _read(X, front, log, "projected")
    return [{"method": r.method, "measure": r.measure, "seed": int(r.seed), "band": float(r.band),
             "periodicity_cap": float(r.periodicity_cap), "efficiency": float(r.efficiency),
             "periodicity": float(r.periodicity), **{f"gait_{k}": v for k, v in g.items()}}
            for r, g in zip(t.itertuples(), reads, strict=True)]


def stability(front, reads, ceiling: float, bands) -> dict:
    c = front.columns
    rho = np.array([float(r["spectral_radius"]) if r["orbit_converged"] else np.inf for r in reads])
    out = {}
    for b in bands:
        ok = c["distance"] >= b * ceiling
        row = {"none": float(c["efficiency"][ok].max()) if ok.any() else None}
        for cap in RHO_CAPS:
            k = ok & (rho <= cap)
            row[f"rho<={cap:g}"] = float(c["efficiency"][k].max()) if k.any() else None
            row[f"n rho<={cap:g}"] = int(k.sum())
        row["members"] = int(ok.sum())
        out[f"{b:g}"] = row
    return out


def _write(doc: dict, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    path = out / "interventions.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc) + "\n")
    tmp.replace(path)
    return path


def rerun_projected(root: Path, out: Path, log) -> Path:
    """Only the ``projected`` intervention again, from the frontier as it is now (the rest kept)."""
    from brachiate.analysis.fronts import load_front

    from .. import git_commit

    doc = json.loads((out / "interventions.json").read_text())
    paper = load_front(root / "results" / "fronts" / "torque_max_1.parquet")
    t = time.perf_counter()
    doc["projected"] = projected(out / "frontier.parquet", paper, log)
    doc["projected_wall_s"] = time.perf_counter() - t
    doc["projected_command"] = "python -m studies.frontier --interventions --projected-only"
    doc["projected_commit"] = git_commit()
    return _write(doc, out)


def run(root: Path, out: Path, log) -> Path:
    from brachiate.analysis import indicators
    from brachiate.analysis.fronts import load_front

    from .. import git_commit

    t0 = time.perf_counter()
    paper = load_front(root / "results" / "fronts" / "torque_max_1.parquet")
    gibbon = load_front(root / "results" / "fronts" / "gibbon_torque_max_1.parquet")
    doc: dict = {"command": "python -m studies.frontier --interventions", "commit": git_commit()}
    log("  interventions: torque perturbations")
    t = time.perf_counter()
    doc["torques"] = torque_perturbations(paper, log)
    doc["torques_wall_s"] = time.perf_counter() - t
    log("  interventions: the frontier's low-periodicity brachiators projected")
    t = time.perf_counter()
    doc["projected"] = projected(out / "frontier.parquet", paper, log)
    doc["projected_wall_s"] = time.perf_counter() - t
    bands = (0.6, 0.9, 0.97)
    for name, front in (("paper", paper), ("gibbon", gibbon)):
        log(f"  interventions: every member of the {name} front read")
        t = time.perf_counter()
        reads = _read(front.X, front, log, name)
        ceiling = indicators.distance_ceiling(front.body, front.settings)
        doc[f"stability_{name}"] = stability(front, reads, ceiling, bands)
        c = front.columns
        doc[f"members_{name}"] = [{"distance": float(c["distance"][i]), "efficiency": float(c["efficiency"][i]),
                                   "complete": bool(c["complete"][i]), **reads[i]} for i in range(len(front))]
        doc[f"members_{name}_wall_s"] = time.perf_counter() - t
        doc[f"ceiling_{name}"] = ceiling
    doc["wall_s"] = time.perf_counter() - t0
    return _write(doc, out)


def _f(v, fmt=".3g") -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)) or v in ("nan", "inf"):
        return "—" if v in (None, "nan") or (isinstance(v, float) and np.isnan(v)) else "∞"
    return format(v, fmt)


def _num(v) -> float:
    return float(v) if not isinstance(v, str) else float(v)


def tables(doc: dict) -> dict[str, str]:
    """The interventions' tables (Markdown), by section name of docs/periodicity.md."""
    out = {}
    rows = doc["torques"]
    base = {r["member"]: r for r in rows if r["size"] == 0.0}
    lines = ["| knot move (fraction of the bound's width) | gaits | 60 swings | η / η₀ (median, of those) | "
             "paper's P (median) | steady P (median) | fixed point found | stable | run from s* completes | "
             "η from s* / η₀ (median) |", "|" + " --- |" * 10]
    for size in sorted({r["size"] for r in rows}):
        sub = [r for r in rows if r["size"] == size]
        comp = [r for r in sub if r["swings"] == 60]
        ratio = [r["efficiency"] / base[r["member"]]["efficiency"] for r in comp]
        fp = [r for r in sub if r["gait_orbit_converged"]]
        proj = [r for r in fp if r["gait_projected_swings"] == 60]
        pratio = [_num(r["gait_projected_efficiency"]) / base[r["member"]]["efficiency"] for r in proj]
        lines.append(
            f"| {size:g} | {len(sub)} | {len(comp)} | {_f(float(np.median(ratio)) if ratio else None, '.4f')} | "
            f"{_f(float(np.median([_num(r['gait_paper']) for r in comp])) if comp else None)} | "
            f"{_f(float(np.median([_num(r['gait_steady']) for r in comp])) if comp else None)} | "
            f"{len(fp)} | {sum(bool(r['gait_stable']) for r in fp)} | {len(proj)} | "
            f"{_f(float(np.median(pratio)) if pratio else None, '.4f')} |")
    out["interventions-torques"] = "\n".join(lines)

    lines = ["| search | measure | seed | band | cap | η | paper's P | orbit (period) | ρ | run from s*: swings, "
             "P, η |", "|" + " --- |" * 10]
    for r in doc["projected"]:
        lines.append(f"| {r['method']} | {r['measure']} | {r['seed']} | {r['band']:g} C | {r['periodicity_cap']:g} | "
                     f"{r['efficiency']:.3f} | {r['periodicity']:.3g} | "
                     f"{'yes (' + str(r['gait_orbit_period']) + ')' if r['gait_orbit_converged'] else 'none found'} | "
                     f"{_f(r['gait_spectral_radius'])} | "
                     + (f"{r['gait_projected_swings']}, {_f(r['gait_projected_periodicity'])}, "
                        f"{_f(r['gait_projected_efficiency'], '.3f')}" if r["gait_orbit_converged"] else "—") + " |")
    out["interventions-projected"] = "\n".join(lines)

    lines = ["| front | band | members | η_max | η_max, ρ ≤ 1 (members) | ρ ≤ 0.9 | ρ ≤ 0.5 |", "|" + " --- |" * 7]
    for name in ("paper", "gibbon"):
        for band, r in doc[f"stability_{name}"].items():
            lines.append(f"| {name} ±1 N·m | D ≥ {band} C | {r['members']} | {_f(r['none'], '.3f')} | "
                         + " | ".join(f"{_f(r[f'rho<={c:g}'], '.3f')} ({r[f'n rho<={c:g}']})" for c in RHO_CAPS)
                         + " |")
    out["interventions-stability"] = "\n".join(lines)

    members = doc["members_gibbon"]
    c = doc["ceiling_gibbon"]
    near = [m for m in members if m["distance"] >= 0.97 * c]
    lines = ["| gibbon members at D ≥ 0.97 C | count |", "| --- | --- |",
             f"| all | {len(near)} |",
             f"| 60-swing | {sum(m['complete'] for m in near)} |",
             f"| paper's P ≤ 32 | {sum(_num(m['paper']) <= 32 for m in near)} |"]
    for k in range(1, KMAX_SHOWN + 1):
        lines.append(f"| most periodic at lag k = {k} | {sum(m['best_period'] == k for m in near)} |")
    lines += [f"| an orbit of the torques found | {sum(bool(m['orbit_converged']) for m in near)} |",
              f"| of which stable | {sum(bool(m['stable']) for m in near if m['orbit_converged'])} |",
              f"| run follows it within 1e-3 at every swing | {sum(bool(m['follows']) for m in near)} |"]
    bp = [_num(m["best_period_periodicity"]) for m in near]
    pp = [_num(m["paper"]) for m in near]
    lines.append(f"| median paper's P; median periodicity at the best lag | {np.median(pp):.3g}; {np.median(bp):.3g} |")
    out["interventions-gibbon"] = "\n".join(lines)
    return out


KMAX_SHOWN = 4


def figure(doc: dict, out: Path) -> Path:
    """P and η of the torque perturbations against the size of the move, and η of the run from the start
    projected onto the moved torques' fixed point; a colour a gait."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = doc["torques"]
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(13, 3.6), sharex=True)
    for k, member in enumerate(sorted({r["member"] for r in rows})):
        sub = [r for r in rows if r["member"] == member]
        e0 = next(r["efficiency"] for r in sub if r["size"] == 0.0)
        xs = np.array([max(r["size"], 3e-5) for r in sub])
        comp = np.array([r["swings"] == 60 for r in sub])
        p = np.array([_num(r["gait_paper"]) for r in sub])
        e = np.array([r["efficiency"] / e0 for r in sub])
        jitter = xs * (1 + 0.05 * (k - 2.5))
        a.scatter(jitter[comp], p[comp], s=12, color=f"C{k}", label=f"member {member}")
        a.scatter(jitter[~comp], p[~comp], s=12, facecolors="none", edgecolors=f"C{k}")
        b.scatter(jitter[comp], e[comp], s=12, color=f"C{k}")
        b.scatter(jitter[~comp], e[~comp], s=12, facecolors="none", edgecolors=f"C{k}")
        pe = np.array([_num(r["gait_projected_efficiency"]) / e0 for r in sub])
        pc = np.array([r["gait_projected_swings"] == 60 for r in sub])
        c.scatter(jitter[pc], pe[pc], s=12, color=f"C{k}")
        c.scatter(jitter[~pc], pe[~pc], s=12, facecolors="none", edgecolors=f"C{k}")
    for ax in (a, b, c):
        ax.set_xscale("log")
        ax.set_xlabel("knot move / bound width (3e-5: unmoved)")
        ax.grid(alpha=0.3)
    a.set_yscale("log")
    a.set_ylabel("paper's P")
    b.set_ylabel("η / η₀ (η₀: the unmoved gait)")
    c.set_ylabel("η of the run from s* / η₀")
    a.legend(fontsize=7)
    fig.suptitle("filled: 60 swings; open: stopped early; right: the run from the moved torques' fixed point s*",
                 fontsize=9)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
