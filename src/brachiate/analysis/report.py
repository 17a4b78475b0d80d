"""The report: the figures drawn by the page, the claims table and one self-contained report.html.

`write_report([run_dir, ...], out)` reads each run folder's tables, gives
each figure of the registry (`figures.registered`: their order and captions)
as a chart (`charts`: the data it plots, which the page's script draws as
SVG; a figure without a chart is a PNG at `placement.DPI`), re-simulates each
best brachiator for the filmstrip and the player, finds the periodic gaits
(in a forked process, meanwhile) and measures the paper's claims. report.html
loads nothing from the network: the charts' data, the player's trajectory and
their scripts are in the page. The same figures at a paper's resolution, in
PNG, SVG or PDF, are `write_figures`' (`brachiate figures`), by matplotlib.
"""

from __future__ import annotations

import base64
import contextlib
import ctypes
import dataclasses
import errno
import functools
import glob
import hashlib
import json
import os
import shutil
import signal
import socket
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from .. import runs
from ..children import die_with_parent
from ..evolution.run import is_finished
from ..limits import raise_open_file_limit
from ..runs import json_safe
from . import figures
from .data import RunData, load

PLAYER_FPS = 25.0
#: How often the page of an unfinished run reloads itself [s] (a meta refresh; `brachiate watch` rewrites it).
REFRESH_S = 10


def _png(fig, base: Path) -> bytes:
    """Save `fig` as base.png at the screen's resolution (placement.DPI); return its bytes."""
    return figures.placement.save(fig, base)


def _image(spec: figures.FigureSpec, fig, base: Path) -> dict:
    """What the page shows of a figure: its name, caption, and PNG in base64 with its size in pixels, saved
    beside the report; for one with nothing to draw (`fig` None, no file written), ``png`` None and why."""
    img = {"name": spec.name, "caption": spec.caption, "png": None, "width": None, "height": None, "empty": None}
    if fig is None:
        return {**img, "empty": spec.empty}
    png = _png(fig, base)
    width, height = fig.canvas.get_width_height()
    return {**img, "png": base64.b64encode(png).decode(), "width": width, "height": height}


def player_data(run: RunData, *, fps: float = PLAYER_FPS) -> dict:
    """The best brachiator's motion for the HTML player: samples at `fps`, the body, the handholds."""
    from .animation import frame_rows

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


def shown(name: str) -> str:
    """`name` as figure text, a page and JSON can hold it: a path's bytes that are not UTF-8 (which Python
    decodes to lone surrogates) shown as U+FFFD."""
    return name.encode("utf-8", "surrogateescape").decode("utf-8", "replace")


def _unique_names(folders: list[Path]) -> list[str]:
    names, seen = [], {}
    for f in folders:
        n = shown(_named(f).name) or "run"  # a single path component: never "..", never holding "/"
        seen[n] = seen.get(n, 0) + 1
        names.append(n if seen[n] == 1 else f"{n}-{seen[n]}")
    return names


class PooledRunsWarning(UserWarning):
    """Runs pooled into one report differ in settings other than the seed (`pooled_differences`)."""


def pooled_differences(data: list[RunData]) -> list[str]:
    """The settings (dotted names, as in a config file) in which the runs differ, the seed left out: the
    claims table pools the runs as replicates of one experiment, which they are only if this is []."""
    def flat(doc: dict, prefix: str = "") -> dict:
        out = {}
        for k, v in doc.items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
            else:
                out[f"{prefix}{k}"] = v
        return out

    docs = [flat(r.config.to_dict()) for r in data]
    keys = sorted({k for d in docs for k in d} - {"seed"})
    return [k for k in keys if len({repr(d.get(k)) for d in docs}) > 1]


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
    lines = ["| claim | the paper's words | read as | measured | holds |", "|---|---|---|---|---|"]
    for c in table:
        lines.append(f"| {c.key} | {c.paper} | {c.reading} | {c.measured} | {c.verdict} |")
    return "\n".join(lines) + "\n"


