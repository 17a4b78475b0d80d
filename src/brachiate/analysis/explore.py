"""`brachiate explore`: a local web app of a run's or a sweep's brachiators, with linked views (docs/explore.md).

A small ASGI app (Starlette, served by uvicorn; the `explore` extra) bound to 127.0.0.1. Its page is the
linked scatter of `analysis.linked`, whose script and style are inline: the page loads nothing but the
app's own JSON API.

- ``GET /api/points``: the scatter (every individual of every generation) and the run's version;
- ``GET /api/individuals/{row}``: row `row` of individuals.parquet: genome, measures, and the trajectory
  simulated again by the numba core; a row that does not exist is a 404 with a JSON body;
- ``GET /api/individuals/{row}/fixed_point``: the return map's nearest fixed point
  (`return_map.nearest_fixed_point`);
- ``GET /api/status``: what the run is now (running and its committed generations, finished, changed
  under the server, deleted or damaged); the page polls it, as `brachiate watch` polls the commit record.

A sweep folder's page is a table of its runs (their cells, status and the study's claims, each measured
on the run), each linking to the run's own view under ``/runs/NAME/``.
"""

from __future__ import annotations

import errno
import hashlib
import html
import socket
import threading
import time
from pathlib import Path

from .. import runs
from .linked import API_FPS, LinkedError, brachiator, fragment, genome_of, matching_front, points, reference_points

HOST = "127.0.0.1"
#: How often the page asks the server what the run is now [ms].
POLL_MS = 2000
#: What `pip install` needs for `brachiate explore`.
EXTRA = "pip install 'brachiate[explore]'"


class ExploreError(ValueError):
    """A folder that cannot be explored, a port that cannot be had, or the explorer's extra missing."""


def check_extra() -> None:
    """ExploreError in one line unless Starlette and uvicorn (the `explore` extra) are installed."""
    try:
        import starlette  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError as e:
        raise ExploreError(f"explore needs the explore extra ({e.name} is not installed): {EXTRA}") from None


def kind_of(folder: Path) -> str:
    """"run" or "sweep"; ExploreError naming the folder when it is neither."""
    if not folder.exists():
        raise ExploreError(f"{folder}: no such folder")
    if not folder.is_dir():
        raise ExploreError(f"{folder}: not a folder (give a run folder or a sweep folder)")
    if (folder / "sweep.parquet").is_file():
        return "sweep"
    if (folder / runs.CONFIG).is_file():
        return "run"
    raise ExploreError(f"{folder}: not a run folder or a sweep folder (no {runs.CONFIG}, no sweep.parquet)")


def _stat(path: Path):
    try:
        s = path.stat()
    except OSError:
        return None
    return (s.st_ino, s.st_size, s.st_mtime_ns)


def _extends(old: dict, new: dict) -> bool:
    """Whether the individuals `new` begin with those of `old` (the run went on, as a run does)."""
    import numpy as np

    n = len(old["generation"])
    same = (np.array_equal(old[k], new[k][:n], equal_nan=k != "generation")
            for k in ("generation", "distance", "efficiency"))
    return len(new["generation"]) >= n and all(same)


class RunView:
    """One run folder as the server shows it: read again whenever its files change under the server."""

    def __init__(self, folder: Path, fronts=()) -> None:
        self.folder = folder
        self.fronts = tuple(fronts)
        self.lock = threading.Lock()
        self.print = None
        self.run = None  # the RunData last read, None before the first generation commits
        self.version = None
        self.state = "waiting"
        self.message = ""
        self.changed_at = None
        self.reference = None
        self.seen = None  # the individuals last read, kept when the folder goes: what a new one is compared with
        self.refresh()

    def fingerprint(self):
        if not self.folder.is_dir():
            return None
        files = (runs.CONFIG, runs.CHECKPOINT_STATE, runs.INDIVIDUALS, runs.GENERATIONS, runs.BEST)
        return tuple(_stat(self.folder / f) for f in files)

    def refresh(self) -> None:
        """Read the run again if its files changed since it was read; set state and message."""
        from .data import load

        with self.lock:
            fp = self.fingerprint()
            if fp is not None and fp == self.print:
                return
            self.print = fp
            if fp is None:
                self.state = "deleted"
                self.message = (f"{self.folder} was deleted (or moved) under the explorer: the page shows what was "
                                "read before; a click asks for what is no longer there")
                self.run = None
                return
            try:
                run = load(self.folder)
            except runs.RunFolderError as e:
                if self.run is None and "no generation committed" in str(e):
                    self.state, self.message = "waiting", f"{self.folder}: waiting for the first generation to commit"
                else:
                    self.state = "damaged"
                    self.message = f"{runs.one_line(str(e))}: the page shows what was read before"
                    self.run = None
                return
            except (OSError, ValueError) as e:  # a file replaced while it was read: try again at the next poll
                self.print = None
                self.state, self.message = "damaged", f"{self.folder}: unreadable now ({runs.one_line(str(e))})"
                return
            old = self.seen
            self.run, self.seen = run, run.individuals
            self.version = hashlib.sha256(repr(fp).encode()).hexdigest()[:12]
            if self.reference is None and self.fronts:
                self.reference = reference_points(matching_front(run.config, self.fronts))
            grew = old is not None and _extends(old, run.individuals)
            if run.progress is not None:
                done, total = run.progress
                self.state = "running"
                self.message = (f"{run.name}: running, generation {done} of {total} committed (this page follows "
                                "it; a run that was stopped goes on with brachiate evolve --resume RUN_DIR)")
            else:
                self.state = "finished"
                self.message = f"{run.name}: finished, {run.last_generation + 1} generations"
            if old is not None and not grew:
                self.state = "changed"
                self.changed_at = time.strftime("%H:%M:%S")
                self.message = (f"{run.name} changed under the explorer at {self.changed_at} (its files were "
                                "replaced): read again, the scatter redrawn")

    def points(self) -> dict:
        run = self.run
        return {"name": run.name, "points": points(run.individuals), "last_generation": run.last_generation,
                "reference": self.reference, "version": self.version}

    def status(self) -> dict:
        return {"state": self.state, "message": self.message, "version": self.version,
                "generation": None if self.run is None else self.run.last_generation,
                "finished": self.state == "finished"}


