"""The extended grid's per-run statistics, one row a run, and the pre-registered two-group tests of the trends.

    .venv/bin/python -m studies.study.per_run            # from runs/study/*: results/study/extended/per_run.parquet

A reading of docs/study.md's pre-registration that needs nothing but each run's own tables (no random pool):

- ``emergence_z``: Fisher z of Pearson's r between the generation means of P
  and of D (generations.parquet, one point a generation);
- ``trend_tau``: Kendall's τ of the generation mean of P against the generation;
- ``fig6_z``: Fisher z of Spearman's ρ(P, η) among the last generation's
  distinct 60-swing brachiators with finite η (undefined, NaN, with fewer than 5);
- descriptive columns of the last generation: 60-swing brachiators (all and
  distinct), the longest 60-swing distance, the median P of the distinct
  60-swing ones, distinct genomes, collapsed.

Each arm's emergence and trend statistics are compared with the ``neutral``
control's by the one-sided Brunner-Munzel test the pre-registration names
(scipy.stats.brunnermunzel), and fig6's by the one-sided Wilcoxon
signed-rank test of z > 0. beats_chance's AUC needs the random pool, which
brachiate.analysis (the study's statistics) owns; it is not computed here.
"""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path

import numpy as np
from scipy import stats

from brachiate import runs

ROOT = Path(__file__).resolve().parents[2]
SWEEP_ORDER = ("controls", "random", "paper_arms", "optimisers", "best", "orbitcma", "sensitivity",
               "sensitivity_time", "sensitivity_inversion", "optimisers_10x", "best_10x", "confirm", "confirm_nsga2",
               "orbitcma_10x")


def _z(r: float) -> float:
    return float(np.arctanh(np.clip(r, -0.999999, 0.999999))) if np.isfinite(r) else math.nan


def run_row(folder: Path) -> dict:
    """One run's per-run statistics (docstring)."""
    g = runs.read_table(folder / runs.GENERATIONS).to_pydict()
    p, d = np.asarray(g["mean_periodicity"], float), np.asarray(g["mean_distance"], float)
    ok = np.isfinite(p) & np.isfinite(d)
    const = np.ptp(p[ok]) == 0 or np.ptp(d[ok]) == 0 if ok.any() else True
    r = math.nan if const else float(stats.pearsonr(p[ok], d[ok])[0])
    tau = math.nan if ok.sum() < 3 or np.ptp(p[ok]) == 0 else float(
        stats.kendalltau(np.asarray(g["generation"])[ok], p[ok])[0])
    ind = runs.read_table(folder / runs.INDIVIDUALS)
    gen = np.asarray(ind.column("generation"))
    last = gen == gen.max()
    cols = {k: np.asarray(ind.column(k).to_numpy(zero_copy_only=False))[last]
            for k in ("distance", "efficiency", "periodicity", "stop_reason")}
    genes = np.column_stack([np.asarray(ind.column(c))[last] for c in ind.column_names
                             if c in ("alpha0", "theta0", "omega0") or c[:1] in "AB" and c[1:].isdigit()])
    _, first = np.unique(genes, axis=0, return_index=True)
    distinct = np.zeros(len(genes), dtype=bool)
    distinct[first] = True
    complete = cols["stop_reason"] == "complete"
    dc = distinct & complete
    fin = dc & np.isfinite(cols["efficiency"])
    rho = (float(stats.spearmanr(cols["periodicity"][fin], cols["efficiency"][fin])[0])
           if fin.sum() >= 5 and np.ptp(cols["periodicity"][fin]) > 0 and np.ptp(cols["efficiency"][fin]) > 0
           else math.nan)
    return {
        "emergence_r": r, "emergence_z": _z(r), "trend_tau": tau, "fig6_rho": rho, "fig6_z": _z(rho),
        "complete": int(complete.sum()), "complete_distinct": int(dc.sum()), "distinct_genomes": int(distinct.sum()),
        "longest_complete_m": float(cols["distance"][complete].max()) if complete.any() else 0.0,
        "median_p_complete_distinct": float(np.median(cols["periodicity"][dc])) if dc.any() else math.nan,
        "collapsed": int(np.asarray(g["collapsed"])[-1]),
    }


def collect(out: Path) -> list[dict]:
    rows = []
    for name in SWEEP_ORDER:
        table = out / name / "sweep.parquet"
        if not table.is_file():
            continue
        for s in runs.read_table(table).to_pylist():
            if s["status"] != "finished":
                continue
            grid = {k[5:]: v for k, v in s.items() if k.startswith("grid.") and k != "grid.seed"}
            arm = name if not grid else f"{name}: " + ", ".join(f"{k.split('.')[-1]}={v}" for k, v in grid.items())
            rows.append({"sweep": name, "arm": arm, "seed": int(s["seed"]), "run": s["run"],
                         **run_row(out / name / s["run"])})
    return rows


STORED = ROOT / "results" / "study" / "readings" / "claims_by_run.parquet"


