"""The report: figures (PNG and SVG), the animation, the claims table and one self-contained report.html.

`write_report([run_dir, ...], out)` reads each run folder's tables, draws
the figures from them, re-simulates each best brachiator for the filmstrip,
the animation and the player, and measures the paper's claims. report.html
loads nothing from the network: images are embedded, and the player draws the
best brachiator on a canvas from trajectory data embedded in the page.
"""

from __future__ import annotations

import base64
import contextlib
import dataclasses
import functools
import glob
import os
import shutil
import socket
import tempfile
import time
from pathlib import Path

import numpy as np

from .. import runs
from ..evolve.run import is_finished
from ..runs import json_safe
from . import figures
from .animation import animate, check_options, frame_rows
from .claims import claims, correlations
from .data import RunData, load

PLAYER_FPS = 25.0
#: How often the page of an unfinished run reloads itself [s] (a meta refresh; `brachiate watch` rewrites it).
REFRESH_S = 10


def _png_svg(fig, base: Path) -> bytes:
    """Save `fig` as base.png (at figures.DPI) and base.svg; return the PNG bytes."""
    return figures.save(fig, base)


def _image(spec: figures.FigureSpec, fig, base: Path) -> tuple[str, str | None, str | None]:
    """(key, the PNG in base64, None) for a drawn figure, saved beside the report; (key, None, why) for one
    with nothing to draw, which is not written."""
    if fig is None:
        return spec.key, None, spec.empty
    return spec.key, base64.b64encode(_png_svg(fig, base)).decode(), None


def player_data(run: RunData, *, fps: float = PLAYER_FPS) -> dict:
    """The best brachiator's motion for the HTML player: samples at `fps`, the body, the handholds."""
    res = run.best_result
    tr = res.trajectory
    rows = frame_rows(tr.t, fps=fps, seconds=float(tr.t[-1]))

    def col(v, nd=5):
        return [round(float(x), nd) for x in v[rows]]

    return {
        "name": run.name,
        "arm_length": run.config.body.arm_length,
        "torso_length": run.config.body.torso_length,
        "t": col(tr.t, 4),
        "hold": col(tr.hold),
        "phi_s": col(tr.phi_s),
        "theta": col(tr.theta),
        "phi_f": col(tr.phi_f),
        "swing": [int(s) for s in tr.swing[rows]],
        "handholds": [round(float(tr.hold[0]), 5)] + [round(g.x, 5) for g in res.grabs],
        "distance": res.distance,
        "swings": res.swings,
    }


def _best_measures(run: RunData) -> dict:
    r = run.best_result
    return {
        "run": run.name,
        "algorithm": run.config.algorithm,
        "preset": run.config.preset,
        "seed": run.config.seed,
        "generation": run.best.get("generation"),
        "distance": r.distance,
        "energy": r.energy,
        "efficiency": r.efficiency,
        "periodicity": r.periodicity,
        "cost_of_transport": r.cost_of_transport,
        "swings": r.swings,
        "stop_reason": r.stop_reason,
        "mean_swing_duration": float(np.mean(r.swing_durations)) if r.swing_durations else float("nan"),
    }


def _named(folder: Path) -> Path:
    """`folder`, resolved where its own path gives no name (``.``, ``..``, ``runs/..``), so that a name
    taken from it is the folder's real name and a path beside it lies beside it."""
    return folder.resolve() if folder.name in ("", ".", "..") else folder


def _unique_names(folders: list[Path]) -> list[str]:
    names, seen = [], {}
    for f in folders:
        n = _named(f).name or "run"  # a single path component: never "..", never holding "/"
        seen[n] = seen.get(n, 0) + 1
        names.append(n if seen[n] == 1 else f"{n}-{seen[n]}")
    return names


#: How every table of the report writes a value that is not there (not computed, or does not exist).
MISSING = "—"
TEMPLATES = Path(__file__).with_name("templates")


def value(v) -> str:
    """A table cell: floats to 4 significant digits, +∞ as such, NaN and None as `MISSING` (escaped by Jinja)."""
    if v is None:
        return MISSING
    if isinstance(v, float):
        return "+∞" if v == float("inf") else (MISSING if v != v else f"{v:.4g}")
    return str(v)


@functools.cache
def environment():
    """The Jinja2 environment of the report pages: templates/ of this package, autoescaped, strict."""
    import jinja2

    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=True,
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    env.filters["value"] = value
    env.policies["json.dumps_kwargs"] = {"sort_keys": False, "allow_nan": False}
    return env


