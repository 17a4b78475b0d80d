"""`brachiate explore` and the linked scatter (docs/explore.md): the installed command's bad input, its JSON API,
and both pages in a real browser (Debian's chromium, driven by Playwright): the explorer on a run that is
still running, then finishes, then is deleted; and report.html, with no server and no request."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import socket
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import brachiate
from brachiate import runs
from brachiate.evolution import preset

CHROMIUM = Path("/usr/bin/chromium")
GENERATIONS = 4


class _Stop(Exception):
    pass


def _stop_after(g: int):
    def hook(row):
        if row["generation"] == g:
            raise _Stop

    return hook


@pytest.fixture(scope="module")
def stopped_run(tmp_path_factory) -> Path:
    """A small run stopped after 2 of its 4 generations (what a running run has committed)."""
    folder = tmp_path_factory.mktemp("explore") / "run"
    cfg = dataclasses.replace(preset("default"), population=16, generations=GENERATIONS, seed=1)
    with pytest.raises(_Stop):
        brachiate.evolve(cfg, out=folder, on_generation=_stop_after(1))
    return folder


@pytest.fixture(scope="module")
def finished_run(stopped_run, tmp_path_factory) -> Path:
    """The same run, resumed to its end."""
    folder = tmp_path_factory.mktemp("finished") / "run"
    shutil.copytree(stopped_run, folder)
    brachiate.resume(folder)
    return folder


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.is_file():
        pytest.fail("Debian's chromium is needed at /usr/bin/chromium for this test: `apt-get install chromium`")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM),
                              args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                                    "--disable-background-networking", "--disable-component-update",
                                    "--disable-sync"])
        try:
            yield b
        finally:
            b.close()


def _start(cli, folder: Path, *extra) -> tuple[subprocess.Popen, str]:
    """`brachiate explore FOLDER` through the installed command; (process, its address) once it listens."""
    proc = subprocess.Popen([cli, "explore", str(folder), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    line = proc.stdout.readline()
    assert line.startswith("explore: http://127.0.0.1:"), (line, proc.stderr.read() if proc.poll() else "")
    return proc, line.split()[1]


def _stop(proc: subprocess.Popen) -> str:
    proc.terminate()
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


def _get(url: str) -> tuple[int, dict]:
    try:
        with urllib.request.urlopen(url, timeout=30) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def _table(folder: Path) -> dict:
    from brachiate.analysis.data import load

    return load(folder).individuals


def test_explore_bad_input_is_one_line(cli, stopped_run, tmp_path):
    r = subprocess.run([cli, "explore", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert (r.returncode, r.stdout, r.stderr.count("\n")) == (2, "", 1), r.stderr
    assert "not a run folder or a sweep folder" in r.stderr and str(tmp_path) in r.stderr
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        r = subprocess.run([cli, "explore", str(stopped_run), "--port", str(port)], capture_output=True, text=True,
                           timeout=120)
    assert (r.returncode, r.stdout, r.stderr.count("\n")) == (2, "", 1), r.stderr
    assert f"127.0.0.1:{port} is in use" in r.stderr


def test_without_the_extra_explore_says_how_to_install_it(stopped_run, monkeypatch):
    from typer.testing import CliRunner

    from brachiate.cli import app

    monkeypatch.setitem(sys.modules, "starlette", None)  # unimportable, as where the extra is not installed
    r = CliRunner().invoke(app, ["explore", str(stopped_run)])
    out = r.stderr if hasattr(r, "stderr") and r.stderr else r.output
    assert r.exit_code == 2 and out.count("\n") == 1, out
    assert out.startswith("brachiate: error: explore needs the explore extra")
    assert "pip install 'brachiate[explore]'" in out


def test_the_explorer_in_a_real_browser(cli, stopped_run, browser, tmp_path):
    """Live while the run runs, a click shows that brachiator, GENOME.json simulates to the table's measures,
    the API's errors are JSON, a deleted run is said to be deleted, and no request leaves 127.0.0.1."""
    folder = tmp_path / "run"
    shutil.copytree(stopped_run, folder)
    proc, url = _start(cli, folder)
    errors, requests = [], []
    try:
        status, doc = _get(url + "api/status")
        assert status == 200 and doc["state"] == "running" and "generation 2 of 4" in doc["message"]
        n = len(_table(folder)["generation"])
        assert _get(url + f"api/individuals/{n}") == (404, {"error": f"no individual at row {n} (the run has rows "
                                                                     f"0 to {n - 1})", "status": 404})
        for bad in ("-1", "x", "1e3"):
            status, doc = _get(url + f"api/individuals/{bad}")
            assert status == 404 and "error" in doc, bad

        page = browser.new_context(bypass_csp=True, accept_downloads=True).new_page()  # for Playwright's probes
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("request", lambda r: requests.append(r.url))
        page.goto(url)
        page.wait_for_function("Object.keys(window.brachiateLinked.views).length === 1")
        assert page.locator("svg.bl-de circle.pt").count() == n
        assert "running" in page.locator(".bl-status").inner_text()

        brachiate.resume(folder)  # the run goes on to its end: the page follows it
        table = _table(folder)
        count = "document.querySelectorAll('svg.bl-de circle.pt').length"
        page.wait_for_function(f"{count} === {len(table['generation'])}", timeout=15000)
        page.wait_for_function("document.querySelector('.bl-status').textContent.includes('finished')")

        last = int(table["distance"].argmax())
        page.locator(f'svg.bl-de circle[data-row="{last}"]').click(force=True)
        page.wait_for_selector("canvas.bl-player")
        view = "Object.values(window.brachiateLinked.views)[0].state"
        row = page.evaluate(f"{view}.selected")  # the point under the click (another may lie on top of it)
        shown = page.locator(".bl-distance")
        assert float(shown.get_attribute("data-value")) == table["distance"][row]
        assert shown.inner_text() == f"{table['distance'][row]:.3f}"
        assert page.evaluate(f"{view}.shown.row") == row
        page.click(".bl-play")
        page.wait_for_function(f"{view}.frame > 3", timeout=10000)

        with page.expect_download() as download:
            page.click(".bl-save")
        saved = tmp_path / "GENOME.json"
        download.value.save_as(saved)
        from brachiate.genome_file import read_genome_file

        gf = read_genome_file(saved)
        res = brachiate.simulate(gf.genome, body=gf.body, settings=gf.settings)
        assert (res.distance, res.efficiency, res.swings) == (
            table["distance"][row], table["efficiency"][row], table["swings"][row])

        shutil.rmtree(folder)  # deleted under the server: the page says so
        page.wait_for_function("document.querySelector('.bl-status').textContent.includes('deleted')", timeout=15000)
        assert _get(url + "api/individuals/0")[0] == 410
        page.close()
    finally:
        log = _stop(proc)
    assert not errors, errors
    assert requests and all(u.startswith(url) or u.startswith("data:") for u in requests), requests
    assert "Traceback" not in log, log


