"""Figures that show their data: no annotation over a data point, no empty figure drawn, the new figures
(torque curves, return map, hypervolume per generation) drawn from what they claim, PNG at 200 dpi, and the
whole run as an MP4 through imageio-ffmpeg's ffmpeg."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import markupsafe
import numpy as np
import pytest
from PIL import Image

import brachiate
from brachiate.analysis import figures, placement
from brachiate.analysis.animation import AnimationError, animate, check_options
from brachiate.analysis.data import load_run
from brachiate.evolution import preset
from brachiate.genome import GENE_NAMES, torques


@pytest.fixture(scope="module")
def main_job(tmp_path_factory) -> Path:
    """The main job's run folder: `make run` (paper preset, seed 0)."""
    folder = tmp_path_factory.mktemp("main") / "paper"
    brachiate.evolve(preset("paper"), out=folder)
    return folder


@pytest.fixture(scope="module")
def run(main_job):
    return load_run(main_job)


@pytest.fixture(scope="module")
def drawn(run) -> dict:
    """Every figure the report draws for the main job: each run figure and the hypervolume across runs."""
    out = {spec.key: spec.draw(run) for spec in figures.RUN_FIGURES}
    out[figures.HYPERVOLUME.key] = figures.HYPERVOLUME.draw([run])
    return out


def _offsets(fig, gid):
    found = [np.asarray(c.get_offsets()) for ax in fig.axes for c in ax.collections if c.get_gid() == gid]
    assert found, f"no collection {gid!r}"
    return found


def _data_points(fig) -> int:
    return sum(len(c.get_offsets()) for ax in fig.axes for c in ax.collections if getattr(ax, "_colorbar", None)
               is None) + sum(len(line.get_xydata()) for ax in fig.axes for line in ax.lines)


def test_every_figure_of_the_main_job_is_drawn_and_hides_no_data(drawn):
    assert set(drawn) == {s.key for s in figures.RUN_FIGURES} | {"hypervolume_per_generation"}
    for key, fig in drawn.items():
        assert fig is not None, f"{key}: not drawn for the main job"
        assert _data_points(fig) > 0, f"{key}: empty"
        assert placement.annotation_overlaps(fig) == [], key


def test_fig4_statistics_box_leaves_the_best_brachiator_visible(run, drawn):
    """The box used to sit on the longest brachiator of the last generation (68.4 m, P 0.98)."""
    fig = drawn["fig4_periodicity_vs_distance"]
    ax = fig.axes[0]
    (pts,) = _offsets(fig, "points")
    best = pts[np.argmax(pts[:, 0])]
    assert best[0] == run.generation(-1)["distance"].max()
    x, y = ax.transData.transform(best)
    renderer = fig.canvas.get_renderer()
    (note,) = [t for t in ax.texts if t.get_gid() == "note"]
    box = placement.extent(note, renderer)
    assert not (box.x0 <= x <= box.x1 and box.y0 <= y <= box.y1)
    assert "Pearson" in note.get_text()


def test_the_overlap_check_finds_a_box_or_legend_over_data():
    fig = placement.new_figure((4, 3))
    ax = fig.add_subplot()
    ax.scatter([0.5], [0.5], s=30, label="p").set_gid("points")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.text(0.5, 0.5, "over the point", ha="center", va="center")
    found = placement.annotation_overlaps(fig)
    assert len(found) == 1 and "points" in found[0]
    ax.texts[0].remove()
    ax.plot([0, 1], [0.9, 0.9], label="line")
    ax.legend(loc="upper center")
    assert any("legend" in f and "line" in f for f in placement.annotation_overlaps(fig))


def test_a_note_with_no_free_spot_goes_outside_the_axes():
    fig = placement.new_figure((4, 3))
    ax = fig.add_subplot()
    g = np.linspace(0, 1, 25)
    xx, yy = np.meshgrid(g, g)
    ax.scatter(xx.ravel(), yy.ravel(), s=20).set_gid("grid")
    note = placement.note(ax, "a note\nof three\nlines")
    placement.finish(fig)
    box, axes = placement.extent(note, fig.canvas.get_renderer()), ax.get_window_extent()
    assert box.x0 >= axes.x1
    assert placement.annotation_overlaps(fig) == []


def test_placement_keeps_what_it_places_off_the_figure_and_forgets_a_dropped_figure():
    import gc
    import weakref

    fig = placement.new_figure((4, 3), margins=placement.ONE_AXES)
    ax = fig.add_subplot()
    ax.plot([0, 1], [0.95, 0.95], label="top")[0].set_gid("line")
    ax.set_ylim(0, 1)
    note = placement.note(ax, "a note")
    placement.legend(ax, fontsize=8)
    assert not [k for k in vars(fig) if "brachiate" in k or "placed" in k]
    placement.finish(fig)
    assert note.get_position()[1] < 0.95 and placement.annotation_overlaps(fig) == []  # moved off the line
    assert len(placement._PLACED[fig]) == 2
    gone = weakref.ref(fig)
    del fig, ax, note
    gc.collect()
    assert gone() is None  # the registry kept neither the figure nor its artists alive


