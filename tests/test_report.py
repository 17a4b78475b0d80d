"""The report: figures drawn from the run's tables, the best brachiator re-simulated, claims computed, the
HTML in a browser."""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import brachiate
from brachiate.analysis import figures
from brachiate.analysis.animation import frame_rows
from brachiate.analysis.charts import page_charts
from brachiate.analysis.claims import REGISTRY, claims, correlations, periodic_long_fraction
from brachiate.analysis.data import load_run
from brachiate.analysis.report import player_data, write_report
from brachiate.evolution import preset

CHROMIUM = Path("/usr/bin/chromium")


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory) -> list[Path]:
    base = tmp_path_factory.mktemp("runs")
    out = []
    for seed in (1, 2):
        cfg = dataclasses.replace(preset("default"), population=24, generations=6, seed=seed)
        brachiate.evolve(cfg, out=base / f"seed{seed}")
        out.append(base / f"seed{seed}")
    return out


@pytest.fixture(scope="module")
def report(two_runs, tmp_path_factory) -> Path:
    return write_report(two_runs[:1], tmp_path_factory.mktemp("report"), animation_seconds=1.5)


def _offsets(fig, gid):
    found = [c for ax in fig.axes for c in ax.collections if c.get_gid() == gid]
    assert found, f"no collection {gid!r}"
    return [np.asarray(c.get_offsets()) for c in found]


def test_fig5_points_are_the_generation_means(two_runs):
    run = load_run(two_runs[0])
    fig = figures.mean_periodicity_vs_mean_distance(run)
    (pts,) = _offsets(fig, "points")
    gen = run.generations
    assert np.array_equal(pts[:, 0], gen["mean_distance"])
    assert np.array_equal(pts[:, 1], gen["mean_periodicity"])
    assert len(pts) == 6


def test_fig3_fronts_are_the_ranks_of_the_first_generation(two_runs):
    run = load_run(two_runs[0])
    g0 = run.generation(0)
    fig = figures.pareto_chart(run)
    for r in (1, 2):
        (pts,) = _offsets(fig, f"front{r}")
        sel = (g0["rank"] == r) & np.isfinite(g0["efficiency"])
        assert sorted(map(tuple, pts)) == sorted(zip(g0["distance"][sel], g0["efficiency"][sel], strict=True))
    (everyone,) = _offsets(fig, "points")
    assert len(everyone) == np.isfinite(g0["efficiency"]).sum()  # the rest are at the edge, counted


def test_non_finite_values_are_drawn_at_the_edge_not_dropped(two_runs):
    run = load_run(two_runs[0])
    last = run.generation(-1)
    eff = last["efficiency"].copy()
    eff[:3] = np.inf
    ind = dict(run.individuals)
    ind["efficiency"] = ind["efficiency"].copy()
    rows = np.flatnonzero(ind["generation"] == run.last_generation)[:3]
    ind["efficiency"][rows] = np.inf
    fake = dataclasses.replace(run, individuals=ind)
    fig = figures.efficiency_vs_periodicity(fake)
    (edge,) = _offsets(fig, "points_inf")
    (finite,) = _offsets(fig, "points")
    assert len(edge) == 3 and len(finite) + 3 == len(eff)
    ax = fig.axes[0]
    assert np.all(edge[:, 1] == ax.get_ylim()[1])
    assert any("non-finite" in t.get_text() for t in ax.texts)


def test_filmstrip_and_player_come_from_simulating_best_json(two_runs):
    run = load_run(two_runs[0])
    best = json.loads((two_runs[0] / "best.json").read_text())
    again = brachiate.simulate(best["genome"], body=run.config.body, settings=run.config.simulation)
    assert run.best_result.distance == best["measures"]["distance"] == again.distance
    holds = [0.0] + [g.x for g in again.grabs]
    fig = figures.filmstrip(run)
    for pts in _offsets(fig, "handholds"):
        assert np.allclose(pts[:, 0], holds, rtol=0, atol=1e-12)
    data = player_data(run)
    assert np.allclose(data["handholds"], holds, atol=1e-5)
    assert data["swings"] == again.swings


def test_animation_frames_follow_the_trajectory_in_time():
    t = np.linspace(0.0, 3.0, 301)
    rows = frame_rows(t, fps=10.0, seconds=2.0)
    assert len(rows) == 21 and np.allclose(t[rows], np.arange(21) / 10.0)