#: The open files a report may hold at once (fonts, the figures' process and its pipe, the tables): below this
#: soft limit it raises the limit up to the hard one, or refuses before writing anything.
OPEN_FILES = 64


def check_open_files(needed: int = OPEN_FILES) -> None:
    """Raise the soft open-file limit (RLIMIT_NOFILE) to `needed` if it is lower and the hard limit allows;
    else OSError(EMFILE) naming the limit, before anything is written."""
    soft = raise_open_file_limit(needed)
    if soft is None or soft >= needed:
        return
    raise OSError(errno.EMFILE, f"the open-file limit (RLIMIT_NOFILE, ulimit -n) is {soft}, below the {needed} "
                                "a report needs")


def write_report(
    run_dirs, out: str | Path | None = None, *, animation_seconds: float | None = None,
    gaits_per_run: int = figures.GAITS_PER_RUN, video: bool = False, video_fps: float = 25.0, video_width: int = 960,
    on_step=None,
) -> Path:
    """Write the report of one or more runs into `out` (default: RUN_DIR/report for one run); return report.html.

    The page's player is the animation. `animation_seconds`: also best.gif, the first seconds of the best
    brachiator at `GIF_WIDTH` px (None: no GIF). `video`: also best.mp4, the best brachiator's whole run at
    `video_width` px and `video_fps` (imageio-ffmpeg's ffmpeg; AnimationError without it, before anything is
    written). `on_step(text)`, if given, is told each step as it starts (the command prints them on stderr).
    """
    step = on_step or (lambda text: None)
    if video:
        from .animation import check_options

        check_options(fps=video_fps, width=video_width, seconds=None, fmt="mp4")
    check_open_files()
    folders = [Path(d) for d in run_dirs]
    if not folders:
        raise ValueError("no run folder given")
    names = _unique_names(folders)
    data = [dataclasses.replace(load(f), label=n) for f, n in zip(folders, names, strict=True)]
    if out is None:
        out = default_out(folders)
    out = _named(Path(out))  # `--out .` is the folder it names
    for f, run in zip(folders, data, strict=True):
        if run.progress is not None and _inside(out, f) and not _same(out, f / "report"):
            raise runs.RunFolderError(f"{f}: the run is not finished, and its folder is its run's alone while it "
                                      f"may be running (but RUN_DIR/report); write its report there or outside it")
    _check_out(out, runs_in=folders)
    differ = pooled_differences(data)
    note = None
    if differ:
        note = (f"the runs pooled here differ in settings other than the seed: {', '.join(differ)}; the claims "
                "table and the pooled correlations treat them as replicates of one experiment")
        warnings.warn(note, PooledRunsWarning, stacklevel=2)
    with _replacing(out) as tmp:
        _write(data, names, tmp, animation_seconds=animation_seconds, gaits_per_run=gaits_per_run,
               video=(video_fps, video_width) if video else None, note=note, step=step)
    return out / "report.html"


def _same(a: Path, b: Path) -> bool:
    return os.path.abspath(a) == os.path.abspath(b)


def watch(folder: str | Path, out: str | Path | None = None, *, interval: float = 2.0,
          animation_seconds: float | None = None, sleep=time.sleep):
    """Write the report of the run in `folder` each time it commits a generation, until it finishes.

    Yields ``(event, detail)``: ``("report", ...)`` after each report, ``("finished", ...)`` at the end.
    A run already finished yields "finished" at once and writes nothing (`write_report` does). The
    report goes to `out`, default RUN_DIR/report, where `brachiate evolve` writes its own at its end:
    the rest of the run's folder is never touched, and a report there is replaced whole, in one step
    (`_replacing`), so the run's and this one never mix. Nothing is locked; the run's commit record
    (checkpoint/state.json) is only read, every `interval` seconds.
    """
    from ..evolution.checkpoint import read_state
    from ..evolution.run import load_config

    folder = Path(folder)
    total = load_config(folder).generations  # a run folder, or RunFolderError
    if is_finished(folder):
        yield "finished", f"{folder}: the run is finished; `brachiate report {folder}` writes its report"
        return
    out = Path(out) if out is not None else folder / "report"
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
    """Where a report goes without `--out`: RUN_DIR/report for one run, finished or not (the one place in a
    run's folder that is not its run's alone: docs/report.md, "A run in progress"), and report beside the
    folders of several runs."""
    if len(folders) > 1:
        return _named(folders[0]).parent / "report"
    return folders[0] / "report"


