"""The best brachiators of a frontier table read through their torques' orbits.

    .venv/bin/python -m studies.frontier --reads stability     # results/frontier/stability_reads.json
    .venv/bin/python -m studies.frontier --reads gibbon

For every distinct genome a table (results/frontier/<table>.parquet) names as the best of a (search, seed,
band, cap) point: `brachiate.orbit_periodicity.read_gait` (the best lag k <= 4 and its periodicity, the
steady P, the orbit of that period, its multipliers' spectral radius, whether the run follows it, the run
from the projected start) and, for the stability cap, whether the run ends on the fixed point the cap read
(the last grab state within SETTLED of it: a gait that a perturbation of its start would not end). The
Markdown table has a row a distinct brachiator at the table's highest band.

For the gibbon's table, `components` also reads the grab states of every 60-swing member at D >= 0.97 C of
the gibbon's and the paper body's reference fronts: which of α, θ, ω⁺ the paper's sum Σ‖s_k − s_{k−1}‖
is made of, and the angular velocity at the grab.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

#: A run has settled on a fixed point when its last grab state lies this close to it.
SETTLED = 1e-3


def run(table: Path, out: Path, log) -> Path:
    import pyarrow.parquet as pq

    import brachiate
    from brachiate.analysis.fronts import load_front
    from brachiate.genome import GENE_NAMES
    from brachiate.orbit_periodicity import read_gait
    from brachiate.return_map import last_grab_states, start_orbits
    from brachiate.runs import json_safe

    from .. import git_commit
    from . import ROOT

    t0 = time.perf_counter()
    meta = json.loads(table.with_suffix(".json").read_text())
    front = load_front(ROOT / "results" / "fronts" / f"{meta['front']}.parquet")
    t = pq.read_table(table).to_pandas()
    t = t[t["found"]]
    top = t["band"].max()
    t = t[t["band"] == top]
    X = t[list(GENE_NAMES)].to_numpy(float)
    uniq, inv = np.unique(X, axis=0, return_inverse=True)
    log(f"  reads of {table.name}: {len(uniq)} distinct genomes at D >= {top:g} C")
    reads = [read_gait(x, body=front.body, settings=front.settings).to_dict() for x in uniq]
    last = last_grab_states(uniq, body=front.body, settings=front.settings)
    orbit = start_orbits(uniq, body=front.body, settings=front.settings, bounds=front.bounds, starts=last)
    settled = np.linalg.norm(last - orbit.states, axis=1) <= SETTLED  # NaN (no fixed point): False
    m = brachiate.evaluate(uniq, body=front.body, settings=front.settings)
    rows = []
    for (_, r), j in zip(t.iterrows(), inv.reshape(-1), strict=True):
        rows.append({"method": r["method"], "measure": r["measure"], "start": r.get("start", "front"),
                     "seed": int(r["seed"]), "band": float(r["band"]), "cap": float(r["periodicity_cap"]),
                     "efficiency": float(r["efficiency"]), "paper": float(r["periodicity"]),
                     "capped": float(r["periodicity_measure"]), "swings": int(m["swings"][j]),
                     "last_to_fixed_point": float(np.linalg.norm(last[j] - orbit.states[j])),
                     "settled": bool(settled[j]), "rho_end": float(orbit.spectral_radius[j]),
                     **{f"gait_{k}": v for k, v in reads[j].items()}})
    doc = {"command": f"python -m studies.frontier --reads {table.stem}", "commit": git_commit(),
           "table": table.name, "band": float(top), "genomes": len(uniq), "wall_s": time.perf_counter() - t0,
           "rows": json_safe(rows)}
    if meta["front"].startswith("gibbon"):
        doc["components"] = json_safe([components(n, 0.97) for n in (meta["front"], "torque_max_1")])
        doc["wall_s"] = time.perf_counter() - t0
    path = out / f"{table.stem}_reads.json"
    path.write_text(json.dumps(doc, indent=1) + "\n")
    return path


def components(name: str, band: float) -> dict:
    """The grab states of the 60-swing members of results/fronts/<name>.parquet at D >= band × C: the median
    over members of each component's mean |s_k − s_{k−1}| (k = 1) and |s_k − s_{k−2}| (k = 2), of |ω⁺|,
    of the paper's P and of ω⁺'s share of Σ‖s_k − s_{k−1}‖ (‖·‖ summed by component as |Δα|+|Δθ|+|Δω|)."""
    import brachiate
    from brachiate.analysis.fronts import load_front
    from brachiate.analysis.indicators import distance_ceiling

    from . import ROOT

    f = load_front(ROOT / "results" / "fronts" / f"{name}.parquet")
    c = distance_ceiling(f.body, f.settings)
    rows = np.flatnonzero((f.measures["distance"] >= band * c) & (f.measures["stop_reason"] == "complete"))
    lag1, lag2, omega, share = [], [], [], []
    for i in rows:
        r = brachiate.simulate(f.X[i], body=f.body, settings=f.settings)
        S = np.vstack([f.X[i, :3]] + [[g.alpha, g.theta, g.omega] for g in r.grabs])
        d1, d2 = np.abs(np.diff(S, axis=0)), np.abs(S[2:] - S[:-2])
        lag1.append(d1.mean(axis=0))
        lag2.append(d2.mean(axis=0))
        omega.append(np.median(np.abs(S[1:, 2])))
        share.append(d1[:, 2].sum() / d1.sum())
    med = np.median
    return {"front": name, "band": band, "members": int(rows.size), "arm_length": f.body.arm_length,
            "lag1": med(np.array(lag1), axis=0).tolist(), "lag2": med(np.array(lag2), axis=0).tolist(),
            "omega_grab": float(med(omega)), "omega_share": float(med(share)),
            "paper": float(med(f.measures["periodicity"][rows])),
            "efficiency_max": float(f.measures["efficiency"][rows].max())}


def components_markdown(doc: dict) -> str:
    lines = ["| front (60-swing, D ≥ 0.97 C) | members | median paper's P | median mean \\|Δα\\|, \\|Δθ\\|, "
             "\\|Δω⁺\\| a swing (lag 1) | the same at lag 2 | ω⁺'s share of the sum | median \\|ω⁺\\| at the "
             "grab [rad/s] | η_max |", "|" + " --- |" * 8]
    for c in doc.get("components", []):
        lines.append(f"| {c['front']} (L = {c['arm_length']:g} m) | {c['members']} | {_f(c['paper'])} | "
                     + ", ".join(f"{v:.4f}" for v in c["lag1"]) + " | " + ", ".join(f"{v:.4f}" for v in c["lag2"])
                     + f" | {c['omega_share']:.2f} | {c['omega_grab']:.3f} | {c['efficiency_max']:.3f} |")
    return "\n".join(lines)


def _f(v, nd=3) -> str:
    v = float(v)
    if not math.isfinite(v):
        return "—"
    return f"{v:.{nd}g}" if abs(v) < 1e4 else f"{v:.2e}"


def markdown(doc: dict) -> str:
    """A row a distinct brachiator at the table's highest band, with the (seed: caps) points it is the best of."""
    lines = ["| search | best at (seed: caps) | η | paper's P | steady P | best lag k (its periodicity) "
             "| orbit (period) | ρ | stable | run within 1e-3 of it (fraction) "
             "| ends on the capped fixed point (its ρ) | run from s*: swings, η |", "|" + " --- |" * 12]
    groups: dict = {}
    for r in doc["rows"]:
        key = (r["method"], r["start"], float(r["efficiency"]), float(r["gait_paper"]))
        groups.setdefault(key, []).append(r)
    for key in sorted(groups, key=lambda k: (k[0], k[1], -k[2])):
        rs = groups[key]
        r = rs[0]
        seeds: dict = {}
        for q in rs:
            cap = float(q["cap"])
            seeds.setdefault(q["seed"], []).append("none" if not math.isfinite(cap) else f"{cap:g}")
        at = "; ".join(f"{s}: {', '.join(c)}" for s, c in sorted(seeds.items()))
        search = r["method"] if r["start"] == "front" else f"{r['method']}, {r['start']} start"
        orbit = f"yes ({r['gait_orbit_period']})" if r["gait_orbit_converged"] else "no"
        lines.append(
            f"| {search} | {at} | {float(r['efficiency']):.3f} | {_f(r['gait_paper'])} | {_f(r['gait_steady'])} | "
            f"{r['gait_best_period']} ({_f(r['gait_best_period_periodicity'])}) | {orbit} | "
            f"{_f(r['gait_spectral_radius'])} | {'yes' if r['gait_stable'] else 'no'} | "
            f"{_f(r['gait_within'], 2)} | {'yes' if r['settled'] else 'no'} ({_f(r['rho_end'])}) | "
            f"{r['gait_projected_swings']}, {_f(r['gait_projected_efficiency'])} |")
    return "\n".join(lines)
