"""A sweep's report: its runs grouped by each grid factor's values, each group's medians with
bootstrap intervals and its hypervolume per generation, per-run figures behind links; on request after
`sweep --no-report`."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from scipy import stats

from brachiate import sweep
from brachiate.analysis import sweep_report
from brachiate.analysis.data import load_run


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sweep") / "grid"
    f = folder.parent / "grid.toml"
    f.write_text('preset = "default"\npopulation = 12\ngenerations = 5\n[grid]\nseed = [0, 1, 2]\n'
                 'arm_length = [0.92, 1.37]\n')
    sweep.run(sweep.read_sweep(f), folder)
    return folder


@pytest.fixture(scope="module")
def report(swept, tmp_path_factory) -> Path:
    return sweep_report.write_sweep_report(swept, tmp_path_factory.mktemp("rep") / "report")


def test_groups_hold_each_values_runs_medians_and_intervals(swept, report):
    groups = json.loads((report.parent / "groups.json").read_text())
    assert [g["factor"] for g in groups] == ["arm_length"]  # the seeds are replicates, not a factor
    rows = {r["group"]: r for r in groups[0]["groups"]}
    assert set(rows) == {"0.92", "1.37"} and all(r["runs"] == 3 for r in rows.values())
    for level, row in rows.items():
        folders = sorted(p for p in swept.iterdir() if p.is_dir() and p.name.endswith(f"arm_length={level}"))
        assert len(folders) == 3
        last = [pq.read_table(p / "generations.parquet").to_pylist()[-1] for p in folders]
        for key in ("max_distance", "hypervolume_u"):
            values = [r[key] for r in last]
            m = row[key]
            assert m["n"] == 3 and m["median"] == pytest.approx(np.median(values), rel=1e-12)
            ci = stats.bootstrap((np.array(values),), np.median, n_resamples=sweep_report.BOOTSTRAP,
                                 method="percentile", rng=np.random.default_rng(sweep_report.BOOTSTRAP_SEED))
            assert (m["low"], m["high"]) == pytest.approx(tuple(ci.confidence_interval), rel=1e-12)
            assert min(values) <= m["low"] <= m["median"] <= m["high"] <= max(values)
        # the longest 60-swing distance comes from the last generation's individuals
        longest = []
        for p in folders:
            run = load_run(p)
            g = run.generation(-1)
            done = g["stop_reason"] == "complete"
            longest.append(g["distance"][done].max() if done.any() else np.nan)
        finite = [v for v in longest if np.isfinite(v)]
        assert row["longest_complete"]["n"] == len(finite)
        if finite:
            assert row["longest_complete"]["median"] == pytest.approx(np.median(finite), rel=1e-12)
        # the hypervolume curve: the median of the runs' hypervolume_u at each generation
        hv = np.array([pq.read_table(p / "generations.parquet").column("hypervolume_u").to_numpy() for p in folders])
        curve = groups[0]["hypervolume"][level]
        assert np.allclose(curve["median"], np.median(hv, axis=0), rtol=1e-12)
        assert np.allclose(curve["q25"], np.percentile(hv, 25, axis=0), rtol=1e-12)


def test_the_page_is_short_and_links_its_per_run_figures(swept, report):
    html = report.read_text()
    title = re.search(r"<title>(.*)</title>", html).group(1)
    assert title == "Sweep grid: 6 runs"
    assert html.count("<img") == 1  # the hypervolume figure; the runs' figures are linked, not embedded
    assert html.count("<details>") == 6
    links = re.findall(r'href="([^"]+)"', html)
    study = Path(os.path.relpath(swept / "study" / "study.html", report.parent)).as_posix()  # where `brachiate
    # study` writes its page (not run here)
    assert study in links and "brachiate study" in html
    links = [link for link in links if link != study]
    assert len(links) >= 6 * 5  # a PNG a figure, run by run
    assert all((report.parent / link).is_file() for link in links)
    assert (report.parent / "hypervolume_by_arm_length.png").is_file()  # named for its factor
    assert "http://" not in html and "https://" not in html


def test_two_factors_give_a_table_by_cell_too(tmp_path):
    folder = tmp_path / "two"
    f = tmp_path / "two.toml"
    f.write_text('preset = "default"\npopulation = 8\ngenerations = 2\n[grid]\nseed = [0]\n'
                 'arm_length = [0.92, 1.37]\nalgorithm = ["paper", "random"]\n')
    sweep.run(sweep.read_sweep(f), folder)
    page = sweep_report.write_sweep_report(folder, run_figures=False)
    assert page == folder / "report" / "report.html"
    groups = json.loads((page.parent / "groups.json").read_text())
    assert [g["factor"] for g in groups] == ["arm_length", "algorithm", "arm_length, algorithm"]
    assert [r["runs"] for r in groups[2]["groups"]] == [1, 1, 1, 1]
    assert all(r["max_distance"]["low"] is None for r in groups[2]["groups"])  # one run: no interval
    assert "<details>" not in page.read_text()


def test_a_finished_sweep_gets_its_report_on_request_after_no_report(cli, swept, tmp_path):
    import shutil

    copy = tmp_path / "grid"
    shutil.copytree(swept, copy, ignore=shutil.ignore_patterns("report"))
    # (the runs' figures through the command: tests/test_study.py; here the comparison alone, quicker)
    r = subprocess.run([cli, "report", str(copy), "--no-run-figures", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["report"] == str(copy / "report" / "report.html") and len(doc["runs"]) == 6
    assert "By arm_length" in (copy / "report" / "report.html").read_text()


def test_a_report_of_a_sweep_still_running_goes_beside_it_not_into_it(cli, swept, tmp_path):
    """While a live process holds the sweep folder's lock (the sweep is running), `brachiate report SWEEP_DIR`
    writes SWEEP_DIR-report beside it (SWEEP_DIR/report is the sweep's own, written when it ends), and an
    --out inside the folder is refused in one line; once the lock is free, the default is SWEEP_DIR/report."""
    import shutil

    from brachiate import runs

    copy = tmp_path / "grid"
    shutil.copytree(swept, copy, ignore=shutil.ignore_patterns("report"))
    quick = ["--no-run-figures", "--json"]  # where the report goes is the point here, not the runs' figures
    with runs.FolderLock(copy):
        assert sweep_report.sweep_running(copy)
        r = subprocess.run([cli, "report", str(copy), *quick], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["report"] == str(tmp_path / "grid-report" / "report.html")
        assert not (copy / "report").exists()
        r = subprocess.run([cli, "report", str(copy), "--out", str(copy / "report")], capture_output=True, text=True)
        assert r.returncode == 2 and "still running" in r.stderr and len(r.stderr.strip().splitlines()) == 1
        assert not (copy / "report").exists()
    assert not sweep_report.sweep_running(copy)
    r = subprocess.run([cli, "report", str(copy), *quick], capture_output=True, text=True)
    assert r.returncode == 0 and json.loads(r.stdout)["report"] == str(copy / "report" / "report.html")
    assert "<details>" not in (copy / "report" / "report.html").read_text()  # no run's figures: none to fold


def test_no_run_figures_is_for_a_sweep_alone(cli, swept):
    r = subprocess.run([cli, "report", str(next(p for p in swept.iterdir() if p.is_dir() and p.name != "report")),
                        "--no-run-figures"], capture_output=True, text=True)
    assert r.returncode == 2 and "is for a sweep folder's report" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_the_hypervolume_figure_keeps_its_legend_off_the_data():
    """Eight groups whose curves cross the axes at every height: no spot inside is free (matplotlib's
    loc="best" legend covers four curves here), so the legend goes where it covers nothing."""
    from brachiate.analysis import placement

    g = np.arange(53)
    curves = {f"v{i}": {"generation": g, "median": y + 0.02 * np.sin(g / 3 + i), "q25": y - 0.01 + 0 * g,
                        "q75": y + 0.01 + 0 * g, "runs": 4} for i, y in enumerate(np.linspace(0.05, 0.95, 8))}
    fig = sweep_report.hypervolume_figure(curves, factor="x", column="hypervolume_u")
    assert placement.annotation_overlaps(fig) == []
    assert len(fig.axes[0].get_legend().get_texts()) == 8