def test_figure_builders_given_no_data_return_none(run):
    last = run.individuals["generation"] == run.last_generation
    ind = {k: v.copy() for k, v in run.individuals.items()}
    for name in ("periodicity", "efficiency"):
        ind[name][last] = np.nan
    gen = {k: v.copy() for k, v in run.generations.items()}
    gen["mean_periodicity"][:] = np.nan
    del gen["hypervolume_u"]
    empty = dataclasses.replace(run, individuals=ind, generations=gen)
    assert figures.periodicity_vs_distance(empty) is None
    assert figures.efficiency_vs_periodicity(empty) is None
    assert figures.mean_periodicity_vs_mean_distance(empty) is None
    assert figures.hypervolume_per_generation([empty]) is None
    assert figures.periodicity_vs_multiplier([]) is None
    assert figures.periodicity_vs_multiplier([{"converged": False}]) is None
    fell = dataclasses.replace(run)
    fell.__dict__["best_result"] = dataclasses.replace(run.best_result, grabs=(), swings=0)
    assert figures.return_map(fell) is None
    assert all(s.empty for s in figures.RUN_FIGURES)


def test_an_omitted_figure_is_one_line_in_the_report(tmp_path):
    from brachiate.analysis.report import _image, environment

    img = _image(figures.PERIODICITY_VS_MULTIPLIER, None, tmp_path / "x")
    assert img["name"] == "periodicity_vs_multiplier" and img["png"] is None
    assert img["empty"] == figures.PERIODICITY_VS_MULTIPLIER.empty
    assert not list(tmp_path.iterdir())
    html = environment().from_string('{% from "_macros.html" import image %}{{ image(img) }}').render(img=img)
    assert html.count("\n") == 0 and "Not drawn" in html and "<img" not in html
    assert str(markupsafe.escape(figures.PERIODICITY_VS_MULTIPLIER.caption)) in html


def test_torque_curves_are_the_genomes_knots(run, drawn):
    fig = drawn["torque_curves"]
    best = figures.best_brachiators(run)
    assert best and best[0]["distance"] == run.generation(-1)["distance"].max()
    knots = run.config.simulation.knot_dt * np.arange(11)
    for b in best:
        for motor, genes in (("A", slice(3, 14)), ("B", slice(14, 25))):
            (pts,) = _offsets(fig, f"knots_{motor}_{b['index']}")
            assert np.allclose(pts[:, 0], knots) and np.array_equal(pts[:, 1], b["genome"][genes])
            (line,) = [ln for ax in fig.axes for ln in ax.lines if ln.get_gid() == f"torque_{motor}_{b['index']}"]
            t, v = line.get_xydata().T
            assert v[-1] == 0.0 and t[-1] == run.config.simulation.swing_time_max  # zero after the last knot
    g = run.generation(-1)
    row = np.flatnonzero(g["index"] == best[0]["index"])[0]
    assert np.array_equal(best[0]["genome"], [g[n][row] for n in GENE_NAMES])


def test_the_return_map_shows_the_runs_grab_states_and_a_fixed_point(run, drawn):
    from brachiate.return_map import swing

    fig = drawn["return_map"]
    states = np.array([[g.alpha, g.theta, g.omega] for g in run.best_result.grabs])
    (ab, tw) = _offsets(fig, "grab_states")
    assert np.array_equal(ab, states[:, :2]) and np.array_equal(tw, states[:, 1:])
    (s1, s2) = _offsets(fig, "fixed_point")
    star = np.array([s1[0, 0], s1[0, 1], s2[0, 1]])
    after = swing(star, torques(run.best["genome"]), body=run.config.body, settings=run.config.simulation)
    assert after.ok and np.linalg.norm(after.state - star) < 1e-8  # s* = P(s*)


def test_hypervolume_per_generation_is_generations_parquets_curve(run, drawn):
    (line,) = [ln for ln in drawn["hypervolume_per_generation"].axes[0].lines]
    assert np.array_equal(line.get_xydata()[:, 1], run.generations["hypervolume_u"])
    other = dataclasses.replace(run, label="other")
    fig = figures.hypervolume_per_generation([run, other, dataclasses.replace(run, label="third")],
                                             groups={"paper": "a", "other": "b", "third": "b"})
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["a", "b"]
    assert placement.annotation_overlaps(fig) == []


def test_png_at_a_papers_dpi_beside_its_svg(drawn, tmp_path):
    fig = drawn["fig3_pareto_first_generation"]
    png = placement.save(fig, tmp_path / "fig3", formats=("png", "svg"), dpi=200)
    assert png == (tmp_path / "fig3.png").read_bytes()
    im = Image.open(tmp_path / "fig3.png")
    assert round(im.info["dpi"][0]) == 200
    svg = (tmp_path / "fig3.svg").read_text()
    width_pt = float(re.search(r'<svg[^>]* width="([\d.]+)pt"', svg).group(1))
    assert im.width == pytest.approx(width_pt / 72 * 200, abs=1)
    assert placement.save(fig, tmp_path / "again", formats=("png", "svg"), dpi=200) == png  # the same bytes