def _inside(path: Path, folder: Path) -> bool:
    path, folder = Path(os.path.abspath(path)), Path(os.path.abspath(folder))
    return path == folder or folder in path.parents


#: The list of what a report wrote, in its folder: each file's path (relative, "/"-separated) and SHA-256.
#: A folder is replaced or removed by a report only if it holds exactly the files its manifest names, unchanged.
MANIFEST = "manifest.json"


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _tree(folder: Path) -> tuple[list[str], list[str], list[str]]:
    """(files, folders, others) under `folder`, relative and "/"-separated; symbolic links are others."""
    files, dirs, others = [], [], []
    for root, subdirs, names in os.walk(folder):
        rel = Path(root).relative_to(folder)
        for d in list(subdirs):
            p = Path(root) / d
            if p.is_symlink():
                others.append((rel / d).as_posix())
                subdirs.remove(d)
            else:
                dirs.append((rel / d).as_posix())
        for n in names:
            p = Path(root) / n
            (files if p.is_file() and not p.is_symlink() else others).append((rel / n).as_posix())
    return sorted(files), sorted(dirs), sorted(others)


def write_manifest(folder: Path, *, kept=()) -> None:
    """Write `folder`'s MANIFEST: every file in it, with its SHA-256 (the report's last file); `kept`: those of
    them that `brachiate animate` wrote, which a new report of the folder carries over (`KEPT`)."""
    files, _, others = _tree(folder)
    if others:  # pragma: no cover - a report writes plain files only
        raise RuntimeError(f"{folder}: {others[0]} is not a plain file")
    runs.write_json(folder / MANIFEST, {"written_by": "brachiate report",
                                        "files": {f: _digest(folder / f) for f in files if f != MANIFEST},
                                        KEPT: sorted(kept)})


#: The manifest's list of the files `brachiate animate` put into a report folder (`keep`): a new report of the
#: folder carries them over, unchanged, rather than removing them with the old report.
KEPT = "kept"


def _kept(folder: Path) -> list[str]:
    """The files of report folder `folder` that its manifest lists as kept and that are still as written."""
    try:
        doc = json.loads((folder / MANIFEST).read_bytes())
        names, files = doc.get(KEPT, []), doc["files"]
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return []
    return [n for n in names if isinstance(n, str) and "/" not in n and n not in (MANIFEST, "")
            and (folder / n).is_file() and not (folder / n).is_symlink() and files.get(n) == _digest(folder / n)]


def keep(path: str | Path) -> None:
    """Add the file at `path`, which `brachiate animate` wrote into a report folder (RUN_DIR/report), to that
    folder's manifest as kept, so that a new report of the folder keeps it (and a folder holding only it is
    still a report folder); the folder is made a report folder with this one file if it had no manifest."""
    path = Path(path)
    folder = path.parent
    try:
        doc = json.loads((folder / MANIFEST).read_bytes())
        files, kept = dict(doc["files"]), list(doc.get(KEPT, []))
    except FileNotFoundError:
        files, kept = {}, []
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise runs.RunFolderError(f"{folder / MANIFEST}: damaged ({e}); remove the folder or write its report "
                                  "anew") from None
    files[path.name] = _digest(path)
    runs.write_json(folder / MANIFEST, {"written_by": "brachiate report", "files": files,
                                        KEPT: sorted(set(kept) | {path.name})})


