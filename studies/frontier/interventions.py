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
    out.mkdir(parents=True, exist_ok=True)
    path = out / "interventions.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc) + "\n")
    tmp.replace(path)
    return path