def stored_paper_arms(rerun: list[dict]) -> tuple[list[dict], int, int]:
    """The readings sweep's stored fig5 r of the primary paper arms (±1 N·m, no mutation, seeds 0-29) as
    emergence rows (the same statistic: Pearson r of the generation means), and how many of the paper_arms
    reruns agree with them to 1e-9 out of how many were compared."""
    if not STORED.is_file():
        return [], 0, 0
    rows, stored = [], {}
    for r in runs.read_table(STORED).to_pylist():
        cell = dict(kv.split("=", 1) for kv in r["cell"].split(", "))
        if r["claim"] != "fig5" or cell.get("genome.torque_max") != "1.0" or cell.get("mutation.kind") != "none":
            continue
        seed = int(r["run"].split("-seed")[1].split("-")[0])
        stored[cell["stable_rule"], seed] = r["value"]
        rows.append({"sweep": "readings", "arm": f"readings (stored): stable_rule={cell['stable_rule']}",
                     "seed": seed, "run": r["run"], "emergence_r": r["value"], "emergence_z": _z(r["value"]),
                     "trend_tau": math.nan, "fig6_rho": math.nan, "fig6_z": math.nan, "complete": math.nan,
                     "complete_distinct": math.nan, "distinct_genomes": math.nan, "longest_complete_m": math.nan,
                     "median_p_complete_distinct": math.nan, "collapsed": math.nan})
    compared = [(r, stored.get((r["arm"].split("=")[-1], r["seed"]))) for r in rerun if r["sweep"] == "paper_arms"]
    agree = sum(v is not None and abs(v - r["emergence_r"]) < 1e-9 for r, v in compared)
    return rows, agree, len(compared)


def tests(rows: list[dict], null_arm: str = "controls: objective=neutral") -> list[dict]:
    """Per arm: the medians and the pre-registered one-sided tests (docstring); NaN where undefined."""
    arms = list(dict.fromkeys(r["arm"] for r in rows))
    null = {k: np.array([r[k] for r in rows if r["arm"] == null_arm and np.isfinite(r[k])])
            for k in ("emergence_z", "trend_tau")}
    out = []
    for arm in arms:
        mine = [r for r in rows if r["arm"] == arm]
        row = {"arm": arm, "runs": len(mine)}
        for k in ("emergence_z", "trend_tau"):
            x = np.array([r[k] for r in mine if np.isfinite(r[k])])
            row[f"{k}_median"] = float(np.median(x)) if x.size else math.nan
            row[f"{k}_testable"] = int(x.size)
            p = math.nan
            if arm != null_arm and x.size >= 2 and null[k].size >= 2:
                p = float(stats.brunnermunzel(x, null[k], alternative="greater").pvalue)
            row[f"{k}_p_vs_neutral"] = p
        tau = np.array([r["trend_tau"] for r in mine if np.isfinite(r["trend_tau"])])
        row["trend_positive"] = int((tau > 0).sum())  # the sign test of tau > 0 (the trend's primary test)
        row["trend_sign_p"] = (float(stats.binomtest(int((tau > 0).sum()), int((tau != 0).sum()), 0.5,
                                                     alternative="greater").pvalue) if (tau != 0).any() else math.nan)
        z = np.array([r["fig6_z"] for r in mine if np.isfinite(r["fig6_z"])])
        row["fig6_testable"] = int(z.size)
        row["fig6_rho_of_mean_z"] = float(np.tanh(z.mean())) if z.size else math.nan
        rho = np.array([r["fig6_rho"] for r in mine if np.isfinite(r["fig6_rho"])])
        row["fig6_rho_median"] = float(np.median(rho)) if rho.size else math.nan
        row["fig6_p"] = float(stats.wilcoxon(z, alternative="greater").pvalue) if z.size >= 5 else math.nan
        for k in ("complete_distinct", "longest_complete_m", "median_p_complete_distinct", "distinct_genomes"):
            v = np.array([r[k] for r in mine], float)
            row[f"{k}_median"] = float(np.nanmedian(v)) if np.isfinite(v).any() else math.nan
        c = np.array([r["collapsed"] for r in mine], float)
        row["collapsed"] = int(c.sum()) if np.isfinite(c).all() else math.nan
        out.append(row)
    return out


def markdown(summary: list[dict]) -> str:
    def f(x, nd=2):
        return "–" if not np.isfinite(x) else (f"{x:.{nd}g}" if abs(x) < 0.01 and x != 0 else f"{x:.{nd}f}")

    lines = ["| arm | runs | emergence z, median | p vs neutral | trend τ, median | p vs neutral | τ > 0 (sign p) | "
             "fig6 ρ, median | testable | p (z > 0) | distinct 60-swing, median | longest 60-swing [m], median | "
             "median P of distinct 60-swing, median | collapsed |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        collapsed = "–" if not np.isfinite(s["collapsed"]) else f"{s['collapsed']}/{s['runs']}"
        trend = ("–" if not s["trend_tau_testable"] else
                 f"{s['trend_positive']}/{s['trend_tau_testable']} ({f(s['trend_sign_p'], 2)})")
        lines.append(
            f"| {s['arm']} | {s['runs']} | {f(s['emergence_z_median'])} | {f(s['emergence_z_p_vs_neutral'], 2)} | "
            f"{f(s['trend_tau_median'])} | {f(s['trend_tau_p_vs_neutral'], 2)} | "
            f"{trend} | {f(s['fig6_rho_median'])} | "
            f"{s['fig6_testable']} | {f(s['fig6_p'], 2)} | {f(s['complete_distinct_median'], 0)} | "
            f"{f(s['longest_complete_m_median'], 1)} | {f(s['median_p_complete_distinct_median'])} | "
            f"{collapsed} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "study", help="where the sweeps are")
    args = parser.parse_args()
    warnings.simplefilter("ignore", RuntimeWarning)  # scipy on arms of one or two runs: their p are NaN
    rows = collect(args.out)
    if not rows:
        raise SystemExit(f"{args.out}: no finished run of the extended grid")
    kept = ROOT / "results" / "study" / "extended"
    kept.mkdir(parents=True, exist_ok=True)
    import pyarrow as pa

    runs.write_parquet(kept / "per_run.parquet", pa.Table.from_pylist(rows))
    stored, agree, compared = stored_paper_arms(rows)
    summary = tests(rows + stored)
    print(f"{agree} of {compared} paper_arms reruns reproduce the readings sweep's stored fig5 r")
    (kept / "per_arm.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(markdown(summary))


if __name__ == "__main__":
    main()