def _not_a_report(folder: Path) -> str | None:
    """None if `folder` holds exactly what a report wrote (its MANIFEST's files, unchanged), else why not."""
    try:
        doc = json.loads((folder / MANIFEST).read_bytes())
        listed = doc["files"]
        if doc.get("written_by") != "brachiate report" or not isinstance(listed, dict):
            raise ValueError
    except FileNotFoundError:
        if not (folder / "report.html").is_file():
            return "exists and is not a report folder (no report.html)"
        return f"holds a report.html but no {MANIFEST} of what a report wrote there"
    except (OSError, ValueError, KeyError, TypeError):
        return f"its {MANIFEST} is damaged"
    files, dirs, others = _tree(folder)
    for name in others + [f for f in files if f != MANIFEST and f not in listed]:
        return f"holds {shown(name)}, which no report wrote"
    parents = {p.as_posix() for f in listed for p in Path(f).parents} - {"."}
    for d in dirs:
        if d not in parents:
            return f"holds {shown(d)}/, which no report wrote"
    for name, digest in listed.items():
        if name not in files:
            return f"lacks {shown(name)}, which its report wrote"
        if _digest(folder / name) != digest:
            return f"{shown(name)} changed since the report wrote it"
    return None


def _check_out(out: Path, *, runs_in=()) -> None:
    """Refuse an `out` that a report may not replace: a file, a link, a folder holding anything but what a
    report wrote (`MANIFEST`), or a folder that is, holds, or lies in one of the runs `runs_in` (but the
    run's own RUN_DIR/report)."""
    if not out.name:
        raise runs.RunFolderError(f"{out}: cannot hold a report (it is replaced as a whole)")
    real = Path(os.path.realpath(out))
    for f in runs_in:
        run = Path(os.path.realpath(f))
        if real == run or real in run.parents:
            raise runs.RunFolderError(f"{out}: {'is' if real == run else 'holds'} the run folder {f}; a report "
                                      "replaces its folder, so choose a new or empty --out outside the run")
        if run in real.parents and real != run / "report":
            raise runs.RunFolderError(f"{out}: inside the run folder {f}, which is its run's (a run's report "
                                      f"goes in {Path(f) / 'report'}); choose a folder outside it")
    _recover(out)
    if out.is_symlink():
        raise runs.RunFolderError(f"{out}: is a symbolic link; give the folder itself or a new --out")
    if out.exists():
        if not out.is_dir():
            raise runs.RunFolderError(f"{out}: exists and is not a folder")
        if any(out.iterdir()):
            why = _not_a_report(out)
            if why is not None:
                raise runs.RunFolderError(f"{out}: {why}; a report replaces only what a report wrote, so choose a "
                                          "new or empty --out")