def render(template: str, **context) -> str:
    """templates/`template` rendered with `context`."""
    return environment().get_template(template).render(**context)


def claims_markdown(table) -> str:
    lines = ["| claim | the paper | read as | measured | holds |", "|---|---|---|---|---|"]
    for c in table:
        lines.append(f"| {c.key} | {c.paper} | {c.reading} | {c.measured} | {c.verdict} |")
    return "\n".join(lines) + "\n"


def write_report(
    run_dirs, out: str | Path | None = None, *, animation_seconds: float = 10.0, gaits_per_run: int = 10,
    video: bool = False, video_fps: float = 25.0, video_width: int = 960,
) -> Path:
    """Write the report of one or more runs into `out` (default: RUN_DIR/report for one run); return report.html.

    `video`: also best.mp4, the best brachiator's whole run at `video_width` px and `video_fps` (imageio-ffmpeg's
    ffmpeg; AnimationError without it, before anything is written).
    """
    if video:
        check_options(fps=video_fps, width=video_width, seconds=None, fmt="mp4")
    folders = [Path(d) for d in run_dirs]
    if not folders:
        raise ValueError("no run folder given")
    names = _unique_names(folders)
    data = [dataclasses.replace(load(f), label=n) for f, n in zip(folders, names, strict=True)]
    if out is None:
        out = default_out(folders)
    out = _named(Path(out))  # `--out .` is the folder it names, replaced as a whole like any other
    _check_out(out)
    for f, run in zip(folders, data, strict=True):
        if run.progress is not None and _inside(out, f):
            raise runs.RunFolderError(f"{f}: the run is not finished, and its folder is its run's alone while it "
                                      f"may be running; write its report outside it (--out)")
    with _replacing(out) as tmp:
        _write(data, names, tmp, animation_seconds=animation_seconds, gaits_per_run=gaits_per_run,
               video=(video_fps, video_width) if video else None)
    return out / "report.html"


def watch(folder: str | Path, out: str | Path | None = None, *, interval: float = 2.0,
          animation_seconds: float = 10.0, sleep=time.sleep):
    """Write the report of the run in `folder` each time it commits a generation, until it finishes.

    Yields ``(event, detail)``: ``("report", ...)`` after each report, ``("finished", ...)`` at the end.
    A run already finished yields "finished" at once and writes nothing (`write_report` does). The
    report goes to `out`, default RUN_DIR-report beside the folder, also for the last one: the run's
    folder, and RUN_DIR/report that `brachiate evolve` writes at its end, are never touched. Nothing
    is locked; the run's commit record (checkpoint/state.json) is only read, every `interval` seconds.
    """
    from ..evolve.checkpoint import read_state
    from ..evolve.run import load_config

    folder = Path(folder)
    total = load_config(folder).generations  # a run folder, or RunFolderError
    if is_finished(folder):
        yield "finished", f"{folder}: the run is finished; `brachiate report {folder}` writes its report"
        return
    f = _named(folder)
    out = Path(out) if out is not None else f.parent / f"{f.name}-report"
    last = None
    while True:
        state = read_state(folder)
        key = None if state is None else (state["generation"], state["finished"])
        if key is not None and key != last:
            page = write_report([folder], out, animation_seconds=animation_seconds)
            last = key
            yield "report", f"{page} ({'finished' if key[1] else 'in progress'}: generation {key[0] + 1} of {total})"
            if key[1]:
                yield "finished", f"{folder}: the run is finished"
                return
        sleep(interval)


def default_out(folders: list[Path]) -> Path:
    """Where a report goes without `--out`: RUN_DIR/report for one finished run, RUN_DIR-report beside an
    unfinished one (its folder is written by its run alone: docs/report.md, "A run in progress"), and
    report beside the folders of several runs."""
    if len(folders) > 1:
        return _named(folders[0]).parent / "report"
    if is_finished(folders[0]):
        return folders[0] / "report"
    f = _named(folders[0])
    return f.parent / f"{f.name}-report"


def _inside(path: Path, folder: Path) -> bool:
    path, folder = Path(os.path.abspath(path)), Path(os.path.abspath(folder))
    return path == folder or folder in path.parents


