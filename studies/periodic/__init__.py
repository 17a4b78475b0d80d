"""Periodic gaits of evolved brachiators, their continuation to the gibbon arm, and passive gaits.

    .venv/bin/python -m studies.periodic RUN_DIR [RUN_DIR ...]     # writes docs/periodic_results.md, results/periodic/
    .venv/bin/python -m studies.periodic --markdown                # the .md again from the .json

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

from brachiate import return_map as per
from brachiate.analysis.data import load_run
from brachiate.genome import split, torques
from brachiate.runs import json_safe

ROOT = Path(__file__).resolve().parents[2]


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
            {**fp.to_dict(), "start_distance": float(np.linalg.norm(split(genome).start - fp.state)),
             "found_from_swing": k,
             "last_state_distance": (float(np.linalg.norm(search.states[-1] - fp.state)) if len(search.states)
                                     else None)}
            for fp, k in search.found
        ],
        "gait": gait.to_dict() if gait is not None else None,
    }
    if gait is not None:
        t = time.perf_counter()
        path = per.continuation(torques(genome), gait.state, body=body, settings=settings, to=0.92, steps=45)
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


#: How the table writes a value that is not there: no fixed point, not continued, not lost, never unstable.
MISSING = "—"


def _cell(v, fmt: str = ".4g") -> str:
    """One table cell: a dash for a missing value (None or NaN), yes/no for a flag, else `fmt`."""
    if v is None or (isinstance(v, float) and v != v):
        return MISSING
    if isinstance(v, bool):
        return "yes" if v else "no"
    return format(v, fmt) if isinstance(v, (int, float)) else str(v)


def markdown(rows: list[dict], passive: list[dict]) -> str:
    """The results as Markdown. Each run shows the fixed point its run settles on if there is one, else the
    one nearest its start, so a found fixed point is never written as none; missing values are one dash."""
    lines = [
        "# Periodic gaits: results",
        "",
        "Written by `.venv/bin/python -m studies.periodic " + " ".join(r["run"] for r in rows) + "`.",
        "",
        "| run | best D [m] | swings | periodicity | fixed points found | s* shown (α, θ, ω) | run settles on s* "
        "| last state → s* | max \\|μ\\| | stable | gait D/swing [m] | gait η [m/J] | continued to arm [m] "
        "| lost at [m] | unstable from [m] |",
        "|---|---:|---:|---:|---:|---|---|---:|---:|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        found = r["fixed_points"]
        settled = r["gait"]
        shown = settled or (min(found, key=lambda f: f["start_distance"]) if found else None)
        c = r.get("continuation") or {}
        g = shown or {}
        cells = [
            Path(r["run"]).name, _cell(r["distance"], ".1f"), _cell(r["swings"]), _cell(r["periodicity"], ".3f"),
            _cell(len(found)), ", ".join(f"{v:.4f}" for v in g["fixed_point"]) if shown else MISSING,
            _cell(settled is not None) if shown else MISSING,
            _cell(next((f.get("last_state_distance") for f in found if f["fixed_point"] == g.get("fixed_point")),
                       None), ".3g"),
            _cell(g.get("spectral_radius"), ".3f"), _cell(g.get("stable")), _cell(g.get("distance_per_swing"), ".3f"),
            _cell(g.get("efficiency"), ".3f"), _cell(c.get("reached")), _cell(c.get("lost_at")),
            _cell(c.get("unstable_from")),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    if all(row.split(" | ")[7] == MISSING for row in lines[6:]):  # runs measured before it was: no column
        lines[4] = " | ".join(p for i, p in enumerate(lines[4].split(" | ")) if i != 7)
        lines[5] = "|".join(p for i, p in enumerate(lines[5].split("|")) if i != 8)
        lines[6:] = [" | ".join(p for i, p in enumerate(row.split(" | ")) if i != 7) for row in lines[6:]]
    lines += ["", f"The gait is continued in arm length only where the run settles on it. {MISSING}: none (no "
              "fixed point found, not continued, not lost, never unstable, not measured).",
              "", "## Passive gaits (zero torque)", "",
              "| body | starts | made a swing | converged | fixed points | smallest residual | at (α, θ, ω) |",
              "|---|---:|---:|---:|---:|---:|---|"]
    for p in passive:
        at = ", ".join(f"{v:.5f}" for v in p["smallest_residual_at"]) if p["smallest_residual_at"] else MISSING
        lines.append(f"| {p['name']} | {p['starts']} | {p['swung']} | {p['converged']} | {len(p['fixed_points'])} "
                     f"| {_cell(p['smallest_residual'], '.2g')} | {at} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    docs = ROOT / "docs"
    data = ROOT / "results" / "periodic"
    if sys.argv[1:] == ["--markdown"]:
        doc = json.loads((data / "periodic_results.json").read_text())
        (docs / "periodic_results.md").write_text(markdown(doc["runs"], doc["passive"]))
        return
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
    data.mkdir(parents=True, exist_ok=True)
    (data / "periodic_results.json").write_text(json.dumps(json_safe({"runs": rows, "passive": passive}), indent=1))
    (docs / "periodic_results.md").write_text(markdown(rows, passive))


if __name__ == "__main__":
    main()