def test_a_drag_over_the_scatter_lists_the_brachiators_inside_it(cli, finished_run, browser):
    """A drag over a region of the (D, η) plot selects exactly the table's individuals inside it, lists them (the
    longest first), and a click on a listed row shows that brachiator in the player."""
    table = _table(finished_run)
    d, e = table["distance"], table["efficiency"]
    region = [float(np.quantile(d[d > 0], 0.3)), float(d.max()) * 0.9, 0.0, float(np.quantile(e[np.isfinite(e)], 0.8))]
    proc, url = _start(cli, finished_run)
    errors = []
    try:
        page = browser.new_context(bypass_csp=True).new_page()
        page.on("pageerror", lambda ex: errors.append(str(ex)))
        page.goto(url)
        page.wait_for_function("Object.keys(window.brachiateLinked.views).length === 1")
        view = "Object.values(window.brachiateLinked.views)[0]"
        corners = page.evaluate(f"""([d0, d1, e0, e1]) => {{
            const s = {view}.scatters()[0], b = s.svg.getBoundingClientRect();
            const k = b.width / s.svg.viewBox.baseVal.width;
            return [b.left + k * s.X(d0), b.top + k * s.Y(e1), b.left + k * s.X(d1), b.top + k * s.Y(e0)];
        }}""", region)
        page.mouse.move(corners[0], corners[1])
        page.mouse.down()
        page.mouse.move((corners[0] + corners[2]) / 2, (corners[1] + corners[3]) / 2, steps=3)
        page.mouse.move(corners[2], corners[3], steps=3)
        page.mouse.up()
        brush = page.evaluate(f"{view}.state.brush")
        (d0, d1), (e0, e1) = brush["distance"], brush["y"]
        assert brush["plot"] == "bl-de" and np.allclose([d0, d1, e0, e1], region, rtol=0, atol=0.02 * region[1])
        inside = np.flatnonzero((d >= d0) & (d <= d1) & (e >= e0) & (e <= e1))
        assert sorted(brush["rows"]) == inside.tolist() and 0 < len(inside) < len(d)
        assert page.locator(".bl-count").inner_text().startswith(f"{len(inside)} brachiator")
        listed = [int(r) for r in page.locator("table.bl-picked tbody tr").evaluate_all(
            "rows => rows.map(r => r.dataset.row)")]
        assert len(listed) == min(20, len(inside)) and listed[0] == int(inside[np.argmax(d[inside])])
        page.locator("table.bl-picked tbody tr").nth(1 if len(listed) > 1 else 0).click()
        page.wait_for_selector("canvas.bl-player")
        row = listed[1 if len(listed) > 1 else 0]
        assert page.evaluate(f"{view}.state.shown.row") == row
        assert float(page.locator(".bl-distance").get_attribute("data-value")) == d[row]
        page.close()
    finally:
        _stop(proc)
    assert not errors, errors