def _check_out(out: Path) -> None:
    """Refuse an `out` that is a file, or a folder of other things than a report (it would be replaced)."""
    if not out.name:
        raise runs.RunFolderError(f"{out}: cannot hold a report (it is replaced as a whole)")
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise runs.RunFolderError(f"{out}: exists and is not a folder")
        if any(out.iterdir()) and not (out / "report.html").is_file():
            raise runs.RunFolderError(
                f"{out}: exists and is not a report folder (no report.html); choose a new or empty --out"
            )


TMP_TAG = ".tmp-"
OLD_TAG = ".old-"


@contextlib.contextmanager
def _replacing(out: Path):
    """A new folder beside `out` to write the report into; renamed to `out` at the end, replacing an old report.

    A crash leaves the old report (or none) and a hidden ``.NAME.tmp-HOST-PID-*``
    folder beside it, which a later report of the same folder removes once its
    process is gone; nothing is ever half-written at `out`.
    """
    parent = out.parent
    parent.mkdir(parents=True, exist_ok=True)
    _remove_leftovers(parent, out.name)
    tag = f"{socket.gethostname()}-{os.getpid()}-"
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}{TMP_TAG}{tag}"))
    try:
        os.chmod(tmp, 0o777 & ~runs._umask())
        yield tmp
        if out.is_dir():
            old = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}{OLD_TAG}{tag}"))
            os.rename(out, old / out.name)
            try:
                os.rename(tmp, out)
            except BaseException:
                os.rename(old / out.name, out)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _remove_leftovers(parent: Path, name: str) -> None:
    """Remove the temporary folders of earlier reports of `name` whose process (on this host) is gone."""
    host = socket.gethostname()
    for tag in (TMP_TAG, OLD_TAG):
        for p in parent.glob(f".{glob.escape(name)}{tag}{glob.escape(host)}-*"):
            pid = p.name[len(f".{name}{tag}{host}-"):].split("-", 1)[0]
            if pid.isdigit() and not _alive(int(pid)) and p.is_dir() and not p.is_symlink():
                shutil.rmtree(p, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


#: The figures' work handed to a forked process (`_forked`): set just before the fork, which inherits it.
_PENDING = None


def _draw_figures(data: list[RunData], names: list[str], out: Path) -> list:
    """The run figures of each run, drawn and saved: per run, its images."""
    per_run = []
    for run, name in zip(data, names, strict=True):
        where = out if len(data) == 1 else out / name
        per_run.append([_image(spec, spec.draw(run), where / spec.key) for spec in figures.RUN_FIGURES])
    return per_run


def _forked():
    return _draw_figures(*_PENDING)


@contextlib.contextmanager
def _figures_beside(data: list[RunData], names: list[str], out: Path):
    """Yield a function that returns `_draw_figures(data, names, out)`; on a machine of 2 cores or more with
    fork, the run figures are drawn meanwhile in a forked process (the same code on the same state: the same
    bytes), while this one makes the animation, the claims, the gaits and the overview; else drawn when asked,
    here."""
    global _PENDING
    import multiprocessing

    if (os.cpu_count() or 1) < 2 or "fork" not in multiprocessing.get_all_start_methods() or \
            os.environ.get("BRACHIATE_REPORT_SERIAL"):
        yield lambda: _draw_figures(data, names, out)
        return
    from concurrent.futures import ProcessPoolExecutor

    _PENDING = (data, names, out)
    try:
        with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("fork")) as pool:
            future = pool.submit(_forked)
            yield future.result
    finally:
        _PENDING = None


def _write(data: list[RunData], names: list[str], out: Path, *, animation_seconds: float, gaits_per_run: int,
           video: tuple[float, int] | None = None) -> None:
    """Every file of the report, into the (new, empty) folder `out`."""
    with _figures_beside(data, names, out) as drawn:
        _write_rest(data, names, out, drawn, animation_seconds=animation_seconds, gaits_per_run=gaits_per_run,
                    video=video)


