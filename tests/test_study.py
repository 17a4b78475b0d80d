"""The robustness study of a sweep (docs/study.md): its statistics against the libraries and by
hand, its claims recomputed from a run folder's own tables, and its bad input."""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import brachiate
from brachiate import sweep
from brachiate.analysis import study
from brachiate.analysis.stats import block_bootstrap_ci, block_length
from brachiate.genome import GENE_NAMES, GenomeBounds, random_population
from brachiate.periodicity import from_states, states_of


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep") / "s"
    f = folder.parent / "s.toml"
    f.write_text('preset = "default"\npopulation = 12\ngenerations = 6\n[grid]\nseed = [0, 1]\n'
                 'stable_rule = ["literal", "complete"]\n')
    sweep.run(sweep.read_sweep(f), folder)
    return folder


def test_wilson_interval_is_the_score_interval():
    # by hand: (p + z²/2n ± z sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)
    z = 1.959963984540054
    for k, n in ((0, 10), (3, 10), (30, 30), (17, 40)):
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        lo, hi = study.wilson(k, n)
        assert lo == pytest.approx(max(0.0, centre - half), abs=1e-12)
        assert hi == pytest.approx(min(1.0, centre + half), abs=1e-12)


def test_effects_are_fisher_exact_tests_holm_corrected():
    from scipy.stats import fisher_exact

    values = {f"r{i}": {"rule": "a" if i < 10 else "b"} for i in range(20)}
    holds_x = [True] * 9 + [False] + [True] * 2 + [False] * 8  # 9/10 against 2/10
    holds_y = [True] * 5 + [False] * 5 + [True] * 5 + [False] * 5  # 5/10 against 5/10
    by_run = [{"run": f"r{i}", "claim": "x", "holds": h} for i, h in enumerate(holds_x)]
    by_run += [{"run": f"r{i}", "claim": "y", "holds": h} for i, h in enumerate(holds_y)]
    rows = {r["claim"]: r for r in study.effects(by_run, values, ["rule"])}
    px = fisher_exact([[9, 1], [2, 8]]).pvalue
    py = fisher_exact([[5, 5], [5, 5]]).pvalue
    assert rows["x"]["p"] == pytest.approx(px) and rows["y"]["p"] == pytest.approx(py)
    # Holm by hand, two tests: the smaller p times 2, the larger times 1 but not below the first
    assert rows["x"]["p_holm"] == pytest.approx(min(1, 2 * px))
    assert rows["y"]["p_holm"] == pytest.approx(max(min(1, 2 * px), py))


def test_fisher_z_combines_independent_correlations():
    same = study.fisher_z([0.6] * 5)
    assert same["r"] == pytest.approx(0.6) and same["ci_low"] == pytest.approx(0.6)
    mixed = study.fisher_z([0.2, 0.8, 0.5, 0.6])
    assert mixed["ci_low"] < mixed["r"] < mixed["ci_high"]
    assert mixed["r"] == pytest.approx(math.tanh(np.mean(np.arctanh([0.2, 0.8, 0.5, 0.6]))))


def test_the_block_bootstrap_keeps_blocks_and_is_reproducible():
    assert block_length(53) == 4
    x = np.arange(53.0)
    lo, hi = block_bootstrap_ci(x, 2 * x + 1, lambda a, b: np.corrcoef(a, b)[0, 1])
    assert lo == pytest.approx(1.0) and hi == pytest.approx(1.0)
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(size=53))  # a random walk: strongly autocorrelated
    a = block_bootstrap_ci(x, y, lambda u, v: np.corrcoef(u, v)[0, 1])
    assert a == block_bootstrap_ci(x, y, lambda u, v: np.corrcoef(u, v)[0, 1])
    assert a[0] < a[1]


