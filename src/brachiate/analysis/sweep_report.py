"""The report of a sweep: its runs grouped by the values of each grid factor, and compared.

`write_sweep_report(sweep_dir, out)` reads the sweep's finished runs (its
``sweep.parquet`` names them, with their grid values) and writes into `out`
(default ``SWEEP_DIR/report``, or ``SWEEP_DIR-report`` beside it while the sweep is still running:
its lock, `runs.FolderLock`, is held by a live process, and the sweep writes ``SWEEP_DIR/report`` itself
when it ends):

- ``report.html``: for each grid factor but the seed (the seeds are the
  replicates), a table of each of its values' runs: the median of each
  run-level measure (`MEASURES`) with a 95% percentile-bootstrap interval of
  that median over the runs (`scipy.stats.bootstrap`, a fixed seed), and the
  median hypervolume per generation with the band between the runs'
  quartiles; the same by cell (every combination of the factors) when there
  are several; then every run's measures, with links to its figures;
- ``groups.json``: those tables; ``runs.json``: each run's measures;
- ``runs/NAME/``: each run's figures (PNG at the screen's resolution; `brachiate figures RUN_DIR` writes
  them for a paper), linked from the page rather than stacked in it;
- ``hypervolume_by_FACTOR.png`` (``hypervolume_by_cell.png`` for the cells);
- a link to the study's page, ``SWEEP_DIR/study/study.html``, where `brachiate study` has written it.

Each run is one independent sample; nothing here pools the generations of
one run. The claims by cell, with their tests, are `brachiate study`'s
(docs/study.md).
"""

from __future__ import annotations

import base64
import os
import re
from pathlib import Path

import numpy as np

from .. import runs
from ..runs import json_safe
from . import figures, placement
from .data import RunData, load_run

#: The run-level measures compared across groups: key -> label (docs/report.md, "A sweep's report").
MEASURES = {
    "longest_complete": "longest 60-swing D [m]",
    "max_distance": "longest D [m]",
    "best_complete_efficiency": "best 60-swing η [m/J]",
    "hypervolume_u": "HV_u",
    "hypervolume_u_all": "HV_u of all simulated",
    "fig5_r": "fig. 5 r",
    "mean_periodicity": "mean P",
    "complete": "60-swing brachiators",
}
#: Bootstrap resamples of a group's median (percentile interval, seed BOOTSTRAP_SEED: the same runs, the same
#: interval).
BOOTSTRAP = 2000
BOOTSTRAP_SEED = 0
SEED_KEY = "seed"


def run_measures(run: RunData, generations: dict[str, np.ndarray]) -> dict[str, float]:
    """A run's measures (`MEASURES`), of its last generation but fig. 5's r (over its generations)."""
    last = run.generation(-1)
    complete = last["stop_reason"] == "complete"
    g = {k: v[-1] for k, v in generations.items()}

    def col(name):
        return float(g[name]) if name in g and g[name] is not None else float("nan")

    md, mp = generations["mean_distance"], generations["mean_periodicity"]
    ok = np.isfinite(md) & np.isfinite(mp)
    r = float("nan")
    if ok.sum() >= 3 and np.ptp(md[ok]) > 0 and np.ptp(mp[ok]) > 0:
        r = float(np.corrcoef(md[ok], mp[ok])[0, 1])
    return {
        "longest_complete": float(last["distance"][complete].max()) if complete.any() else float("nan"),
        "max_distance": col("max_distance"),
        "best_complete_efficiency": col("best_complete_efficiency"),
        "hypervolume_u": col("hypervolume_u"),
        "hypervolume_u_all": col("hypervolume_u_all"),
        "fig5_r": r,
        "mean_periodicity": col("mean_periodicity"),
        "complete": float(complete.sum()),
    }


def median_interval(values) -> dict:
    """The median of the finite `values`, and a 95% percentile-bootstrap interval of it (None for fewer than 2)."""
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    out = {"n": int(x.size), "median": float(np.median(x)) if x.size else None, "low": None, "high": None}
    if x.size >= 2:
        if np.ptp(x) == 0:
            out["low"] = out["high"] = float(x[0])
        else:
            ci = stats.bootstrap((x,), np.median, confidence_level=0.95, n_resamples=BOOTSTRAP, method="percentile",
                                 rng=np.random.default_rng(BOOTSTRAP_SEED)).confidence_interval
            out["low"], out["high"] = float(ci.low), float(ci.high)
    return out