def _write_rest(data, names, out, drawn, *, animation_seconds, gaits_per_run, video) -> None:
    best_run = max(data, key=lambda r: r.best_result.distance)
    anim_files = animate(best_run, out / "best", seconds=animation_seconds)
    gif64 = base64.b64encode(anim_files[0].read_bytes()).decode()
    if video is not None:
        animate(best_run, out / "best", seconds=None, fps=video[0], width=video[1], formats=("mp4",))

    corr = correlations(data)
    table = claims(data, corr)
    runs.write_json(out / "correlations.json", json_safe(corr))
    runs.write_json(out / "claims.json", [c.to_dict() for c in table])
    runs.atomic_write(out / "claims.md", claims_markdown(table).encode())
    measures = [_best_measures(r) for r in data]
    runs.write_json(out / "best_measures.json", json_safe(measures))

    from .periodic import evolved_gaits

    gaits = [row for r in data for row in evolved_gaits(r, top=gaits_per_run)]
    runs.write_json(out / "periodic.json", json_safe(gaits))
    pm = figures.PERIODICITY_VS_MULTIPLIER
    gait_image = _image(pm, pm.draw(gaits), out / pm.key)

    player = [player_data(r) for r in data]
    hv = figures.HYPERVOLUME  # here, not with the run figures: the two processes' shares are then about even
    overview = [_image(hv, hv.draw(data), out / hv.key)]
    per_run = drawn()
    sections = [(name, run, imgs) for name, run, imgs in zip(names, data, per_run, strict=True)]
    page = _html(sections, measures, table, corr, player, gif64, names, gaits, gait_image, overview)
    runs.atomic_write(out / "report.html", page.encode())


def _corr_rows(corr: dict) -> list[dict]:
    rows = []
    for fig, label in (("fig5", "mean periodicity ~ mean distance"), ("fig6", "efficiency ~ periodicity")):
        for name, c in corr[fig].items():
            rows.append(
                {
                    "figure": fig,
                    "pair": label,
                    "run": name,
                    "n": c["n"],
                    "Pearson r": c["pearson"],
                    "r 95% CI": f"[{value(c['pearson_ci'][0])}, {value(c['pearson_ci'][1])}]",
                    "p": c["pearson_p"],
                    "Spearman ρ": c["spearman"],
                    "ρ 95% CI": f"[{value(c['spearman_ci'][0])}, {value(c['spearman_ci'][1])}]",
                    "p (ρ)": c["spearman_p"],
                }
            )
    return rows


def _gait_rows(gaits: list[dict]) -> list[dict]:
    out = []
    for g in gaits:
        ok = g["converged"]
        mults = ", ".join(f"{re:.3f}{im:+.3f}i" if abs(im) > 0 else f"{re:.3f}" for re, im in g["multipliers"])
        out.append({
            "run": g["run"], "index": g["index"], "distance": g["distance"], "periodicity": g["periodicity"],
            "nearest fixed point s* (α, θ, ω)": ", ".join(f"{v:.5f}" for v in g["fixed_point"]) if ok else None,
            "residual": g["residual"] if ok else None, "multipliers": mults if ok else None,
            "max |μ|": g["spectral_radius"] if ok else None, "turn per swing [°]": g["rotation_deg"] if ok else None,
            "stable": g["stable"] if ok else None, "start → s*": g["start_distance"],
            "last state → s*": g["last_state_distance"], "settled on s*": g["settled"] if ok else None,
            "most periodic at period k": g["best_period"], "periodicity at k": g["periodicity_best_period"],
            "period-k orbit (α, θ, ω)": (", ".join(f"{v:.5f}" for v in g["orbit_state"])
                                         if g["orbit_state"] is not None else None),
        })
    return out


def _html(sections, measures, table, corr, player, gif64, names, gaits, gait_image, overview) -> str:
    claims_cols = ["claim", "the paper", "read as", "measured", "holds"]
    claims_rows = [dict(zip(claims_cols, (c.key, c.paper, c.reading, c.measured, c.verdict), strict=True))
                   for c in table]
    unfinished = [(name, run.progress) for name, run, _ in sections if run.progress is not None]
    progress = "; ".join(f"{name + ': ' if len(sections) > 1 else ''}in progress: generation {g} of {n}"
                         for name, (g, n) in unfinished)
    return render(
        "run.html",
        title=f"brachiate report: {', '.join(names)}", refresh=REFRESH_S if unfinished else None,
        progress=progress + (" (committed generations; this page reloads itself every "
                             f"{REFRESH_S} s, `brachiate watch` rewrites it)" if unfinished else ""), names=names,
        claims_rows=claims_rows, claims_cols=claims_cols, measures=measures, measure_cols=list(measures[0]),
        corr_rows=_corr_rows(corr), gait_rows=_gait_rows(gaits), gait_image=gait_image, overview=overview, gif=gif64,
        sections=[{"name": name, "algorithm": run.config.algorithm, "preset": run.config.preset,
                   "seed": run.config.seed, "population": run.config.population,
                   "generations": run.config.generations, "images": imgs} for name, run, imgs in sections],
        player=json_safe(player),
    )
