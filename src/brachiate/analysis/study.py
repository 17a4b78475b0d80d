"""A sweep's robustness study: which readings of the paper reproduce which of its claims, and how often.

`write_study(sweep_dir)` reads every finished run of a sweep (its
``sweep.parquet`` names them, with their grid values), measures each claim
on each run, and writes ``SWEEP_DIR/study/``:

- ``claims_by_run.parquet``: run, cell (the grid values but the seed), claim,
  value, holds;
- ``claims_by_cell.parquet``: cell, claim, runs, holds, rate, and the Wilson
  95% interval of the rate over the cell's seeds (statsmodels);
- ``effects.parquet``: for each grid factor and claim, each pair of the
  factor's levels compared by Fisher's exact test on the pooled hold counts
  (scipy), the p-values Holm-corrected over the whole table (statsmodels);
- ``emergence.parquet``: per cell, the per-run correlations of fig. 5 (all
  brachiators and movers only) combined across seeds by Fisher's z;
- ``study.md`` and ``study.html``: all of it, and the runs that failed or
  did not finish, by name.

The claims and their null models are stated in docs/study.md. Each run is
one independent sample (its seed); the statistics across runs treat them so,
and nothing here assumes the generations of one run independent.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from .. import runs
from ..genome import GENE_NAMES, random_population
from ..periodicity import variants
from ..simulation import evaluate
from .claims import SHOWCASE, periodic_long_fraction
from .data import RunData, load_run
from .stats import block_bootstrap_ci

STUDY = "study"
#: Claims measured on every run: key -> what it reads (docs/study.md says why each threshold).
CLAIMS = {
    "fig3": "first generation's failure fraction within [0.35, 0.65]",
    "fig4": "≥ 90% of the most periodic quarter of the last generation reach half the longest distance",
    "fig5": "r(mean distance, mean periodicity) over generations ≥ 0.7",
    "fig5_movers": "fig5 over movers (D > 0) only: r ≥ 0.7 and its block-bootstrap 95% interval above 0",
    "trend": "Kendall τ of mean periodicity (movers) against generation > 0, block-bootstrap 95% interval above 0",
    "fig6": "r(periodicity, efficiency) in the last generation ≥ 0.7 (finite pairs)",
    "fig6_steady": "fig6 with the steady periodicity (last 20 swings)",
    "fig6_scaled": "fig6 with the scaled periodicity (each coordinate over its bound width)",
    "fig2": f"a 60-swing brachiator of the last generation with D ≥ {SHOWCASE[0]:.0f} m and η ≥ {SHOWCASE[1]} m/J",
    "improves": "the last generation's longest 60-swing distance exceeds the first generation's by ≥ 10%",
    "not_collapsed": "the last generation has not collapsed (≥ 3 brachiators reach half its longest distance)",
    "beats_chance": "the last generation's 60-swing brachiators are more periodic than distance-matched random "
                    "60-swing brachiators (one-sided Mann-Whitney p < 0.05)",
}
STRONG = 0.7
#: Random first-generation brachiators drawn for the null model of `beats_chance`, per distinct model.
NULL_SAMPLES = 20_000


class StudyError(ValueError):
    """A folder that is not a sweep, or a sweep with nothing to study."""


@dataclass(frozen=True)
class SweepRuns:
    """A sweep's runs: the finished ones by name with their cell, and those that are not."""

    folder: Path
    factors: list[str]  # grid keys, the seed excluded
    finished: dict[str, dict]  # run name -> its grid values (strings)
    failed: dict[str, str]  # run name -> status and error


def read_sweep_runs(folder: str | Path) -> SweepRuns:
    folder = Path(folder)
    table_path = folder / "sweep.parquet"
    if not folder.is_dir():
        raise StudyError(f"{folder}: no such folder")
    if not table_path.is_file():
        raise StudyError(f"{folder}: not a sweep folder (no sweep.parquet; run `brachiate sweep` into it)")
    try:
        rows = runs.read_table(table_path).to_pylist()
    except (OSError, pa.ArrowException) as e:
        raise StudyError(f"{table_path}: unreadable ({runs.one_line(str(e))})") from None
    if not rows or "run" not in rows[0] or "status" not in rows[0]:
        raise StudyError(f"{table_path}: not a sweep table (no run and status columns)")
    grid = [k for k in rows[0] if k.startswith("grid.")]
    factors = [k[5:] for k in grid if k != "grid.seed"]
    finished, failed = {}, {}
    for r in rows:
        if r["status"] == "finished" and (folder / r["run"] / runs.BEST).is_file():
            finished[r["run"]] = {k[5:]: r[k] for k in grid}
        else:
            failed[r["run"]] = f"{r['status']}{': ' + r['error'] if r.get('error') else ''}"
    if not finished:
        raise StudyError(f"{folder}: no finished run to study ({len(failed)} failed or unfinished)")
    return SweepRuns(folder, factors, finished, failed)