def group_rows(names: list[str], measures: dict[str, dict], key_of) -> list[dict]:
    """One row per group (runs with the same `key_of(name)`, in order of first appearance): runs and each
    measure's median with its interval."""
    groups: dict[str, list[str]] = {}
    for n in names:
        groups.setdefault(key_of(n), []).append(n)
    return [{"group": k, "runs": len(members),
             **{m: median_interval([measures[n][m] for n in members]) for m in MEASURES}}
            for k, members in groups.items()]


def hypervolume_curves(names: list[str], curves: dict[str, np.ndarray], key_of) -> dict[str, dict]:
    """Per group: generation, the median of the runs' hypervolume per generation, and its quartiles (runs
    of different lengths: over those that reached that generation)."""
    groups: dict[str, list[np.ndarray]] = {}
    for n in names:
        groups.setdefault(key_of(n), []).append(curves[n])
    out = {}
    for k, cs in groups.items():
        length = max(len(c) for c in cs)
        m = np.full((len(cs), length), np.nan)
        for i, c in enumerate(cs):
            m[i, : len(c)] = c
        with np.errstate(all="ignore"):
            q = np.nanpercentile(m, [25, 50, 75], axis=0)
        out[k] = {"generation": np.arange(length), "q25": q[0], "median": q[1], "q75": q[2], "runs": len(cs)}
    return out


def hypervolume_figure(curves: dict[str, dict], *, factor: str, column: str):
    """The median hypervolume per generation of each group, with the band between the runs' quartiles; its
    legend placed where it covers no data (placement.finish), as every figure's is."""
    fig = placement.new_figure((6.4, 3.6), margins=placement.ONE_AXES)
    ax = fig.add_subplot()
    for i, (k, c) in enumerate(curves.items()):
        (line,) = ax.plot(c["generation"], c["median"], color=f"C{i % 10}", lw=1.8,
                          label=f"{factor} = {k} ({c['runs']} runs)")
        line.set_gid(f"median:{k}")
        band = ax.fill_between(c["generation"], c["q25"], c["q75"], color=f"C{i % 10}", alpha=0.2, lw=0)
        band.set_gid(f"band:{k}")
    ax.set_xlabel("generation")
    ax.set_ylabel(f"{column} (area in the unit square)")
    ax.set_title(f"{column} per generation by {factor}: median, band between the quartiles", fontsize=9)
    placement.legend(ax, fontsize=8)
    return placement.finish(fig)


def _generations(folder: Path) -> dict[str, np.ndarray]:
    try:
        t = runs.read_table(folder / runs.GENERATIONS)
    except (OSError, ValueError) as e:
        raise runs.RunFolderError(f"{folder / runs.GENERATIONS}: unreadable ({runs.one_line(str(e))})") from None
    return {c: t.column(c).to_numpy(zero_copy_only=False) for c in t.column_names}


def sweep_running(folder: Path) -> bool:
    """Whether a live process (`brachiate sweep`) holds the sweep folder's lock (`runs.FolderLock`) now."""
    try:
        runs.FolderLock(Path(folder)).probe()
    except runs.RunFolderError:
        return True
    return False


def write_sweep_report(folder: str | Path, out: str | Path | None = None, *, run_figures: bool = True,
                       on_step=None) -> Path:
    """Write the report of the sweep in `folder` into `out` (default SWEEP_DIR/report; SWEEP_DIR-report beside
    it while the sweep still runs, as SWEEP_DIR/report is the sweep's own at its end); return its report.html.
    An `out` inside a sweep still running is refused (RunFolderError).

    StudyError if `folder` is not a sweep or has no finished run; RunFolderError if a run folder is damaged
    (every run is read before anything is written). `on_step(text)`, if given, is told each step as it starts.
    """
    step = on_step or (lambda text: None)
    from .report import _check_out, _inside, _named, _replacing, check_open_files
    from .study import read_sweep_runs

    check_open_files()
    folder = Path(folder)
    swept = read_sweep_runs(folder)
    live = sweep_running(folder)
    if out is None:
        out = _named(folder).parent / f"{_named(folder).name}-report" if live else folder / "report"
    out = _named(Path(out))
    if live and _inside(out, folder):
        raise runs.RunFolderError(f"{out}: inside the sweep {folder}, which is still running (the sweep writes "
                                  f"{folder / 'report'} when it ends); leave out --out (the report then goes "
                                  "beside the sweep's folder) or choose a folder outside it")
    names = list(swept.finished)
    data = {n: load_run(folder / n) for n in names}
    gens = {n: _generations(folder / n) for n in names}
    _check_out(out, runs_in=[folder / n for n in names])
    study = folder / "study" / "study.html"
    with _replacing(out) as tmp:
        _write(swept, data, gens, tmp, run_figures=run_figures, step=step,
               study=(Path(os.path.relpath(study, out)).as_posix(), study.is_file()))
    return out / "report.html"