def test_report_files(report):
    out = report.parent
    drawn = page_charts(report.read_text())
    for name in figures.FIGURES:  # drawn by the page, from its data: no image file at all
        assert name in drawn or f'id="{name}"' in report.read_text(), name
        assert not (out / f"{name}.png").exists() and not (out / f"{name}.svg").exists()
    assert (out / "best.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")  # asked for: animation_seconds
    assert not (out / "best.mp4").exists()  # only with --video (tests/test_figures.py)
    gaits = json.loads((out / "periodic.json").read_text())
    assert gaits and all(set(g) >= {"fixed_point", "multipliers", "spectral_radius", "stable", "periodicity"}
                         for g in gaits)
    assert "periodicity_vs_multiplier" in drawn
    table = json.loads((out / "claims.json").read_text())
    assert [c["key"] for c in table] == list(REGISTRY)
    page = report.read_text()
    assert "http://" not in page and "https://" not in page and "<link" not in page


def test_claims_verdicts_are_computed_from_the_data(two_runs):
    run = load_run(two_runs[0])
    gen = dict(run.generations)
    gen["mean_distance"] = np.linspace(1.0, 50.0, len(gen["generation"]))
    gen["mean_periodicity"] = 0.01 * gen["mean_distance"] + 0.1
    periodic = dataclasses.replace(run, generations=gen, label="periodic")
    gen2 = dict(gen)
    gen2["mean_periodicity"] = gen["mean_periodicity"][::-1].copy()
    anti = dataclasses.replace(run, generations=gen2, label="anti")
    (c5,) = [c for c in claims([periodic]) if c.key == "fig5"]
    assert c5.verdict == "holds"
    (c5,) = [c for c in claims([anti]) if c.key == "fig5"]
    assert c5.verdict == "no"
    (c5,) = [c for c in claims([periodic, anti]) if c.key == "fig5"]
    assert c5.verdict == "partly" and c5.per_run == (True, False)


def test_periodic_long_fraction_on_a_hand_made_generation(two_runs):
    run = load_run(two_runs[0])
    ind = {k: v.copy() for k, v in run.individuals.items()}
    last = np.flatnonzero(ind["generation"] == run.last_generation)
    n = last.size
    ind["distance"][last] = np.arange(n, dtype=float)  # the longest has n - 1
    ind["periodicity"][last] = np.arange(n, dtype=float)  # the most periodic are the longest
    assert periodic_long_fraction(dataclasses.replace(run, individuals=ind)) == 1.0
    ind["periodicity"][last] = -np.arange(n, dtype=float)  # the most periodic are the shortest
    assert periodic_long_fraction(dataclasses.replace(run, individuals=ind)) == 0.0


def test_several_runs_pool_the_correlations(two_runs, tmp_path):
    runs = [load_run(p) for p in two_runs]
    corr = correlations(runs, bootstrap=200)
    assert set(corr["fig5"]) == {"seed1", "seed2", "across runs"}  # Fisher z over runs, no pooled points
    across = corr["fig5"]["across runs"]
    assert across["n"] == 2
    lo, hi = across["pearson_ci"]
    assert lo <= across["pearson"] <= hi
    table = claims(runs, corr)
    assert all(len(c.per_run) == 2 for c in table)
    page = write_report(two_runs, tmp_path / "both", animation_seconds=1.0)
    drawn = page_charts(page.read_text())  # each run's figures, drawn by the page from that run's tables
    assert [c["panels"][0]["series"][0]["x"] for c in drawn["fig5_mean_periodicity_vs_mean_distance"]] == [
        [float(f"{v:.6g}") for v in r.generations["mean_distance"]] for r in runs]
    assert [c["title"] for c in drawn["history"]] == [f"History of {r.name}: {r.config.algorithm}, preset "
                                                      f"{r.config.preset}, seed {r.config.seed}" for r in runs]
    assert "across runs" in page.read_text()


