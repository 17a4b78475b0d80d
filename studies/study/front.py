"""The front, distance-matched (docs/study.md, "The front, distance-matched"): the reference front's members
against random 60-swing brachiators and evolved ones of the same distance band, and the front gaits'
stability against their efficiency, stated plainly; into results/study/front/ and docs/study.md.

    .venv/bin/python -m studies.study.front                          # the ±1 N·m front against the pool
    .venv/bin/python -m studies.study.front --evolved runs/study/readings --pool 20000

Reads results/fronts/gaits.json (the front members' distance, efficiency and periodicities, and the fixed
points of their gaits with their multipliers) and draws the random pool as beats_chance does
(`brachiate.analysis.study.null_pool`, extended toward the front's distances by subset simulation).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from brachiate.docsection import write_section

ROOT = Path(__file__).resolve().parents[2]
SECTION = "study-front"
BANDS = (0, 40, 60, 80, 100, 120, 140, 160, 170)


def _evolved(folder: Path) -> dict[str, np.ndarray]:
    from brachiate.analysis.claims import Context
    from brachiate.analysis.data import load_run
    from brachiate.analysis.study import read_sweep_runs

    d, p = [], []
    for name in read_sweep_runs(folder).finished:
        run = load_run(folder / name)
        rows = Context(run).distinct_complete()
        d.append(run.individuals["distance"][rows])
        p.append(run.individuals["periodicity"][rows])
    return {"distance": np.concatenate(d), "periodicity": np.concatenate(p)}


def bands(groups: dict[str, dict[str, np.ndarray]]) -> list[dict]:
    """Per distance band: each group's count and median P."""
    out = []
    for lo, hi in zip(BANDS[:-1], BANDS[1:], strict=True):
        row = {"band": f"{lo}-{hi} m"}
        for name, g in groups.items():
            m = (g["distance"] >= lo) & (g["distance"] < hi) & np.isfinite(g["periodicity"])
            row[f"{name}_n"] = int(m.sum())
            row[f"{name}_median_P"] = float(np.median(g["periodicity"][m])) if m.any() else float("nan")
        out.append(row)
    return out


def stability(fixed_points: list[dict]) -> dict:
    """The front gaits' stability against efficiency: stable shares overall and among the most efficient."""
    fp = [f for f in fixed_points if f.get("converged")]
    eta = np.array([f["efficiency"] for f in fp], float)
    stable = np.array([bool(f["stable"]) for f in fp])
    radius = np.array([f["spectral_radius"] for f in fp], float)
    order = np.argsort(-eta)
    top = {n: int(stable[order[:n]].sum()) for n in (10, 30, 61) if n <= len(fp)}
    best = order[0] if len(fp) else None
    return {"gaits": len(fp), "stable": int(stable.sum()), "stable_among_most_efficient": top,
            "most_efficient": None if best is None else {"efficiency": float(eta[best]), "spectral_radius":
                                                         float(radius[best]), "stable": bool(stable[best])},
            "spearman_eta_radius": _spearman(eta, radius)}


def _spearman(x, y) -> float:
    from brachiate.analysis.stats import spearman

    return spearman(x, y)


