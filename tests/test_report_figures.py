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


def test_the_figures_are_at_the_screens_resolution_and_shown_at_their_natural_size(page):
    html = page.read_text()
    widths = {round(placement.ONE[0] * placement.DPI), round(placement.WIDE * placement.DPI)}
    for spec in figures.registered():
        path = page.parent / f"{spec.name}.png"
        if not path.is_file():
            continue
        im = Image.open(path)
        assert round(im.info["dpi"][0]) == placement.DPI and im.width in widths, (spec.name, im.size)
        tag = re.search(rf'<figure id="{spec.name}"><img [^>]*width="(\d+)" height="(\d+)"', html)
        assert tag and (int(tag.group(1)), int(tag.group(2))) == im.size, spec.name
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