def test_the_paper_variant_of_periodicity_is_the_measure():
    pop = random_population(np.random.default_rng(5), 40, GenomeBounds())
    m = brachiate.evaluate(pop)
    body, settings = brachiate.get_body("paper"), brachiate.Settings()
    for g, p in zip(pop, m["periodicity"], strict=True):
        s = states_of(g, body=body, settings=settings)
        assert from_states(s, "paper") == pytest.approx(p, rel=1e-12)
        if len(s) > 21:
            steps = np.linalg.norm(np.diff(s, axis=0), axis=1)
            assert from_states(s, "steady") == pytest.approx(20 / steps[-20:].sum())
            scaled = np.linalg.norm(np.diff(s, axis=0) / [1.5, 1.0, 4.0], axis=1)
            assert from_states(s, "scaled") == pytest.approx(len(scaled) / scaled.sum())


def test_claims_by_run_agree_with_the_run_folders_own_tables(swept):
    out = study.write_study(swept, null_samples=500, calibration_samples=20)
    by_run = pq.read_table(swept / "study" / "claims_by_run.parquet").to_pylist()
    assert {r["claim"] for r in by_run} == set(study.CLAIMS)
    for name in {r["run"] for r in by_run}:
        ind = pq.read_table(swept / name / "individuals.parquet").to_pydict()
        gen = np.array(ind["generation"])
        d = np.array(ind["distance"])
        complete = np.array(ind["stop_reason"]) == "complete"
        mine = {r["claim"]: r for r in by_run if r["run"] == name}
        assert mine["fig3"]["value"] == pytest.approx(np.mean(d[gen == 0] == 0))
        last = gen == gen.max()
        longest = d[last & complete].max() if (last & complete).any() else 0.0
        assert mine["fig2"]["value"] == pytest.approx(longest)
        reach = int((d[last] >= 0.5 * d[last].max()).sum())
        assert mine["not_collapsed"]["value"] == reach and mine["not_collapsed"]["holds"] == (reach >= 3)
        g = pq.read_table(swept / name / "generations.parquet").to_pydict()
        r5 = np.corrcoef(g["mean_distance"], g["mean_periodicity"])[0, 1]
        assert mine["fig5"]["value"] == pytest.approx(r5)
    cells = pq.read_table(swept / "study" / "claims_by_cell.parquet").to_pylist()
    assert {c["cell"] for c in cells} == {"stable_rule=literal", "stable_rule=complete"}
    assert all(c["runs"] == 2 and (c["testable"] == 0 or c["ci_low"] <= c["rate"] <= c["ci_high"]) for c in cells)
    counted = pq.read_table(swept / "study" / "runs.parquet").to_pylist()
    for r in counted:  # distinct simulations beside counted ones, from the run's own table
        ind = pq.read_table(swept / r["run"] / "individuals.parquet").to_pandas()
        genes = ind[list(GENE_NAMES)]
        assert r["simulations"] == len(ind) and r["distinct"] == len(genes.drop_duplicates())
    calib = pq.read_table(swept / "study" / "calibration.parquet").to_pylist()
    assert {"claim", "test", "alpha", "null", "samples", "false_positive_rate"} <= set(calib[0])
    tests = pq.read_table(swept / "study" / "tests.parquet").to_pylist()
    assert {(t["claim"], t["test"]) for t in tests} >= {("fig6", "wilcoxon_fisher_z"), ("trend", "sign_test_tau")}
    assert all("false_positive_rate" in t for t in tests)
    assert out.read_text().startswith("# Study of s")
    assert "<table>" in (swept / "study" / "study.html").read_text()


def test_failed_runs_are_named_not_dropped(swept, tmp_path):
    import shutil

    copy = tmp_path / "s"
    shutil.copytree(swept, copy)
    t = pq.read_table(copy / "sweep.parquet").to_pylist()
    t[0]["status"], t[0]["error"] = "failed", "RunFolderError: boom"
    pq.write_table(pa.Table.from_pylist(t), copy / "sweep.parquet")
    text = study.write_study(copy, null_samples=0, calibration_samples=0).read_text()
    assert f"{t[0]['run']} (failed: RunFolderError: boom)" in text and "3 finished runs" in text