TMP_TAG = ".tmp-"
OLD_TAG = ".old-"
_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap the folders `a` and `b` in one step (Linux renameat2 RENAME_EXCHANGE); False where that is not
    to be had (another system, a file system without it)."""
    try:
        fn = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    if os.environ.get("BRACHIATE_REPORT_NO_EXCHANGE"):  # the two-rename way, for its crash tests
        return False
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    e = ctypes.get_errno()
    if e in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(e, os.strerror(e), str(a), None, str(b))


@contextlib.contextmanager
def _replacing(out: Path):
    """A new folder beside `out` to write the report into; put at `out` at the end, replacing an old report.

    The new folder and the old swap places in one step where the system can (`_exchange`); else the old
    goes aside into a hidden ``.NAME.old-HOST-PID-*`` folder and the new is renamed in. At every point the
    old report or the new one is at `out`, or the old one is aside, where the next report of `out` puts it
    back (`_recover`). A crash leaves a hidden ``.NAME.tmp-HOST-PID-*`` folder beside it, which a later
    report of the same folder removes once its process is gone; nothing is ever half-written at `out`.
    The old report is removed file by file, its MANIFEST's files only.
    """
    parent = out.parent
    parent.mkdir(parents=True, exist_ok=True)
    _recover(out)
    _remove_leftovers(parent, out.name)
    tag = f"{socket.gethostname()}-{os.getpid()}-"
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}{TMP_TAG}{tag}"))
    try:
        os.chmod(tmp, 0o777 & ~runs._umask())
        yield tmp
        carried = [n for n in _kept(out) if not (tmp / n).exists()] if out.is_dir() else []
        for n in carried:  # what `brachiate animate` put there: into the new report, unchanged
            try:
                os.link(out / n, tmp / n)
            except OSError:
                shutil.copy2(out / n, tmp / n)
        write_manifest(tmp, kept=carried)
        if out.is_dir():
            runs.file_op("rename", out)
            if _exchange(tmp, out):
                runs._after_op()
                _remove_report(tmp)  # the old report, now at tmp
            else:
                old = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}{OLD_TAG}{tag}"))
                os.rename(out, old / out.name)
                runs._after_op()
                runs.file_op("rename", out)
                try:
                    os.rename(tmp, out)
                except BaseException:
                    os.rename(old / out.name, out)
                    raise
                runs._after_op()
                _remove_report(old / out.name)
                with contextlib.suppress(OSError):
                    old.rmdir()
        else:
            runs.file_op("rename", out)
            os.rename(tmp, out)
            runs._after_op()
    finally:
        if (tmp / MANIFEST).exists():  # the new report, not put in place, or the old one swapped out
            _remove_report(tmp)
        elif tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)  # what this report wrote, unfinished


def _remove_report(folder: Path) -> None:
    """Remove the files `folder`'s MANIFEST names, each if it is still what the report wrote (its hash), and
    the manifest; then the folders left empty. Nothing else, and nothing outside `folder`."""
    try:
        listed = json.loads((folder / MANIFEST).read_bytes())["files"]
        items = [(name, digest) for name, digest in listed.items() if isinstance(name, str)]
    except (OSError, ValueError, KeyError, AttributeError):
        return
    dirs = set()
    for name, digest in items:
        rel = Path(name)
        if rel.is_absolute() or ".." in rel.parts or not rel.parts:
            continue
        p = folder / rel
        if any(q.is_symlink() for q in [p, *p.parents] if folder in q.parents):
            continue
        with contextlib.suppress(OSError):
            if p.is_file() and _digest(p) == digest:
                p.unlink()
                dirs.update(q for q in p.parents if folder in q.parents)
    with contextlib.suppress(OSError):
        (folder / MANIFEST).unlink()
    for d in [*sorted(dirs, key=lambda q: -len(q.parts)), folder]:
        with contextlib.suppress(OSError):
            d.rmdir()


def _leftovers(parent: Path, name: str, tag: str):
    """The hidden folders of earlier reports of `name` on this host, of kind `tag`, whose process is gone."""
    host = socket.gethostname()
    for p in parent.glob(f".{glob.escape(name)}{tag}{glob.escape(host)}-*"):
        pid = p.name[len(f".{name}{tag}{host}-"):].split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)) and p.is_dir() and not p.is_symlink():
            yield p


def _recover(out: Path) -> None:
    """Put back at `out` an old report that a report stopped between its two renames left aside (`_replacing`)."""
    if out.exists() or out.is_symlink() or not out.parent.is_dir():
        return
    for p in sorted(_leftovers(out.parent, out.name, OLD_TAG)):
        if (p / out.name).is_dir():
            os.rename(p / out.name, out)
            with contextlib.suppress(OSError):
                p.rmdir()
            return


def _remove_leftovers(parent: Path, name: str) -> None:
    """Remove what earlier reports of `name` whose process (on this host) is gone left beside it: their
    unfinished folders, and old reports set aside (once a report is at `out`: `_recover` runs first)."""
    for p in _leftovers(parent, name, TMP_TAG):
        if (p / MANIFEST).exists():
            _remove_report(p)  # a finished report, swapped out: only what its manifest names
        else:
            shutil.rmtree(p, ignore_errors=True)
    for p in _leftovers(parent, name, OLD_TAG):
        if (p / name).is_dir():
            _remove_report(p / name)
        with contextlib.suppress(OSError):
            p.rmdir()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


#: The periodic gaits' work handed to a forked process (`_forked`): set just before the fork, which inherits it.
_PENDING = None


def _find_gaits(data: list[RunData], top: int) -> list[list[dict]]:
    """Each run's periodic gaits (`figures.gaits_of`: the fixed points of its longest distinct brachiators)."""
    return [figures.gaits_of(r, top=top) for r in data]