def main() -> None:
    from brachiate.analysis.stats import matched_auc
    from brachiate.analysis.study import null_pool
    from brachiate.evolution.config import preset

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pool", type=int, default=20_000)
    parser.add_argument("--evolved", type=Path, action="append", default=[], help="sweeps whose last generations' "
                        "distinct 60-swing brachiators are the evolved group (repeatable)")
    parser.add_argument("--no-doc", action="store_true")
    parser.add_argument("--doc-only", action="store_true", help="rewrite the section from front.json, run nothing")
    args = parser.parse_args()
    if args.doc_only:
        rewrite_doc()
        return
    t0 = time.perf_counter()
    gaits = json.loads((ROOT / "results" / "fronts" / "gaits.json").read_text())
    m = gaits["members"]["torque_max_1"]
    front = {"distance": np.asarray(m["distance"], float), "periodicity": np.asarray(m["P_paper"], float)}
    pool = null_pool(preset("paper"), samples=args.pool, cover=float(front["distance"].max()) + 2.5)
    groups = {"front": front, "random": pool}
    if args.evolved:
        parts = [_evolved(f) for f in args.evolved]
        groups["evolved"] = {k: np.concatenate([p[k] for p in parts]) for k in ("distance", "periodicity")}
    table = bands(groups)
    auc, matched = matched_auc(front["periodicity"], front["distance"], pool["periodicity"], pool["distance"])
    stab = stability(gaits["fixed_points"]["torque_max_1"])
    out = ROOT / "results" / "study" / "front"
    out.mkdir(parents=True, exist_ok=True)
    wall = time.perf_counter() - t0
    doc = {"command": ("python -m studies.study.front " + " ".join(f"--evolved {e}" for e in args.evolved)).strip(),
           "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "wall_s": round(wall, 1),
           "groups": names_of(groups), "pool": int(pool["distance"].size),
           "pool_longest": float(pool["distance"].max()),
           "bands": table, "front_vs_random_auc": auc, "front_members_matched": matched,
           "front_members": int(front["distance"].size), "stability": stab}
    (out / "front.json").write_text(json.dumps(doc, indent=1) + "\n")
    lines = doc_lines(doc)
    if not args.no_doc:
        write_section(ROOT / "docs" / "study.md", SECTION, "\n".join(lines), missing="error")
    print("\n".join(lines))


def names_of(groups: dict) -> list[str]:
    return list(groups)


def doc_lines(doc: dict) -> list[str]:
    """docs/study.md's section from front.json's content."""
    names = doc.get("groups") or [k[:-2] for k in doc["bands"][0] if k.endswith("_n")]
    lines = ["", f"Written by `{doc['command']}` ({doc['written'][:10]}, {doc['wall_s']:.0f} s); "
             "results/study/front/front.json. Front: the ±1 N·m reference front's members (results/fronts); "
             f"random: {doc['pool']} random 60-swing brachiators, the longest {doc['pool_longest']:.1f} m. "
             "Median P (count) per distance band:", "",
             "| band | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for r in doc["bands"]:
        lines.append(f"| {r['band']} | " + " | ".join(
            f"{r[f'{n}_median_P']:.1f} ({r[f'{n}_n']})" if r[f"{n}_n"] else "— (0)" for n in names) + " |")
    stab, m = doc["stability"], doc["front_members_matched"]
    mt = stab["most_efficient"]
    if m:
        lines += ["", f"Distance-matched (20 random within ±2.5 m each), {m} of {doc['front_members']} front members "
                  f"have random matches; their AUC against them is {doc['front_vs_random_auc']:.2f} (0.5: no more "
                  "periodic than random brachiators of the same distance). Members beyond the pool's reach are not "
                  "compared."]
    else:
        lines += ["", f"None of the {doc['front_members']} front members has 20 random matches within ±2.5 m: "
                  "the front's members lie either below the shortest random 60-swing brachiator (the "
                  "efficiency experts, a few metres) or beyond the longest one, even with the pool extended by "
                  "subset simulation; whether the front is more periodic than chance at its own distance cannot "
                  "be measured this way, and the comparison of the front with random brachiators in "
                  "docs/optimisers.md is not distance-matched."]
    lines += ["", f"Stability: {stab['stable']} of {stab['gaits']} front gaits' fixed points are stable; among "
              "the most efficient " + ", ".join(f"{n}: {k} stable" for n, k in
                                                stab["stable_among_most_efficient"].items())
              + f". The most efficient ({mt['efficiency']:.2f} m/J) has spectral radius "
              f"{mt['spectral_radius']:.2f} ({'stable' if mt['stable'] else 'unstable'}); Spearman ρ(η, |λ|max) "
              f"= {stab['spearman_eta_radius']:.2f} (the more efficient, the less stable).", ""]
    return lines


def rewrite_doc() -> None:
    """The section again from results/study/front/front.json, nothing recomputed."""
    doc = json.loads((ROOT / "results" / "study" / "front" / "front.json").read_text())
    write_section(ROOT / "docs" / "study.md", SECTION, "\n".join(doc_lines(doc)), missing="error")


if __name__ == "__main__":
    main()