def test_report_html_animates_any_front_member_with_no_request(finished_run, browser, tmp_path):
    from brachiate.analysis.report import write_report

    table = _table(finished_run)
    html = write_report([finished_run], tmp_path / "report", animation_seconds=0.5)
    url = html.resolve().as_uri()
    errors, requests = [], []
    page = browser.new_context(bypass_csp=True, accept_downloads=True).new_page()
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    page.goto(url)
    page.wait_for_function("window.brachiateLinked && Object.keys(window.brachiateLinked.views).length === 1")
    view = "Object.values(window.brachiateLinked.views)[0].state"
    embedded = page.locator("svg.bl-de circle.pt-embedded")
    assert embedded.count() >= GENERATIONS  # each generation's front, a member at least
    embedded.first.click(force=True)
    page.wait_for_selector("canvas.bl-player")
    row = page.evaluate(f"{view}.selected")
    assert table["rank"][row] == 1
    assert float(page.locator(".bl-distance").get_attribute("data-value")) == table["distance"][row]
    still = page.evaluate("document.querySelector('canvas.bl-player').toDataURL()")
    page.click(".bl-play")
    page.wait_for_function(f"{view}.frame > 3", timeout=10000)
    assert page.evaluate("document.querySelector('canvas.bl-player').toDataURL()") != still  # brachiator.js drew
    page.close()
    assert not errors, errors
    assert [u for u in requests if not u.startswith("data:")] == [url], requests


def test_the_brachiator_is_drawn_by_one_script_in_both_players():
    """templates/brachiator.js draws the brachiator: inline in the linked view's fragment (the explorer, the
    notebook, the report's scatter) and included by Jinja2 in the report's player; no other template draws it."""
    from brachiate.analysis import linked, report

    templates = Path(linked.__file__).parent / "templates"
    drawing = (templates / "brachiator.js").read_text(encoding="utf-8")
    assert "window.brachiateDraw = " in drawing
    assert report.environment().get_template("brachiator.js").render() == drawing  # included as it is
    assert '<script>{% include "brachiator.js" %}</script>' in (templates / "run.html").read_text(encoding="utf-8")
    assert drawing in linked.fragment({"name": "x"})
    for p in templates.iterdir():
        if p.name != "brachiator.js":
            text = p.read_text(encoding="utf-8")
            # a canvas drawn (charts.js draws SVG, its markers with Math.sin: not the brachiator)
            assert ".arc(" not in text and "getContext" not in text, p.name
    for name in ("linked.js", "run.html"):
        assert "window.brachiateDraw(canvas, {" in (templates / name).read_text(encoding="utf-8"), name


def test_the_notebook_shows_the_same_fragment(stopped_run):
    from brachiate.analysis.data import load

    run = load(stopped_run)
    html = run._repr_html_()
    assert html.startswith('<div class="brachiate-linked"') and "window.brachiateLinked.mount" in html
    assert "http" not in html and "<link" not in html  # it names no address: it loads nothing
    again = load(stopped_run)._repr_html_()
    assert again != html and len(again) == len(html)  # the same run, shown twice: two views, each its own id
    from brachiate.analysis.linked import run_fragment

    assert run_fragment(run) == run_fragment(load(stopped_run))  # the report's: the same run, the same bytes