def _forked(conn, parent: int) -> None:
    """The forked process: find `_PENDING`'s gaits and send back ("ok", rows) or ("error", exception)."""
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; it kills this process as it stops
    os.environ.pop("BRACHIATE_CRASH_AT", None)  # crash points count the report's own operations (runs.file_op):
    # this process writes nothing
    try:
        result = ("ok", _find_gaits(*_PENDING))
    except BaseException as e:  # noqa: BLE001 - every error is the caller's, raised there
        result = ("error", e)
    try:
        conn.send(result)
    except Exception as e:  # noqa: BLE001 - an exception that does not pickle
        conn.send(("error", RuntimeError(f"finding the periodic gaits failed: {type(result[1]).__name__}: {e}")))
    conn.close()


@contextlib.contextmanager
def _gaits_beside(data: list[RunData], top: int):
    """Yield a function that returns `_find_gaits(data, top)`; on a machine of 2 cores or more with fork, the
    gaits (the fixed points, the report's longest step) are found meanwhile in a forked process (the same code on
    the same state: the same rows), while this one imports the statistics and makes the claims, the charts,
    the linked scatter and the page; else found when asked, here. The forked process ends with this one
    (`die_with_parent`), and is killed if this block is left by an exception (a signal too)."""
    global _PENDING
    import multiprocessing

    if (os.cpu_count() or 1) < 2 or "fork" not in multiprocessing.get_all_start_methods() or \
            os.environ.get("BRACHIATE_REPORT_SERIAL"):
        yield lambda: _find_gaits(data, top)
        return
    ctx = multiprocessing.get_context("fork")
    _PENDING = (data, top)
    receive, send = ctx.Pipe(duplex=False)
    worker = ctx.Process(target=_forked, args=(send, os.getpid()), daemon=True)
    try:
        worker.start()
        send.close()

        def found():
            try:
                kind, value = receive.recv()
            except EOFError:
                worker.join()
                raise RuntimeError(f"the process finding the periodic gaits died (exit status {worker.exitcode})") \
                    from None
            worker.join()
            if kind == "error":
                raise value
            for run, rows in zip(data, value, strict=True):  # what the gaits' figure reads (`figures.gaits_of`)
                figures.remember_gaits(run, top, rows)
            return value

        yield found
    finally:
        _PENDING = None
        if worker.pid is not None and worker.is_alive():
            worker.kill()
            worker.join()
        receive.close()


#: The width of the report's best.gif [px], when it is asked for (`animation_seconds`): its text readable.
GIF_WIDTH = 640

#: The figure that reads the periodic gaits: drawn once they are found (`_gaits_beside`).
AFTER_GAITS = ("periodicity_vs_multiplier",)


def _figure(spec: figures.FigureSpec, data, base: Path) -> dict:
    """What the page shows of a figure: its chart, drawn by the page (`charts`), where it has one; else its PNG
    at the screen's resolution (`_image`, matplotlib), saved beside the report."""
    from . import charts

    if spec.name not in charts.CHARTS:
        return _image(spec, spec.draw(data), base)
    chart = charts.chart(spec.name, data)
    return {"name": spec.name, "caption": spec.caption, "png": None, "width": None, "height": None,
            "chart": json_safe(chart), "empty": None if chart is not None else spec.empty}


