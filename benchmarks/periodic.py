"""Periodic gaits of evolved brachiators, their continuation to the gibbon arm, and passive gaits.

    .venv/bin/python -m benchmarks.periodic RUN_DIR [RUN_DIR ...]     # writes docs/periodic_results.{md,json}

For each run's best brachiator (best.json): every fixed point Newton finds
for its torques (from its start and from its run's grab states), which one
its run settles on, the multipliers, and the paper's periodicity beside the
largest multiplier; then that gait followed from the run's arm length to
0.92 m (the gibbon's). Last, the passive search (zero torque) for both body
presets.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from brachiate.analysis import periodic as per
from brachiate.analysis.data import load_run
from brachiate.runs import json_safe

ROOT = Path(__file__).resolve().parents[1]


def one_run(folder: Path) -> dict:
    run = load_run(folder)
    genome = np.array(run.best["genome"])
    body, settings = run.config.body, run.config.simulation
    search = per.fixed_points_of(genome, body=body, settings=settings)
    gait = search.settled()
    out = {
        "run": str(folder),
        "distance": run.best["measures"]["distance"],
        "swings": run.best["measures"]["swings"],
        "periodicity": run.best["measures"]["periodicity"],
        "fixed_points": [
            {**fp.to_dict(), "start_distance": float(np.linalg.norm(genome[:3] - fp.state)), "found_from_swing": k}
            for fp, k in search.found
        ],
        "gait": gait.to_dict() if gait is not None else None,
    }
    if gait is not None:
        t = time.perf_counter()
        path = per.continuation(genome[3:], gait.state, body=body, settings=settings, to=0.92, steps=45)
        last = path[-1]
        unstable = next((p for p in path if p["converged"] and not p["stable"]), None)
        out["continuation"] = {
            "steps": len(path),
            "reached": path[-1]["arm_length"] if last["converged"] else path[-2]["arm_length"],
            "lost_at": None if last["converged"] else last["arm_length"],
            "unstable_from": None if unstable is None else unstable["arm_length"],
            "seconds": time.perf_counter() - t,
        }
    return out


def markdown(rows: list[dict], passive: list[dict]) -> str:
    lines = [
        "# Periodic gaits: results",
        "",
        "Written by `.venv/bin/python -m benchmarks.periodic " + " ".join(r["run"] for r in rows) + "`.",
        "",
        "| run | best D [m] | swings | periodicity | fixed points found | gait s* (α, θ, ω) | max \\|μ\\| | stable "
        "| gait D/swing [m] | gait η [m/J] | continued to arm [m] | lost at [m] | unstable from [m] |",
        "|---|---:|---:|---:|---:|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        g = r["gait"]
        c = r.get("continuation") or {}
        if g:
            s = ", ".join(f"{v:.4f}" for v in g["fixed_point"])
            gait = (f"{s} | {g['spectral_radius']:.3f} | {g['stable']} | {g['distance_per_swing']:.3f} | "
                    f"{g['efficiency']:.3f}")
        else:
            gait = "none (no period-1 gait) | – | – | – | –"
        lines.append(
            f"| {Path(r['run']).name} | {r['distance']:.1f} | {r['swings']} | {r['periodicity']:.3f} "
            f"| {len(r['fixed_points'])} | {gait} | {c.get('reached', float('nan')):.4g} "
            f"| {c.get('lost_at') if c.get('lost_at') is None else round(c['lost_at'], 4)} "
            f"| {c.get('unstable_from') if c.get('unstable_from') is None else round(c['unstable_from'], 4)} |"
        )
    lines += ["", "## Passive gaits (zero torque)", "",
              "| body | starts | made a swing | converged | fixed points | smallest residual | at (α, θ, ω) |",
              "|---|---:|---:|---:|---:|---:|---|"]
    for p in passive:
        at = ", ".join(f"{v:.5f}" for v in p["smallest_residual_at"]) if p["smallest_residual_at"] else "–"
        lines.append(f"| {p['name']} | {p['starts']} | {p['swung']} | {p['converged']} | {len(p['fixed_points'])} "
                     f"| {p['smallest_residual']:.2g} | {at} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    folders = [Path(a) for a in sys.argv[1:]]
    rows = []
    for f in folders:
        rows.append(one_run(f))
        r = rows[-1]
        g = r["gait"]
        print(f"{f}: {len(r['fixed_points'])} fixed points; gait "
              + (f"max|μ| {g['spectral_radius']:.3f}" if g else "none"), flush=True)
    passive = []
    for name in ("paper", "gibbon"):
        res = per.passive_search(body=name)
        res["name"] = name
        passive.append(res)
        print(f"passive {name}: {res['converged']} converged of {res['swung']} swings, "
              f"smallest residual {res['smallest_residual']:.2g}", flush=True)
    docs = ROOT / "docs"
    (docs / "periodic_results.json").write_text(json.dumps(json_safe({"runs": rows, "passive": passive}), indent=1))
    (docs / "periodic_results.md").write_text(markdown(rows, passive))


if __name__ == "__main__":
    main()