def test_what_evolve_returns_shows_its_folders_fragment_in_a_notebook(tmp_path):
    """`brachiate.evolve(...)` in a notebook: the run's linked scatter, the same bytes as its folder read back
    gives (but its own id), and in memory, with no folder, named for its preset and seed."""
    from brachiate.analysis.data import RunData, load
    from brachiate.analysis.linked import run_fragment

    cfg = dataclasses.replace(preset("default"), population=8, generations=2, seed=4)
    done = brachiate.evolve(cfg, out=tmp_path / "run")
    html = done._repr_html_()
    assert html.startswith('<div class="brachiate-linked"') and "window.brachiateLinked.mount" in html
    assert run_fragment(RunData.of(done), uid="x") == run_fragment(load(tmp_path / "run"), uid="x")
    in_memory = brachiate.evolve(cfg)
    assert in_memory.folder is None and RunData.of(in_memory).name == "default-seed4"
    assert '{"name":"default-seed4",' in in_memory._repr_html_()


def test_a_run_view_follows_a_run_and_knows_a_changed_one(stopped_run, finished_run, tmp_path):
    from brachiate.analysis.explore import RunView

    folder = tmp_path / "run"
    shutil.copytree(stopped_run, folder)
    view = RunView(folder)
    assert view.state == "running" and view.run.last_generation == 1
    os.replace(folder / runs.CHECKPOINT_STATE, tmp_path / "state.json")  # a record replaced under it
    (folder / runs.CHECKPOINT_STATE).write_text("{")
    view.refresh()
    assert view.state == "damaged" and view.run is None
    os.replace(tmp_path / "state.json", folder / runs.CHECKPOINT_STATE)
    view.refresh()
    assert view.state == "running"
    shutil.rmtree(folder)
    shutil.copytree(finished_run, folder)  # it grew to its end: followed, not "changed"
    view.refresh()
    assert view.state == "finished" and view.run.last_generation == GENERATIONS - 1
    shutil.rmtree(folder)
    shutil.copytree(stopped_run, folder)  # replaced by fewer generations: changed under the viewer
    view.refresh()
    assert view.state == "changed" and "changed under the explorer" in view.message
    shutil.rmtree(folder)
    view.refresh()
    assert view.state == "deleted" and view.run is None


def _asgi_get(app, path: str, host: bytes = b"127.0.0.1:8000") -> tuple[int, bytes]:
    """GET `path` of an ASGI app in this process (no server, no socket)."""
    import asyncio
    from concurrent.futures import ThreadPoolExecutor

    sent = []

    async def receive():
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message):
        sent.append(message)

    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "GET", "scheme": "http",
             "path": path, "raw_path": path.encode(), "root_path": "", "query_string": b"",
             "headers": [(b"host", host)],
             "server": ("127.0.0.1", 80), "client": ("127.0.0.1", 1)}
    with ThreadPoolExecutor(1) as pool:  # a loop of its own: Playwright's runs in this thread
        pool.submit(asyncio.run, app(scope, receive, send)).result()
    return sent[0]["status"], b"".join(m.get("body", b"") for m in sent[1:])


def test_a_sweep_shows_its_runs_cell_by_cell(finished_run, tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from brachiate.analysis.explore import make_app

    sweep = tmp_path / "sweep"
    shutil.copytree(finished_run, sweep / "000-seed1")
    pq.write_table(pa.table({"run": ["000-seed1", "001-seed2"], "status": ["finished", "failed"],
                             "grid.seed": [1, 2]}), sweep / "sweep.parquet")
    app = make_app(sweep)
    status, page = _asgi_get(app, "/")
    assert status == 200 and b'<a href="/runs/000-seed1/">000-seed1</a>' in page
    assert b"<td>all</td>" in page and b"of 1</td>" in page  # the cell's tally of the one finished run
    status, body = _asgi_get(app, "/runs/000-seed1/api/status")
    assert status == 200 and json.loads(body)["state"] == "finished"
    status, body = _asgi_get(app, "/runs/001-seed2/api/status")  # listed, never made: no folder
    assert status == 404 and "error" in json.loads(body)
    assert _asgi_get(app, "/", host=b"rebound.example:8000")[0] == 400  # only this machine's own names
