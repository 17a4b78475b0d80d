"""The figure registry and what it feeds: the report's figures in the registry's order with their captions, at
the screen's resolution and shown at their natural size; `brachiate figures` at a paper's; and the findings of a
first-time reader of the report (labels, sizes, places, names)."""

from __future__ import annotations

import dataclasses
import os
import re
import stat
import subprocess
from pathlib import Path

import markupsafe
import numpy as np
import pytest
from PIL import Image

import brachiate
from brachiate import sweep
from brachiate.analysis import figures, placement, report
from brachiate.analysis.data import load_run
from brachiate.evolution import preset
from brachiate.runs import RunFolderError


def _small(run):
    """A figure of the test's own, cheap to draw: declared once, it must reach the report and the command."""
    fig = placement.new_figure(placement.ONE, margins=placement.ONE_AXES)
    ax = fig.add_subplot()
    ax.plot(run.generations["generation"], run.generations["max_distance"])
    return placement.finish(fig)


PROBE = figures.FigureSpec("probe_longest_distance", "The longest distance of each generation, a figure of the "
                           "tests.", 15, _small)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("run") / "small"
    brachiate.evolve(dataclasses.replace(preset("default"), population=12, generations=4, seed=5), out=folder)
    return folder


@pytest.fixture(scope="module")
def page(run_dir) -> Path:
    """The run's report, with the test's figure declared (and nothing else changed)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(figures.REGISTRY, PROBE.name, PROBE)
        return report.write_report([run_dir])


def test_a_figure_declared_once_reaches_the_report_and_the_figures_command(run_dir, page, tmp_path, monkeypatch):
    html = page.read_text()
    assert PROBE.caption in html and (page.parent / f"{PROBE.name}.png").is_file()
    monkeypatch.setattr(figures, "REGISTRY", {PROBE.name: PROBE})  # the command alone, on that figure alone
    (written,) = figures.write_figures(run_dir, tmp_path / "out", fmt="svg")
    assert written == tmp_path / "out" / f"{PROBE.name}.svg" and written.read_text().lstrip().startswith("<?xml")
    with pytest.raises(ValueError, match="declared twice"):
        figures.declare(PROBE)
    with pytest.raises(ValueError, match="one sentence"):
        figures.declare(dataclasses.replace(PROBE, name="other", order=16, caption="Two. Sentences."))


def test_the_report_shows_every_figure_in_the_registrys_order_with_its_caption(page):
    html = page.read_text()
    order = [s.name for s in figures.registered()]
    assert order[:5] == ["fig2_filmstrip", "fig3_pareto_first_generation", "fig4_periodicity_vs_distance",
                         "fig5_mean_periodicity_vs_mean_distance", "fig6_efficiency_vs_periodicity"]
    assert order.index("fig2_filmstrip") < order.index("hypervolume_per_generation")
    at = [html.index(f'id="{name}"') for name in order + [PROBE.name]]
    assert at[:-1] == sorted(at[:-1]) and at[0] < at[-1] < at[1]  # the probe's order 15: after fig. 2
    figures_at = html.index("<h2>Figures</h2>")
    assert figures_at < min(at) and max(at) < html.index("<h2>", figures_at + 1)  # all inside "Figures"
    for spec in figures.registered():
        assert str(markupsafe.escape(spec.caption)) in html, spec.name
    assert "fig5_mean_periodicity_vs_mean_distance</figcaption>" not in html  # not a file name for a caption
    assert "Animation</h2>" not in html and html.count("<canvas") == 1  # one player, no GIF beside it


def test_the_report_draws_its_figures_in_the_page_at_the_figures_widths(page):
    """Every figure with a chart is drawn by the page, from data it embeds, one of two widths (a one-axes figure's
    and a wide one's, as `brachiate figures` draws them at 96 dpi); the rest (the test's own figure) is a PNG at
    the screen's resolution, shown at its natural size; no SVG file, no GIF, unless asked."""
    from brachiate.analysis import charts

    html = page.read_text()
    drawn = charts.page_charts(html)
    assert set(charts.CHARTS) <= {s.name for s in figures.registered()} and set(drawn) <= set(charts.CHARTS)
    for name in set(charts.CHARTS) - set(drawn):  # nothing to draw: one line says why
        assert f'<p class="omitted" id="{name}">' in html, name
    widths = {charts.ONE, charts.WIDE}
    assert {round(placement.ONE[0] * placement.DPI), round(placement.WIDE * placement.DPI)} == widths
    for name, (chart,) in drawn.items():
        assert chart["width"] in widths and chart["height"] > 100 and chart["panels"], name
    assert not (page.parent / "history.png").exists()
    im = Image.open(page.parent / f"{PROBE.name}.png")  # a figure without a chart: matplotlib's PNG
    assert round(im.info["dpi"][0]) == placement.DPI and im.width in widths
    tag = re.search(rf'<figure id="{PROBE.name}"><img [^>]*width="(\d+)" height="(\d+)"', html)
    assert tag and (int(tag.group(1)), int(tag.group(2))) == im.size
    assert not list(page.parent.glob("*.svg")) and not (page.parent / "best.gif").exists()