def _json(doc, status: int = 200):
    from starlette.responses import JSONResponse

    return JSONResponse(runs.json_safe(doc), status_code=status)


def _error(message: str, status: int):
    return _json({"error": message, "status": status}, status)


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title><link rel="icon" href="data:,">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; connect-src 'self'; img-src data:;
 style-src 'unsafe-inline'; script-src 'unsafe-inline'">
<style>body {{ font: 14px/1.4 system-ui, sans-serif; margin: 16px 24px; }} table {{ border-collapse: collapse; }}
td, th {{ border: 1px solid #ccc; padding: 2px 6px; text-align: left; }} .yes {{ background: #cfc; }}
.no {{ background: #fcc; }} .na {{ color: #888; }}</style></head>
<body><h1>{title}</h1>{nav}{body}</body></html>
"""


def _page(title: str, body: str, nav: str = "") -> str:
    return PAGE.format(title=html.escape(title), nav=nav, body=body)


def run_routes(view: RunView, prefix: str = ""):
    """The routes of one run's view, under `prefix` ("" or "/runs/NAME")."""
    from starlette.concurrency import run_in_threadpool
    from starlette.responses import HTMLResponse
    from starlette.routing import Route

    async def page(request):
        await run_in_threadpool(view.refresh)
        data = {"name": view.folder.name, "points": {k: [] for k in ("generation", "index", "rank", "distance",
                                                                    "efficiency", "periodicity")},
                "last_generation": 0, "api": f"{prefix}/api", "poll_ms": POLL_MS, "version": None,
                "notice": f"{view.folder}: every individual of every generation. Click a point to see it move."}
        if view.run is not None:
            data.update(view.points())
        data["status"] = view.message
        nav = '<p><a href="/">the sweep</a></p>' if prefix else ""
        return HTMLResponse(_page(f"brachiate explore: {view.folder.name}", fragment(data), nav))

    def current(request):
        view.refresh()
        if view.run is None:
            return None, _error(view.message or "nothing committed yet", 410 if view.state == "deleted" else 503)
        v = request.query_params.get("v")
        if v and v != view.version:
            return None, _error("the run changed since the page read it: the page reads it again", 409)
        return view.run, None

    def individual(request):
        run, err = current(request)
        if err is not None:
            return err
        try:
            row = int(request.path_params["row"])
            doc = brachiator(run.individuals, row, body=run.config.body, settings=run.config.simulation, fps=API_FPS)
        except (LinkedError, ValueError) as e:
            return _error(str(e), 404)
        doc["run"] = run.name
        return _json(doc)

    def fixed_point(request):
        from ..genome import split
        from ..return_map import nearest_fixed_point

        run, err = current(request)
        if err is not None:
            return err
        try:
            genome = genome_of(run.individuals, int(request.path_params["row"]))
        except (LinkedError, ValueError) as e:
            return _error(str(e), 404)
        import numpy as np

        fp, start, k = nearest_fixed_point(genome, body=run.config.body, settings=run.config.simulation)
        doc = fp.to_dict()
        doc["newton_start"] = [float(x) for x in start]
        doc["newton_start_swing"] = int(k)
        start0 = split(np.asarray(genome)).start
        doc["start_distance"] = float(np.linalg.norm(start0 - fp.state)) if fp.converged else None
        return _json(doc)

    def points_(request):
        run, err = current(request)
        return err if err is not None else _json(view.points())

    def status(request):
        view.refresh()
        return _json(view.status())

    return [
        Route(f"{prefix}/", page),
        Route(f"{prefix}/api/points", points_),
        Route(f"{prefix}/api/status", status),
        Route(f"{prefix}/api/individuals/{{row}}", individual),
        Route(f"{prefix}/api/individuals/{{row}}/fixed_point", fixed_point),
    ]


def _sweep_rows(folder: Path) -> list[dict]:
    from ..runs import read_table

    return read_table(folder / "sweep.parquet").to_pylist()


class SweepView:
    """A sweep folder: its runs' table, with the study's claims measured on each finished run (cached)."""

    def __init__(self, folder: Path, fronts=()) -> None:
        self.folder = folder
        self.fronts = tuple(fronts)
        self.views: dict[str, RunView] = {}
        self.claims: dict[str, tuple] = {}
        self.lock = threading.Lock()

    def view(self, name: str) -> RunView | None:
        with self.lock:
            if name not in self.views:
                folder = self.folder / name
                if not (folder / runs.CONFIG).is_file() or "/" in name or name in ("", ".", ".."):
                    return None
                self.views[name] = RunView(folder, self.fronts)
            return self.views[name]

    def _claims(self, name: str, view: RunView) -> dict | None:
        """The study's claims measured on one finished run (cached by its version), None before it finishes."""
        from .study import run_claims

        if view.run is None or view.run.progress is not None:
            return None
        key = (name, view.version)
        if key not in self.claims:
            try:
                self.claims[key] = run_claims(view.run)
            except Exception as e:  # a claim that cannot be measured on this run: said in its row
                self.claims[key] = {"error": (runs.one_line(str(e)), False)}
        return self.claims[key]

    def page(self) -> str:
        """The sweep's runs, cell by cell (seeds of a cell side by side), each claim measured on each run; and
        each cell's count of runs where each claim holds."""
        from .study import CLAIMS

        title = f"brachiate explore: {self.folder.name}"
        try:
            rows = _sweep_rows(self.folder)
        except (OSError, ValueError) as e:
            where, why = html.escape(str(self.folder / "sweep.parquet")), html.escape(str(e))
            return _page(title, f"<p>{where}: unreadable ({why})</p>")
        grid = [k for k in (rows[0] if rows else {}) if k.startswith("grid.")]
        factors = [k for k in grid if k != "grid.seed"]
        rows.sort(key=lambda r: tuple(str(r[k]) for k in factors))  # stable: seeds in sweep order
        keys = list(CLAIMS)
        claim_heads = "".join(f'<th title="{html.escape(CLAIMS[k])}">{html.escape(k)}</th>' for k in keys)
        head = ("<tr><th>run</th>" + "".join(f"<th>{html.escape(k[5:])}</th>" for k in grid)
                + f"<th>status</th>{claim_heads}</tr>")
        body, tally = [], {}
        for r in rows:
            name = str(r["run"])
            view = self.view(name) if (self.folder / name).is_dir() else None
            link = f'<a href="/runs/{html.escape(name)}/">{html.escape(name)}</a>' if view else html.escape(name)
            cells = "".join(f"<td>{html.escape(str(r[k]))}</td>" for k in grid)
            got = self._claims(name, view) if view is not None else None
            cell = ", ".join(f"{k[5:]}={r[k]}" for k in factors) or "all"
            if got is not None:
                claims = ""
                for k in keys:
                    v, holds = got.get(k, (float("nan"), False))
                    measured = isinstance(v, float) and v == v
                    claims += (f'<td class="{"yes" if holds else "no"}">{v:.3g}</td>' if measured
                               else '<td class="na" title="not measured here">–</td>')
                    if measured:
                        n, h = tally.setdefault(cell, {}).get(k, (0, 0))
                        tally[cell][k] = (n + 1, h + bool(holds))
            else:
                claims = f'<td colspan="{len(keys)}">{html.escape(view.message if view else "no folder")}</td>'
            body.append(f"<tr><td>{link}</td>{cells}<td>{html.escape(str(r.get('status')))}</td>{claims}</tr>")
        cells_table = "".join(
            f"<tr><td>{html.escape(cell)}</td>" + "".join(
                f"<td>{got[k][1]} of {got[k][0]}</td>" if k in got else "<td>–</td>" for k in keys) + "</tr>"
            for cell, got in tally.items())
        legend = "".join(f"<li><b>{html.escape(k)}</b>: {html.escape(v)}</li>" for k, v in CLAIMS.items())
        text = (f"<p>{len(rows)} runs of the sweep {html.escape(str(self.folder))}, cell by cell: each run's grid "
                "values, its status, and each claim of the study measured on that run (green: it holds on that run; "
                "a dash: not measured here: beats_chance needs the study's null model, <code>brachiate study "
                "SWEEP_DIR</code>, whose verdicts pool each cell's runs). A run's name opens its view.</p>"
                f"<table>{head}{''.join(body)}</table>"
                f"<h2>The cells side by side</h2><p>Runs of each cell where each claim holds.</p>"
                f"<table><tr><th>cell</th>{claim_heads}</tr>{cells_table}</table>"
                f"<h2>The claims</h2><ul>{legend}</ul>")
        return _page(title, text)


def make_app(folder: str | Path, *, fronts=()):
    """The ASGI app exploring `folder` (a run or a sweep); ExploreError if it is neither."""
    check_extra()
    from starlette.applications import Starlette
    from starlette.concurrency import run_in_threadpool
    from starlette.exceptions import HTTPException
    from starlette.responses import HTMLResponse
    from starlette.routing import Route

    folder = Path(folder)
    kind = kind_of(folder)

    async def not_found(request, exc):
        code = getattr(exc, "status_code", 404)
        return _error(f"{request.url.path}: {'no such page' if code == 404 else exc.detail}", code)

    async def server_error(request, exc):  # a bug: one line in the page and the log, never a traceback
        import sys

        print(f"brachiate explore: error: {request.url.path}: {type(exc).__name__}: {runs.one_line(str(exc))}",
              file=sys.stderr, flush=True)
        return _error(f"{type(exc).__name__}: {runs.one_line(str(exc))}", 500)

    handlers = {HTTPException: not_found, 404: not_found, Exception: server_error}
    if kind == "run":
        view = RunView(folder, fronts)
        if view.state == "damaged":
            raise ExploreError(view.message.split(": the page shows")[0])
        return _local_only(Starlette(routes=run_routes(view), exception_handlers=handlers))

    sweep = SweepView(folder, fronts)

    async def sweep_page(request):
        return HTMLResponse(await run_in_threadpool(sweep.page))

    main = Starlette(routes=[Route("/", sweep_page)], exception_handlers=handlers)
    apps: dict[str, Starlette] = {}

    async def app(scope, receive, send):
        """A run's view under /runs/NAME/, made when first asked; the sweep's table at /."""
        parts = scope.get("path", "").split("/")
        if scope["type"] == "http" and len(parts) > 3 and parts[1] == "runs":
            name = parts[2]
            if name not in apps:
                view = await run_in_threadpool(sweep.view, name)
                if view is not None:
                    apps[name] = Starlette(routes=run_routes(view, f"/runs/{name}"), exception_handlers=handlers)
            if name in apps:
                return await apps[name](scope, receive, send)
        return await main(scope, receive, send)

    return _local_only(app)


def _local_only(app):
    """`app`, answering only requests addressed to this machine by name (Host 127.0.0.1 or localhost): a web
    page elsewhere that resolves its own name to 127.0.0.1 (DNS rebinding) gets a 400, not the run."""
    from starlette.middleware.trustedhost import TrustedHostMiddleware

    return TrustedHostMiddleware(app, allowed_hosts=[HOST, "localhost"])


def bind(port: int) -> socket.socket:
    """A listening socket on 127.0.0.1:`port` (0: a free port); ExploreError naming the address if taken."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ExploreError(f"--port must be a port number in [0, 65535] (0: a free one), got {port!r}")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.bind((HOST, port))
        sock.listen(128)
    except OSError as e:
        sock.close()
        if e.errno == errno.EADDRINUSE:
            raise ExploreError(f"{HOST}:{port} is in use (another server listens there): choose another --port, "
                               "or leave --port out for a free one") from None
        raise ExploreError(f"{HOST}:{port}: cannot listen there ({e.strerror or e})") from None
    sock.set_inheritable(True)
    return sock


def _warm_up() -> None:
    """numba's recording kernel loaded from its cache while the page loads, not at the first click."""
    from ..simulation import simulate

    simulate([0.5] + [0.0] * 24, record=True, record_every=20)


def serve(folder: str | Path, *, port: int = 0, fronts=(), on_ready=None) -> None:
    """Explore `folder` at http://127.0.0.1:PORT/ until stopped; `on_ready(url)` once it listens.

    Everything is checked before the port is taken: the extra, the folder; then the port."""
    import uvicorn

    app = make_app(folder, fronts=fronts)
    sock = bind(port)
    threading.Thread(target=_warm_up, daemon=True).start()
    url = f"http://{HOST}:{sock.getsockname()[1]}/"
    config = uvicorn.Config(app, log_level="warning", access_log=False, lifespan="off",
                            timeout_graceful_shutdown=1)
    server = uvicorn.Server(config)
    if on_ready is not None:
        on_ready(url)
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