def _run_figures(data: list[RunData], names: list[str], out: Path, *, after_gaits: bool) -> list[dict]:
    """The run figures of each run (those of `AFTER_GAITS` if `after_gaits`, else the others): per run, its
    figures by name."""
    per_run = []
    for run, name in zip(data, names, strict=True):
        where = out if len(data) == 1 else out / name
        per_run.append({spec.name: _figure(spec, run, where / spec.name) for spec in figures.registered("run")
                        if (spec.name in AFTER_GAITS) == after_gaits})
    return per_run


def _write(data: list[RunData], names: list[str], out: Path, *, animation_seconds: float | None, gaits_per_run: int,
           video: tuple[float, int] | None = None, note: str | None = None, step=lambda text: None) -> None:
    """Every file of the report, into the (new, empty) folder `out`."""
    step(f"simulating the best brachiator{'s' if len(data) > 1 else ''}")  # every folder read and checked by now
    for r in data:
        _ = r.best_result  # simulated once, before the fork: both processes read it
    step("periodic gaits (fixed points of the swing map), the claims and the figures")
    with _gaits_beside(data, gaits_per_run) as found:
        _write_rest(data, names, out, found, animation_seconds=animation_seconds, gaits_per_run=gaits_per_run,
                    video=video, note=note, step=step)


def _write_rest(data, names, out, found, *, animation_seconds, gaits_per_run, video, note, step) -> None:
    from .claims import claims, correlations

    best_run = max(data, key=lambda r: r.best_result.distance)
    if animation_seconds is not None:
        from .animation import animate

        step(f"best.gif ({animation_seconds:g} s)")
        animate(best_run, out / "best", seconds=animation_seconds, width=GIF_WIDTH)
    if video is not None:
        from .animation import animate

        step("best.mp4 (the whole run)")
        animate(best_run, out / "best", seconds=None, fps=video[0], width=video[1], formats=("mp4",))

    corr = correlations(data)
    table = claims(data, corr)
    runs.write_json(out / "correlations.json", json_safe(corr))
    runs.write_json(out / "claims.json", [c.to_dict() for c in table])
    runs.atomic_write(out / "claims.md", claims_markdown(table).encode())
    measures = [_best_measures(r) for r in data]
    runs.write_json(out / "best_measures.json", json_safe(measures))

    before = _run_figures(data, names, out, after_gaits=False)
    player = [player_data(r) for r in data]
    # the figures of the runs together (one, from the runs' tables)
    together = {spec.name: _figure(spec, data, out / spec.name) for spec in figures.registered("runs")}
    scatter = linked_scatter(data)
    gaits = [row for rows in found() for row in rows]
    runs.write_json(out / "periodic.json", json_safe(gaits))
    after = _run_figures(data, names, out, after_gaits=True)
    per_run = [{**a, **b} for a, b in zip(before, after, strict=True)]
    sections = [(name, run, imgs) for name, run, imgs in zip(names, data, per_run, strict=True)]
    step("report.html")
    page = _html(sections, measures, table, corr, player, names, gaits, together, note, scatter=scatter,
                 gaits_per_run=gaits_per_run)
    runs.atomic_write(out / "report.html", page.encode())


def linked_scatter(data: list[RunData]):
    """The hook of the linked scatter (every brachiator of the runs; a click plays it): its HTML fragment,
    from `brachiate.analysis.linked.report_fragment(data)` where that module is installed, else None (the
    page then has no such section). The fragment is placed as it is (it is the module's to escape)."""
    try:
        from . import linked
    except ImportError:
        return None
    import markupsafe

    html = linked.report_fragment(data)
    return None if html is None else markupsafe.Markup(html)