def _short(run):
    """The main job's run with a best brachiator of one or two swings: a whole run of about a second."""
    g = run.generation(-1)
    i = int(np.flatnonzero((g["swings"] >= 1) & (g["swings"] <= 2))[0])
    return dataclasses.replace(run, best={**run.best, "genome": [float(g[n][i]) for n in GENE_NAMES]})


def test_the_mp4_is_the_whole_run_at_the_size_asked(run, tmp_path):
    import imageio_ffmpeg

    short = _short(run)
    duration = float(short.best_result.trajectory.t[-1])
    (mp4,) = animate(short, tmp_path / "best", seconds=None, fps=20, width=960, formats=("mp4",))
    assert mp4 == tmp_path / "best.mp4"
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert frames == int(np.floor(duration * 20 + 1e-9)) + 1
    assert secs == pytest.approx(frames / 20, abs=0.06)
    reader = imageio_ffmpeg.read_frames(str(mp4))
    meta = next(reader)
    assert meta["size"] == (960, 480) and meta["fps"] == 20
    first = next(reader)
    assert len(first) == 960 * 480 * 3
    reader.close()
    (again,) = animate(short, tmp_path / "again", seconds=None, fps=20, width=960, formats=("mp4",))
    assert again.read_bytes() == mp4.read_bytes()


def test_the_whole_run_gif_has_a_frame_per_step_of_the_run(run, tmp_path):
    short = _short(run)
    duration = float(short.best_result.trajectory.t[-1])
    (gif,) = animate(short, tmp_path / "best", seconds=None, fps=10, width=480)
    im = Image.open(gif)
    assert im.size == (480, 240) and im.n_frames == int(np.floor(duration * 10 + 1e-9)) + 1


def test_mp4_without_imageio_ffmpeg_is_one_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails as if not installed
    with pytest.raises(AnimationError, match=r"imageio-ffmpeg.*brachiate\[video\]"):
        check_options(fps=25, width=960, seconds=None, fmt="mp4")
    check_options(fps=25, width=960, seconds=None, fmt="gif")  # a GIF needs no ffmpeg


@pytest.mark.parametrize("kw", [dict(fps=0), dict(fps=float("nan")), dict(width=962), dict(width=100),
                                dict(width=9.6e2), dict(seconds=-1.0), dict(fmt="avi")])
def test_animation_options_are_checked(kw):
    args = dict(fps=25, width=960, seconds=None, fmt="gif") | kw
    with pytest.raises(AnimationError):
        check_options(**args)


def test_animate_cli(cli, main_job, tmp_path):
    out = tmp_path / "best.gif"
    r = subprocess.run([cli, "animate", str(main_job), "--out", str(out), "--seconds", "1", "--width", "160",
                        "--fps", "5"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert Image.open(out).size == (160, 80) and Image.open(out).n_frames == 6
    for bad in (["--width", "161"], ["--out", str(tmp_path / "x.avi")], ["--fps", "0"]):
        r = subprocess.run([cli, "animate", str(main_job), "--out", str(tmp_path / "y.gif"), *bad],
                           capture_output=True, text=True)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "error" in r.stderr, (bad, r.stderr)
    assert not (tmp_path / "y.gif").exists()
    r = subprocess.run([cli, "report", str(main_job), "--out", str(tmp_path / "r"), "--video", "--video-width", "161"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "width" in r.stderr and not (tmp_path / "r").exists()


def test_the_main_jobs_report_draws_every_figure_and_the_whole_run_as_mp4(main_job, run, tmp_path):
    import imageio_ffmpeg

    from brachiate.analysis.report import write_report

    page = write_report([main_job], tmp_path / "report", animation_seconds=1.0, video=True, video_fps=2,
                        video_width=160)
    out = page.parent
    from brachiate.analysis.charts import page_charts

    keys = [s.name for s in figures.registered()]
    html = page.read_text()
    drawn = page_charts(html)  # every figure, drawn by the page (no image file)
    assert "Not drawn" not in html and set(drawn) == set(keys)
    assert all(c["width"] >= 600 for (c,) in drawn.values()) and not list(out.glob("*.png"))
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out / "best.mp4"))
    duration = float(run.best_result.trajectory.t[-1])
    assert duration > 60 and frames == int(np.floor(duration * 2 + 1e-9)) + 1  # the whole run, not 10 s
    assert Image.open(out / "best.gif").n_frames == 16  # the preview: 1 s at 15 frames/s


def test_report_video_without_imageio_ffmpeg_fails_before_writing(main_job, tmp_path, monkeypatch):
    from brachiate.analysis.report import write_report

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(AnimationError, match="imageio-ffmpeg"):
        write_report([main_job], tmp_path / "r", video=True)
    assert not (tmp_path / "r").exists()