def test_the_page_says_what_the_paper_says_and_drops_what_the_data_cannot_support(page):
    html = page.read_text()
    assert "the paper&#39;s words" in html and "100 brachiators × 53 generations" in html
    assert "12 × 4 (population × generations)" in html
    text = html[:html.index("<script")]
    assert not re.search(r"\bp = ", text) and "(ρ)" not in text  # no p-values of dependent points
    assert "= nan" not in html
    section = html[html.index("<h2>Periodic gaits</h2>"):]
    assert section.count("<th>") <= 10
    assert "ρ =" not in section


def test_the_reported_labels_are_readable_and_the_theta_ticks_apart(run_dir):
    run = load_run(run_dir)
    for fig in (figures.filmstrip(run), rmap := figures.return_map(run)):
        fig.draw_without_rendering()
        texts = [t for t in fig.findobj(lambda a: hasattr(a, "get_fontsize") and hasattr(a, "get_text"))
                 if t.get_visible() and t.get_text()]
        assert min(t.get_fontsize() for t in texts) >= 8  # pt, shown at a pixel a CSS pixel: >= 10.7 px
        assert placement.annotation_overlaps(fig) == []
    renderer = rmap.canvas.get_renderer()
    for ax in rmap.axes[1:3]:
        boxes = sorted((t.get_window_extent(renderer) for t in ax.get_xticklabels() if t.get_text()),
                       key=lambda b: b.x0)
        assert all(a.x1 + 2 < b.x0 for a, b in zip(boxes, boxes[1:], strict=False)), ax.get_xlabel()