def test_report_cli_bad_input(cli, tmp_path):
    r = subprocess.run([cli, "report", str(tmp_path / "nowhere")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no such folder" in r.stderr
    (tmp_path / "empty").mkdir()
    r = subprocess.run([cli, "report", str(tmp_path / "empty"), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "not a run folder" in r.stderr and not (tmp_path / "o").exists()


def test_report_html_in_a_real_browser(report, tmp_path):
    """Debian's chromium, headless, driven by Playwright: no errors, no network, the player plays and scrubs."""
    if not CHROMIUM.is_file():
        pytest.fail("Debian's chromium is needed at /usr/bin/chromium for this test: `apt-get install chromium` "
                    "(make test installs it where it can)")
    from playwright.sync_api import sync_playwright

    errors, requests = [], []
    url = report.resolve().as_uri()
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=str(CHROMIUM),
            args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"],
        )
        try:
            # the page forbids eval (its CSP); Playwright's own probes need it, so only they may bypass it
            page = browser.new_context(bypass_csp=True).new_page()
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: requests.append(r.url))
            page.goto(url)
            page.wait_for_function("window.brachiatePlayer !== undefined")
            canvas = "document.getElementById('player').toDataURL()"
            still = page.evaluate(canvas)
            page.click("#play")
            page.wait_for_function("window.brachiatePlayer.state.frame > 3", timeout=10000)
            a = page.evaluate(canvas)
            page.wait_for_timeout(400)
            b = page.evaluate(canvas)
            assert still != a != b, "the drawn frame does not change while playing"
            page.click("#play")  # pause
            frame = page.evaluate("window.brachiatePlayer.state.frame")
            page.wait_for_timeout(300)
            assert page.evaluate("window.brachiatePlayer.state.frame") == frame, "pause does not stop it"
            before = page.evaluate(canvas)
            page.eval_on_selector("#scrub", "e => { e.value = '2'; e.dispatchEvent(new Event('input')); }")
            assert page.evaluate("window.brachiatePlayer.state.frame") == 2
            assert page.evaluate(canvas) != before, "the scrubber does not move the drawing"
            page.select_option("#speed", "4")
            assert page.evaluate("window.brachiatePlayer.state.speed") == 4
            page.screenshot(path=str(tmp_path / "report.png"), full_page=False)
        finally:
            browser.close()
    assert not errors, errors
    outside = [u for u in requests if not u.startswith("data:") and u != url]
    assert not outside, outside
    assert (tmp_path / "report.png").stat().st_size > 10000


def test_bootstrap_intervals_match_the_slow_way():
    from scipy import stats as st

    from brachiate.analysis.stats import correlate

    rng = np.random.default_rng(0)
    x = rng.normal(size=40)
    y = 0.6 * x + rng.normal(size=40)
    c = correlate(x, y, bootstrap=300, seed=5)
    idx = np.random.default_rng(5).integers(0, 40, size=(300, 40))
    slow_r = [st.pearsonr(x[i], y[i]).statistic for i in idx]
    slow_rho = [st.spearmanr(x[i], y[i]).statistic for i in idx]
    assert np.allclose(c.pearson_ci, np.percentile(slow_r, [2.5, 97.5]), rtol=1e-10)
    assert np.allclose(c.spearman_ci, np.percentile(slow_rho, [2.5, 97.5]), rtol=1e-10)
    assert c.pearson == pytest.approx(st.pearsonr(x, y).statistic, rel=1e-12)
    assert c.excluded == 0 and correlate(np.r_[x, np.inf], np.r_[y, 1.0]).excluded == 1


def test_the_same_run_gives_the_same_report_bytes(two_runs, report, tmp_path):
    again = write_report(two_runs[:1], tmp_path / "again", animation_seconds=1.5)
    for f in sorted(report.parent.iterdir()):
        assert f.read_bytes() == (again.parent / f.name).read_bytes(), f.name


def test_the_animation_has_a_frame_per_fifteenth_of_a_second_on_white(report):
    from PIL import Image

    gif = Image.open(report.parent / "best.gif")
    assert gif.n_frames == 23  # the report fixture's 1.5 s at 15 frames/s, both ends included
    for i in (0, gif.n_frames - 1):
        gif.seek(i)
        assert gif.convert("RGB").getpixel((2, 2)) == (255, 255, 255)


def test_the_paletted_frames_keep_the_figures_colours_exactly():
    from brachiate.analysis.animation import _paletted

    frame = np.full((20, 30, 3), 255, dtype=np.uint8)
    frame[5:10, 5:25] = (31, 119, 180)  # matplotlib's C0
    frame[12, :] = (77, 77, 77)
    later = frame.copy()
    later[0, 0] = (254, 254, 254)  # a shade the first frame did not have: its nearest colour
    a, b = (np.asarray(im.convert("RGB")) for im in _paletted([frame, later]))
    assert np.array_equal(a, frame)
    assert tuple(b[0, 0]) == (255, 255, 255) and np.array_equal(b[1:], frame[1:])


def test_the_main_jobs_periodic_section_shows_the_gait_it_is_near():
    """`make run` (paper preset, seed 0): its best brachiator has not settled on its fixed point, which used
    to leave the section empty; its run spirals in, turning ~107° a swing, and looks period-3 or 6."""
    import tempfile
    from pathlib import Path

    from brachiate.analysis.data import load_run
    from brachiate.evolution import preset
    from brachiate.return_map import evolved_gaits

    with tempfile.TemporaryDirectory() as d:
        brachiate.evolve(preset("paper"), out=Path(d) / "paper")
        gaits = evolved_gaits(load_run(Path(d) / "paper"), top=1)
    best = gaits[0]
    assert best["converged"] and not best["settled"] and best["last_state_distance"] > 1e-2
    assert best["spectral_radius"] < 1 and 100 < best["rotation_deg"] < 115
    assert best["best_period"] in (3, 6) and best["periodicity_best_period"] > 2 * best["periodicity"]