def test_study_of_what_is_not_a_sweep_is_one_line(cli, tmp_path, swept):
    import shutil

    empty = tmp_path / "empty"
    empty.mkdir()
    none_done = tmp_path / "none"
    shutil.copytree(swept, none_done)
    t = pq.read_table(none_done / "sweep.parquet").to_pylist()
    for r in t:
        r["status"] = "unfinished"
    pq.write_table(pa.Table.from_pylist(t), none_done / "sweep.parquet")
    for folder, words in ((empty, "not a sweep folder"), (tmp_path / "nowhere", "no such folder"),
                          (none_done, "no finished run to study")):
        r = subprocess.run([cli, "study", str(folder), "--quiet"], capture_output=True, text=True)
        assert r.returncode == 2 and r.stdout == "", r.stderr
        assert r.stderr.count("\n") == 1 and words in r.stderr, r.stderr
    assert not (empty / "study").exists()


def test_a_finished_sweep_gets_its_report_on_request(cli, swept, tmp_path):
    """`brachiate report SWEEP_DIR` after `sweep --no-report`: the report of its finished runs."""
    import shutil

    copy = tmp_path / "s"
    shutil.copytree(swept, copy, ignore=shutil.ignore_patterns("report", "study"))
    r = subprocess.run([cli, "report", str(copy), "--animation-seconds", "1", "--json"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    import json

    doc = json.loads(r.stdout)
    assert doc["report"] == str(copy / "report" / "report.html") and len(doc["runs"]) == 4
    assert (copy / "report" / "report.html").is_file()


def test_an_unknown_measure_is_one_line_before_anything_runs(cli, tmp_path):
    r = subprocess.run([cli, "study", str(tmp_path / "nowhere"), "--measure", "wobbly", "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == "" and r.stderr.count("\n") == 1, r.stderr
    assert "unknown measure 'wobbly'" in r.stderr and "paper, steady, scaled, fixed_point" in r.stderr


def test_a_claim_declared_once_reaches_the_report_and_the_study(swept, monkeypatch):
    from brachiate.analysis import claims as claims_module
    from brachiate.analysis.data import load_run

    registry = dict(claims_module.REGISTRY)
    monkeypatch.setattr(claims_module, "REGISTRY", registry)
    monkeypatch.setattr(study, "REGISTRY", registry)
    claims_module.declare(claims_module.Declaration(
        "longest_start", "(a claim declared for this test)", "the first generation's longest distance",
        lambda c: claims_module.Reading(float(c.run.generation(0)["distance"].max()), True)))
    assert "longest_start" in study.CLAIMS
    name = sorted(p.name for p in swept.iterdir() if (p / "best.json").is_file())[0]
    run = load_run(swept / name)
    (row,) = [c for c in claims_module.claims([run]) if c.key == "longest_start"]
    assert row.verdict == "holds"
    s = study.study(swept, null_samples=0, calibration_samples=0)
    mine = [r for r in s["by_run"] if r["claim"] == "longest_start"]
    assert {r["run"] for r in mine} == set(s["sweep"].finished)
    (here,) = [r for r in mine if r["run"] == name]
    assert here["value"] == pytest.approx(float(run.generation(0)["distance"].max())) and here["holds"]
    with pytest.raises(ValueError, match="declared twice"):
        claims_module.declare(registry["fig3"])


def test_the_study_command_prints_each_tests_calibrated_rate(cli, swept, tmp_path):
    r = subprocess.run([cli, "study", str(swept), "--null-samples", "0", "--calibration-samples", "5",
                        "--out", str(tmp_path / "st"), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    lines = [x for x in r.stdout.splitlines() if "false-positive rate" in x]
    assert any("wilcoxon_fisher_z (primary)" in x for x in lines)
    assert (tmp_path / "st" / "calibration.parquet").is_file() and (tmp_path / "st" / "tests.parquet").is_file()