def test_the_figures_command(cli, run_dir, tmp_path):
    out = tmp_path / "pdf"
    r = subprocess.run([cli, "figures", str(run_dir), "--format", "pdf", "--dpi", "100", "--out", str(out),
                        "--figure", "fig3_pareto_first_generation", "--figure", "fig2_filmstrip"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["fig2_filmstrip.pdf", "fig3_pareto_first_generation.pdf"]
    assert (out / "fig3_pareto_first_generation.pdf").read_bytes()[:5] == b"%PDF-"
    assert r.stderr == ""  # its progress goes to a terminal only; captured, stderr holds only what went wrong
    r = subprocess.run([cli, "figures", str(run_dir), "--dpi", "20", "--out", str(tmp_path / "bad")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "dpi must be" in r.stderr, r.stderr
    assert not (tmp_path / "bad").exists()


def test_the_figures_api_refuses_a_folder_that_is_not_a_run_and_a_file_for_out(run_dir, tmp_path):
    with pytest.raises(RunFolderError):
        figures.write_figures(tmp_path, tmp_path / "x")
    (tmp_path / "file").write_text("")
    with pytest.raises(RunFolderError, match="not a folder"):
        figures.write_figures(run_dir, tmp_path / "file")
    with pytest.raises(figures.FigureError, match="dpi"):
        figures.write_figures(run_dir, tmp_path / "y", dpi=2.5)
    with pytest.raises(figures.FigureError, match="unknown figure format 'gif'"):
        figures.write_figures(run_dir, tmp_path / "y", fmt="gif")
    with pytest.raises(figures.FigureError, match="no figure named 'fig9'"):
        figures.write_figures(run_dir, tmp_path / "y", names=["fig9"])
    assert not (tmp_path / "y").exists()


def test_an_mp4_is_mode_0644_and_a_new_report_keeps_what_animate_put_in_its_folder(run_dir, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    from brachiate.analysis.animation import animate

    folder = tmp_path / "report"
    old = os.umask(0o022)
    try:
        (mp4,) = animate(load_run(run_dir), folder / "best", seconds=0.5, fps=4, width=160, formats=("mp4",))
        report.keep(mp4)  # what `brachiate animate RUN_DIR` does with RUN_DIR/report/best.mp4
    finally:
        os.umask(old)
    assert stat.S_IMODE(mp4.stat().st_mode) == 0o644
    assert report._not_a_report(folder) is None  # still a folder a report may replace
    video = mp4.read_bytes()
    with report._replacing(folder) as new:  # a new report of the folder
        (new / "report.html").write_text("<p>new</p>")
    assert (folder / "best.mp4").read_bytes() == video and (folder / "report.html").read_text() == "<p>new</p>"
    assert report._not_a_report(folder) is None


def test_sweep_runs_are_named_key_equals_value_and_old_sweeps_keep_their_names(tmp_path):
    from brachiate.analysis.sweep_report import figure_name

    f = tmp_path / "s.toml"
    f.write_text('preset = "default"\n[grid]\nseed = [0]\nstable_rule = ["literal", "complete"]\n')
    points = sweep.read_sweep(f)
    assert [p.name for p in points] == ["000-seed=0-stable_rule=literal", "001-seed=0-stable_rule=complete"]
    assert sweep.folder_names(points, tmp_path / "new") == points
    (tmp_path / "old" / "000-seed0-stable_ruleliteral").mkdir(parents=True)  # a sweep from before the rename
    assert [p.name for p in sweep.folder_names(points, tmp_path / "old")] == [
        "000-seed0-stable_ruleliteral", "001-seed0-stable_rulecomplete"]
    assert figure_name("stable_rule", ["seed", "stable_rule"]) == "hypervolume_by_stable_rule"
    assert figure_name("seed, stable_rule", ["seed", "stable_rule"]) == "hypervolume_by_cell"


def test_the_pages_charts_plot_the_runs_tables(run_dir, page):
    """What the page draws is the tables' data: fig. 3's points and fronts are the first generation's, fig. 4's
    the last generation's finite pairs, fig. 5's the generation means, the filmstrip's handholds best.json's grabs,
    the torque curves the genomes' knots, the return map the best brachiator's grab states."""
    from brachiate.analysis.charts import page_charts, series

    run = load_run(run_dir)
    drawn = {k: v[0] for k, v in page_charts(page.read_text()).items()}
    six = lambda v: [float(f"{x:.6g}") for x in v]  # noqa: E731 - the page's 6 significant digits
    g0 = run.generation(0)
    (points,) = series(drawn["fig3_pareto_first_generation"], "points")
    inf = series(drawn["fig3_pareto_first_generation"], "points_inf")
    finite = np.isfinite(g0["efficiency"])
    assert points["x"] == six(g0["distance"][finite]) and points["y"] == six(g0["efficiency"][finite])
    assert len(points["x"]) + sum(len(s["x"]) for s in inf) == len(g0["distance"])
    (front,) = series(drawn["fig3_pareto_first_generation"], "front1")
    sel = (g0["rank"] == 1) & finite
    assert sorted(front["x"]) == sorted(six(g0["distance"][sel]))
    last = run.generation(-1)
    (p4,) = series(drawn["fig4_periodicity_vs_distance"], "points")
    ok = np.isfinite(last["distance"]) & np.isfinite(last["periodicity"])
    assert p4["x"] == six(last["distance"][ok]) and p4["y"] == six(last["periodicity"][ok])
    (p5,) = series(drawn["fig5_mean_periodicity_vs_mean_distance"], "points")
    assert p5["x"] == six(run.generations["mean_distance"]) and p5["c"] == six(run.generations["generation"])
    holds = np.array([0.0] + [g.x for g in run.best_result.grabs])
    for s in series(drawn["fig2_filmstrip"], "handholds"):
        assert s["x"] and set(s["x"]) <= set(six(holds))
    knots = six(run.config.simulation.knot_dt * np.arange(11))
    best = figures.best_brachiators(run)
    for b in best:  # the torque curves: each brachiator's knots, zero after the last
        for motor, genes in (("A", slice(3, 14)), ("B", slice(14, 25))):
            (k,) = series(drawn["torque_curves"], f"knots_{motor}_{b['index']}")
            assert k["x"] == knots and k["y"] == six(b["genome"][genes])
            (line,) = series(drawn["torque_curves"], f"torque_{motor}_{b['index']}")
            assert line["y"][-1] == 0.0 and line["x"][-1] == run.config.simulation.swing_time_max
    states = np.array([[g.alpha, g.theta, g.omega] for g in run.best_result.grabs])
    (ab, tw) = series(drawn["return_map"], "grab_states")  # the grab states, in both projections
    assert ab["x"] == six(states[:, 0]) and ab["y"] == tw["x"] == six(states[:, 1]) and tw["y"] == six(states[:, 2])


def test_the_page_draws_each_chart_as_svg_in_a_real_browser(page):
    """Debian's chromium: every chart becomes an SVG of its size, each series as many markers as points, with no
    error and no request."""
    from playwright.sync_api import sync_playwright

    from brachiate.analysis.charts import page_charts, series

    drawn = {k: v[0] for k, v in page_charts(page.read_text()).items()}
    errors, requests = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox", "--disable-gpu"])
        try:
            tab = browser.new_context(bypass_csp=True).new_page()
            tab.on("pageerror", lambda e: errors.append(str(e)))
            tab.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            tab.on("request", lambda r: requests.append(r.url))
            tab.goto(page.resolve().as_uri())
            sizes = tab.evaluate("""[...document.querySelectorAll('figure[data-chart] > svg')].map(
                s => [s.parentElement.id, +s.getAttribute('width'), +s.getAttribute('height')])""")
            count = tab.evaluate("""id => document.querySelector('#fig4_periodicity_vs_distance g[data-id="points"]')
                .childElementCount""", None)
        finally:
            browser.close()
    assert not errors, errors
    assert [u for u in requests if not u.startswith("data:")] == [page.resolve().as_uri()]
    assert sorted(n for n, _, _ in sizes) == sorted(drawn)
    assert all((w, h) == (drawn[n]["width"], drawn[n]["height"]) for n, w, h in sizes)
    (p4,) = series(drawn["fig4_periodicity_vs_distance"], "points")
    assert count == len(p4["x"]) > 0