def cell_of(values: dict, factors: list[str]) -> str:
    """A cell's name: its grid values but the seed, ``key=value`` joined by commas ("all" with no factor)."""
    return ", ".join(f"{k}={values[k]}" for k in factors) or "all"


# --- the claims of one run ------------------------------------------------------------------------------


def _generation_means(run: RunData, movers: bool) -> tuple[np.ndarray, np.ndarray]:
    d, p, g = run.individuals["distance"], run.individuals["periodicity"], run.individuals["generation"]
    md, mp = [], []
    for k in range(run.last_generation + 1):
        rows = (g == k) & ((d > 0) if movers else True) & np.isfinite(p)
        md.append(d[rows].mean() if rows.any() else np.nan)
        mp.append(p[rows].mean() if rows.any() else np.nan)
    return np.asarray(md), np.asarray(mp)


def _pearson(x, y) -> float:
    """Pearson's r of the finite pairs (NaN for fewer than 3, or a constant series)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return float("nan")
    xc, yc = x[ok] - x[ok].mean(), y[ok] - y[ok].mean()
    den = math.sqrt(float((xc * xc).sum() * (yc * yc).sum()))
    return float((xc * yc).sum() / den) if den > 0 else float("nan")


def _kendall(x, y) -> float:
    from scipy import stats

    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(y[ok]) == 0:
        return float("nan")
    return float(stats.kendalltau(x[ok], y[ok]).statistic)


def null_pool(config, *, samples: int = NULL_SAMPLES, seed: int = 0) -> dict[str, np.ndarray]:
    """Random first-generation brachiators (the run's own first-population distribution) that complete
    60 swings: their distance and periodicity. The null model of `beats_chance`: what survivorship alone
    gives, with no evolution."""
    X = random_population(np.random.default_rng(seed), samples, config.genome)
    m = evaluate(X, body=config.body, settings=config.simulation)
    ok = m["stop_reason"] == "complete"
    return {"distance": m["distance"][ok], "periodicity": m["periodicity"][ok]}


def beats_chance(run: RunData, pool: dict[str, np.ndarray]) -> tuple[float, bool]:
    """One-sided Mann-Whitney p of 'evolved 60-swing brachiators are more periodic than random ones of the
    same distance'; each evolved one is matched with the random 60-swing brachiator nearest in distance."""
    from scipy import stats

    last = run.generation(-1)
    ok = last["stop_reason"] == "complete"
    if ok.sum() < 3 or pool["distance"].size < 3:
        return float("nan"), False
    order = np.argsort(pool["distance"], kind="stable")
    pd_, pp = pool["distance"][order], pool["periodicity"][order]
    d = last["distance"][ok]
    j = np.clip(np.searchsorted(pd_, d), 1, pd_.size - 1)
    j = np.where(np.abs(pd_[j - 1] - d) <= np.abs(pd_[j] - d), j - 1, j)
    p = stats.mannwhitneyu(last["periodicity"][ok], pp[j], alternative="greater").pvalue
    return float(p), bool(p < 0.05)


def run_claims(run: RunData, pool: dict[str, np.ndarray] | None = None) -> dict[str, tuple[float, bool]]:
    """Every claim of `CLAIMS` on one run: its measured value and whether it holds."""
    out: dict[str, tuple[float, bool]] = {}
    g0, last = run.generation(0), run.generation(-1)
    fail = float(np.mean(g0["distance"] == 0))
    out["fig3"] = (fail, 0.35 <= fail <= 0.65)
    plong = periodic_long_fraction(run)
    out["fig4"] = (plong, plong >= 0.9)
    gen = run.generations
    r5 = _pearson(gen["mean_distance"], gen["mean_periodicity"])
    out["fig5"] = (r5, bool(np.isfinite(r5) and r5 >= STRONG))
    md, mp = _generation_means(run, movers=True)
    r5m = _pearson(md, mp)
    lo5, _ = block_bootstrap_ci(md, mp, _pearson)
    out["fig5_movers"] = (r5m, bool(np.isfinite(r5m) and r5m >= STRONG and lo5 > 0))
    g = np.arange(md.size, dtype=float)
    tau = _kendall(g, mp)
    lo_t, _ = block_bootstrap_ci(g, mp, _kendall)
    out["trend"] = (tau, bool(np.isfinite(tau) and tau > 0 and lo_t > 0))
    r6 = _pearson(last["periodicity"], last["efficiency"])
    out["fig6"] = (r6, bool(np.isfinite(r6) and r6 >= STRONG))
    movers = last["distance"] > 0
    if movers.sum() >= 3:
        X = np.column_stack([last[name] for name in GENE_NAMES])[movers]
        v = variants(X, body=run.config.body, settings=run.config.simulation)
        for key, name in (("fig6_steady", "steady"), ("fig6_scaled", "scaled")):
            r = _pearson(v[name], last["efficiency"][movers])
            out[key] = (r, bool(np.isfinite(r) and r >= STRONG))
    else:
        out["fig6_steady"] = out["fig6_scaled"] = (float("nan"), False)
    complete = last["stop_reason"] == "complete"
    ok = complete & (last["distance"] >= SHOWCASE[0]) & (last["efficiency"] >= SHOWCASE[1])
    best = float(last["distance"][complete].max()) if complete.any() else 0.0
    out["fig2"] = (best, bool(ok.any()))
    first_complete = g0["stop_reason"] == "complete"
    first = float(g0["distance"][first_complete].max()) if first_complete.any() else 0.0
    out["improves"] = (best - first, best >= 1.1 * first and best > 0)
    d = last["distance"]
    reach = int((d >= 0.5 * d.max()).sum()) if d.size and d.max() > 0 else 0
    out["not_collapsed"] = (float(reach), reach >= 3)
    out["beats_chance"] = beats_chance(run, pool) if pool is not None else (float("nan"), False)
    return out




# --- across runs ----------------------------------------------------------------------------------------


def wilson(holds: int, n: int) -> tuple[float, float]:
    """The Wilson score 95% interval of a rate `holds`/`n` (statsmodels)."""
    from statsmodels.stats.proportion import proportion_confint

    if n == 0:
        return float("nan"), float("nan")
    lo, hi = proportion_confint(holds, n, alpha=0.05, method="wilson")
    return float(lo), float(hi)


def by_cell(by_run: list[dict]) -> list[dict]:
    """One row per cell and claim: runs, holds, rate and its Wilson interval."""
    groups: dict[tuple[str, str], list[bool]] = {}
    for r in by_run:
        groups.setdefault((r["cell"], r["claim"]), []).append(r["holds"])
    out = []
    for (cell, claim), hs in groups.items():
        lo, hi = wilson(sum(hs), len(hs))
        out.append({"cell": cell, "claim": claim, "runs": len(hs), "holds": int(sum(hs)),
                    "rate": sum(hs) / len(hs), "ci_low": lo, "ci_high": hi})
    return out


def effects(by_run: list[dict], values: dict[str, dict], factors: list[str]) -> list[dict]:
    """Each factor's effect on each claim: every pair of its levels, Fisher's exact test on the hold counts
    pooled over the other factors, p-values Holm-corrected over the whole table."""
    from scipy.stats import fisher_exact
    from statsmodels.stats.multitest import multipletests

    rows = []
    for f in factors:
        levels = sorted({values[r["run"]][f] for r in by_run})
        for claim in dict.fromkeys(r["claim"] for r in by_run):
            counts = {}
            for lv in levels:
                hs = [r["holds"] for r in by_run if r["claim"] == claim and values[r["run"]][f] == lv]
                counts[lv] = (sum(hs), len(hs))
            for i, a in enumerate(levels):
                for b in levels[i + 1:]:
                    (ha, na), (hb, nb) = counts[a], counts[b]
                    p = fisher_exact([[ha, na - ha], [hb, nb - hb]]).pvalue if na and nb else float("nan")
                    rows.append({"factor": f, "claim": claim, "level_a": a, "level_b": b, "holds_a": ha, "runs_a": na,
                                 "holds_b": hb, "runs_b": nb, "p": float(p)})
    ps = np.array([r["p"] for r in rows], float)
    ok = np.isfinite(ps)
    holm = np.full(ps.size, np.nan)
    if ok.any():
        holm[ok] = multipletests(ps[ok], method="holm")[1]
    for r, h in zip(rows, holm, strict=True):
        r["p_holm"] = float(h)
    return rows


def fisher_z(rs) -> dict:
    """Per-run correlations combined across independent seeds: tanh of the mean Fisher z, with a t
    interval over the runs (valid whatever the autocorrelation within a run, which the per-run p-values
    are not)."""
    from scipy import stats

    r = np.asarray([x for x in rs if np.isfinite(x)], float)
    r = np.clip(r, -0.999999, 0.999999)
    if r.size < 2:
        return {"runs": int(r.size), "r": float(r[0]) if r.size else float("nan"),
                "ci_low": float("nan"), "ci_high": float("nan")}
    z = np.arctanh(r)
    half = stats.t.ppf(0.975, z.size - 1) * z.std(ddof=1) / math.sqrt(z.size)
    return {"runs": int(r.size), "r": float(np.tanh(z.mean())), "ci_low": float(np.tanh(z.mean() - half)),
            "ci_high": float(np.tanh(z.mean() + half))}


# --- the study folder -----------------------------------------------------------------------------------


def study(folder: str | Path, *, null_samples: int = NULL_SAMPLES, on_run=None) -> dict:
    """Every table of the study of the sweep in `folder` (nothing written)."""
    sweep = read_sweep_runs(folder)
    by_run, pools = [], {}
    for name, values in sweep.finished.items():
        run = load_run(sweep.folder / name)
        key = json.dumps([run.config.body.to_dict(), run.config.genome.to_dict(), run.config.simulation.to_dict()],
                         sort_keys=True)  # one null pool per model and search box
        if null_samples and key not in pools:
            pools[key] = null_pool(run.config, samples=null_samples)
        cell = cell_of(values, sweep.factors)
        for claim, (value, holds) in run_claims(run, pools.get(key)).items():
            by_run.append({"run": name, "cell": cell, "claim": claim, "value": float(value), "holds": bool(holds)})
        if on_run is not None:
            on_run(name)
    cells = by_cell(by_run)
    eff = effects(by_run, sweep.finished, sweep.factors)
    emergence = []
    for cell in dict.fromkeys(r["cell"] for r in by_run):
        for claim in ("fig5", "fig5_movers", "fig6"):
            z = fisher_z([r["value"] for r in by_run if r["cell"] == cell and r["claim"] == claim])
            emergence.append({"cell": cell, "claim": claim, **z})
    return {"sweep": sweep, "by_run": by_run, "by_cell": cells, "effects": eff, "emergence": emergence}


def write_study(folder: str | Path, *, out: str | Path | None = None, null_samples: int = NULL_SAMPLES,
                on_run=None) -> Path:
    """Write the study of the sweep in `folder` into `out` (default SWEEP_DIR/study/; the module docstring
    says what it holds); its study.md's path. The sweep is only read, so a sweep shared read-only is studied
    with an `out` elsewhere. Nothing is written before every run has been read and checked."""
    s = study(folder, null_samples=null_samples, on_run=on_run)
    out = Path(folder) / STUDY if out is None else Path(out)
    runs.make_dirs(out)
    for name, rows in (("claims_by_run", s["by_run"]), ("claims_by_cell", s["by_cell"]),
                       ("effects", s["effects"]), ("emergence", s["emergence"])):
        runs.write_parquet(out / f"{name}.parquet", pa.Table.from_pylist(rows))
    runs.atomic_write(out / "study.md", markdown(s).encode())
    runs.atomic_write(out / "study.html", html(s).encode())
    return out / "study.md"


def _fmt(x: float, nd: int = 2) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def _matrix(s: dict) -> tuple[list[str], list[str], dict]:
    cells = list(dict.fromkeys(r["cell"] for r in s["by_cell"]))
    claims = list(dict.fromkeys(r["claim"] for r in s["by_cell"]))
    at = {(r["cell"], r["claim"]): r for r in s["by_cell"]}
    return cells, claims, at


def markdown(s: dict) -> str:
    sweep: SweepRuns = s["sweep"]
    cells, claims, at = _matrix(s)
    lines = [f"# Study of {sweep.folder.name}", "",
             f"{len(sweep.finished)} finished runs in {len(cells)} cells "
             f"(factors: {', '.join(sweep.factors) or 'none'}; seeds within a cell are independent samples).",
             ""]
    if sweep.failed:
        lines += [f"Not studied ({len(sweep.failed)}, failed or unfinished): "
                  + ", ".join(f"{k} ({v})" for k, v in sweep.failed.items()), ""]
    lines += ["## Claims", ""] + [f"- **{k}**: {v}" for k, v in CLAIMS.items() if k in claims] + [""]
    lines += ["## Hold rates (Wilson 95% intervals)", "", "| cell | " + " | ".join(claims) + " |",
              "|---|" + "---|" * len(claims)]
    for c in cells:
        row = [f"{at[c, k]['holds']}/{at[c, k]['runs']} [{_fmt(at[c, k]['ci_low'])}, {_fmt(at[c, k]['ci_high'])}]"
               for k in claims]
        lines.append(f"| {c} | " + " | ".join(row) + " |")
    lines += ["", "## Correlations combined across seeds (Fisher z, t interval over runs)", "",
              "| cell | claim | runs | r | 95% interval |", "|---|---|---|---|---|"]
    for e in s["emergence"]:
        lines.append(f"| {e['cell']} | {e['claim']} | {e['runs']} | {_fmt(e['r'])} | "
                     f"[{_fmt(e['ci_low'])}, {_fmt(e['ci_high'])}] |")
    sig = [e for e in s["effects"] if np.isfinite(e["p_holm"]) and e["p_holm"] < 0.05]
    lines += ["", "## Effects of the factors (Fisher's exact test, Holm-corrected over all "
              f"{len(s['effects'])} comparisons)", ""]
    if not sig:
        lines.append("No factor changes any claim's hold rate at Holm-corrected p < 0.05.")
    else:
        lines += ["| factor | claim | level a | holds a | level b | holds b | p (Holm) |",
                  "|---|---|---|---|---|---|---|"]
        for e in sig:
            lines.append(f"| {e['factor']} | {e['claim']} | {e['level_a']} | {e['holds_a']}/{e['runs_a']} | "
                         f"{e['level_b']} | {e['holds_b']}/{e['runs_b']} | {e['p_holm']:.2g} |")
    return "\n".join(lines) + "\n"


HTML = """<!doctype html><html><head><meta charset="utf-8"><title>{{ title }}</title>
<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}td,th{border:1px solid #ccc;
padding:4px 8px;text-align:center}td.c{text-align:left}</style></head><body>
<h1>{{ title }}</h1><p>{{ summary }}</p>
<table><tr><th>cell</th>{% for k in claims %}<th title="{{ about[k] }}">{{ k }}</th>{% endfor %}</tr>
{% for c in cells %}<tr><td class="c">{{ c }}</td>{% for k in claims %}{% set r = at[(c, k)] %}
<td style="background:{{ colour(r.rate) }}" title="{{ r.holds }}/{{ r.runs }}">{{ "%.2f"|format(r.rate) }}<br>
<small>[{{ "%.2f"|format(r.ci_low) }}, {{ "%.2f"|format(r.ci_high) }}]</small></td>{% endfor %}</tr>{% endfor %}
</table><p>Rate of runs in which each claim holds, with Wilson 95% intervals. The columns:</p>
<dl>{% for k in claims %}<dt><b>{{ k }}</b></dt><dd>{{ about[k] }}</dd>{% endfor %}</dl>
{% if failed %}<p>Not studied: {{ failed }}</p>{% endif %}</body></html>
"""


def _colour(rate: float) -> str:
    # white (0) to green (1); a pale red tint where the claim never holds
    if rate == 0:
        return "#f6d5d5"
    g = int(255 - 120 * rate)
    return f"rgb({g},{255 - int(40 * rate)},{g})"


def html(s: dict) -> str:
    from jinja2 import Environment

    sweep: SweepRuns = s["sweep"]
    cells, claims, at = _matrix(s)
    env = Environment(autoescape=True)
    return env.from_string(HTML).render(
        title=f"Study of {sweep.folder.name}", claims=claims, cells=cells, at=at, about=CLAIMS, colour=_colour,
        summary=f"{len(sweep.finished)} finished runs in {len(cells)} cells.",
        failed=", ".join(f"{k} ({v})" for k, v in sweep.failed.items()))