def figure_name(factor: str, factors: list[str]) -> str:
    """The file name of the hypervolume figure by `factor` (a grid key, "all", or the cells): named for it."""
    if len(factors) > 1 and factor == ", ".join(factors):
        return "hypervolume_by_cell"
    return "hypervolume_by_" + (re.sub(r"[^A-Za-z0-9.+-]+", "_", factor).strip("_") or "factor")


def _write(swept, data: dict[str, RunData], gens: dict[str, dict], out: Path, *, run_figures: bool,
           step=lambda text: None, study: tuple[str, bool] = ("../study/study.html", False)) -> None:
    from .report import _named, _png, render, shown

    names = list(data)
    step(f"comparing {len(names)} runs by grid value")
    values = swept.finished  # name -> grid values (strings)
    factors = swept.factors
    measures = {n: run_measures(data[n], gens[n]) for n in names}
    column = "hypervolume_u" if all("hypervolume_u" in g for g in gens.values()) else "hypervolume"
    curves = {n: np.asarray(gens[n][column], dtype=float) for n in names}

    by = [(f, lambda n, f=f: str(values[n][f])) for f in factors] or [("all", lambda n: "all runs")]
    if len(factors) > 1:
        by.append((", ".join(factors), lambda n: ", ".join(str(values[n][f]) for f in factors)))
    sections, doc = [], []
    for factor, key_of in by:
        rows = group_rows(names, measures, key_of)
        hv = hypervolume_curves(names, curves, key_of)
        fig = hypervolume_figure(hv, factor=factor, column=column)
        name = figure_name(factor, factors)
        png = _png(fig, out / name)
        w, h = fig.canvas.get_width_height()
        sections.append({"factor": factor, "rows": rows, "figure": base64.b64encode(png).decode(),
                         "figure_file": name, "width": w, "height": h})
        doc.append({"factor": factor, "groups": rows,
                    "hypervolume": {k: {"column": column, **{q: c[q].tolist() for q in ("median", "q25", "q75")}}
                                    for k, c in hv.items()}})
    runs.write_json(out / "groups.json", json_safe(doc))
    run_rows = [{"run": n, **{f: values[n][f] for f in values[n]}, **measures[n]} for n in names]
    runs.write_json(out / "runs.json", json_safe(run_rows))

    links = {}
    for k, n in enumerate(names):
        links[n] = []
        if run_figures:
            step(f"figures of run {k + 1} of {len(names)} ({n})")
            for spec in figures.registered("run"):
                fig = spec.draw(data[n])
                if fig is not None:  # nothing to draw: no file, no link
                    _png(fig, out / "runs" / n / spec.name)
                    links[n].append((spec.name, spec.caption, f"runs/{n}/{spec.name}.png"))

    grid = {k: sorted({str(v[k]) for v in values.values()}) for k in next(iter(values.values()))}
    page = render(
        "sweep.html",
        title=f"Sweep {shown(_named(swept.folder).name)}: {len(names)} runs",
        refresh=None, progress=None,
        grid=", ".join(f"{k} × {len(v)}" for k, v in grid.items()),
        factors=factors, sections=sections, measures=MEASURES, column=column,
        run_cols=["run", *[k for k in grid], *MEASURES], run_rows=run_rows, links=links,
        failed=swept.failed, bootstrap=BOOTSTRAP, study=study, folder=shown(str(swept.folder)),
    )
    runs.atomic_write(out / "report.html", page.encode())