def _corr_rows(corr: dict) -> list[dict]:
    """The correlations as descriptions of each run's points (r, ρ, n): no p-value and no interval, since a
    run's points are not independent (fig. 5's are one a generation of one population); the claims table
    holds the test of each claim."""
    rows = []
    for fig, label in (("fig5", "mean periodicity ~ mean distance, one point a generation"),
                       ("fig6", "efficiency ~ periodicity, the last generation")):
        for name, c in corr[fig].items():
            rows.append({"figure": fig, "pair": label, "run": name, "n": c["n"], "Pearson r": c["pearson"],
                         "Spearman ρ": c["spearman"]})
    return rows


#: The periodic-gait table's columns: (heading, key of evolved_gaits' row); the rest is in periodic.json.
GAIT_COLUMNS = (
    ("run", "run"), ("brachiator", "index"), ("distance [m]", "distance"), ("periodicity P", "periodicity"),
    ("max |μ|", "spectral_radius"), ("stable", "stable"), ("turn per swing [°]", "rotation_deg"),
    ("last grab state → s*", "last_state_distance"), ("settled on s*", "settled"),
    ("most periodic at period k", "best_period"),
)


def _gait_rows(gaits: list[dict]) -> list[dict]:
    """One row a brachiator whose nearest fixed point was found (the others are counted, not listed)."""
    return [{head: g[key] for head, key in GAIT_COLUMNS} for g in gaits if g["converged"]]


def _html(sections, measures, table, corr, player, names, gaits, together, note=None, scatter=None,
          gaits_per_run=figures.GAITS_PER_RUN) -> str:
    claims_cols = ["claim", "the paper's words", "read as", "measured", "holds"]
    claims_rows = [dict(zip(claims_cols, (c.key, c.paper, c.reading, c.measured, c.verdict), strict=True))
                   for c in table]
    unfinished = [(name, run.progress) for name, run, _ in sections if run.progress is not None]
    progress = "; ".join(f"{name + ': ' if len(sections) > 1 else ''}in progress: generation {g} of {n}"
                         for name, (g, n) in unfinished)
    sizes = sorted({(run.config.population, run.config.generations) for _, run, _ in sections})
    gait_rows = _gait_rows(gaits)
    one = len(sections) == 1  # one run: every figure in the registry's order; several: each run's, then theirs
    run_sections = []
    for name, run, imgs in sections:
        shown_here = [{**imgs, **together}[s.name] for s in figures.registered(None if one else "run")]
        run_sections.append({"name": name, "algorithm": run.config.algorithm, "preset": run.config.preset,
                             "seed": run.config.seed, "population": run.config.population,
                             "generations": run.config.generations, "images": shown_here})
    charts = {}
    for img in [i for section in run_sections for i in section["images"]] + list(together.values()):
        if img.get("chart") is not None and "key" not in img:
            img["key"] = str(len(charts))
            charts[img["key"]] = img["chart"]
    return render(
        "run.html", charts=charts,
        title=f"brachiate report: {', '.join(names)}", refresh=REFRESH_S if unfinished else None,
        progress=progress + (" (committed generations; this page reloads itself every "
                             f"{REFRESH_S} s, `brachiate watch` rewrites it)" if unfinished else ""), names=names,
        claims_rows=claims_rows, claims_cols=claims_cols, sizes=", ".join(f"{p} × {g}" for p, g in sizes),
        measures=measures, measure_cols=list(measures[0]),
        corr_rows=_corr_rows(corr), gait_rows=gait_rows, gait_cols=[h for h, _ in GAIT_COLUMNS],
        gaits_left_out=len(gaits) - len(gait_rows), gaits_total=len(gaits), gaits_per_run=gaits_per_run,
        together=[] if one else [together[s.name] for s in figures.registered("runs")], sections=run_sections,
        player=json_safe(player), pooled_note=note, scatter=scatter,
    )
