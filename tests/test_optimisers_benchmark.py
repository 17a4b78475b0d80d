"""studies.optimisers, the fair comparison of the optimisers, on a tiny budget.

Its statistics are recomputed here from the table it writes, with scipy and
statsmodels called directly; a rerun reads its cache instead of running
again; its documents are rewritten between their markers only. `--from-sweep` reads a sweep's runs back
and measures them as an in-memory run is measured (the tests at the end).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.stats import bootstrap, mannwhitneyu
from statsmodels.stats.multitest import multipletests
from studies import optimisers as bench
from studies.optimisers import sweep as sw

import brachiate
from brachiate.analysis.archive import Recorder

ARMS = ("paper", "nsga2", "random")
SEEDS = 2
BUDGET = "6x3"  # population 6, 3 generations: 6 + 2 × 4 = 14 simulations a run


def _main(tmp, workers=1):
    return bench.main(["--seeds", str(SEEDS), "--budgets", BUDGET, "--algorithms", ",".join(ARMS),
                       "--workers", str(workers), "--cache", str(tmp / "cache"), "--docs", str(tmp / "docs"),
                       "--results", str(tmp / "results"), "--readme", str(tmp / "README.md")])


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("optimisers")
    (tmp / "docs").mkdir()
    (tmp / "docs" / "optimisers.md").write_text(
        f"# Optimisers\n\nbefore\n\n{bench.DOC_BEGIN}\nOLD SECTION\n{bench.DOC_END}\n\nafter\n")
    (tmp / "README.md").write_text(f"intro\n{bench.README_BEGIN}\nOLD TABLE\n{bench.README_END}\noutro\n")
    assert _main(tmp, workers=2) == 0  # the process pool, as the real run uses it
    return tmp, json.loads((tmp / "results" / "comparison.json").read_text())


def test_every_arm_and_seed_ran_on_the_same_budget(done):
    _, result = done
    runs = result["runs"]
    assert sorted((r["arm"], r["seed"]) for r in runs) == sorted((a, s) for a in ARMS for s in range(SEEDS))
    assert {r["evaluations"] for r in runs} == {bench.evaluations(6, 3)} == {14}
    for r in runs:  # the archive holds every distinct genome the run loop counted (a repeat may be looked up)
        assert 0 < r["distinct"] <= r["recorded"] <= r["evaluations"]
        assert 0.0 <= r["hv_fraction"] < 1.0 and r["igd_plus"] > 0.0


def test_medians_and_bootstrap_intervals_are_scipys(done):
    _, result = done
    for metric in bench.METRICS:
        for arm in ARMS:
            x = np.array([float(r[metric]) for r in sorted(result["runs"], key=lambda r: r["seed"])
                          if r["arm"] == arm])
            s = result["stats"][BUDGET][metric]["medians"][arm]
            assert s["n"] == SEEDS
            assert s["median"] == pytest.approx(np.median(x), rel=1e-12)
            if np.all(x == x[0]):
                assert s["ci_low"] == s["ci_high"] == x[0]
                continue
            ci = bootstrap((x,), np.median, n_resamples=bench.N_RESAMPLES, confidence_level=0.95,
                           method="percentile", random_state=np.random.default_rng(bench.BOOT_SEED)).confidence_interval
            assert (s["ci_low"], s["ci_high"]) == pytest.approx((ci.low, ci.high), rel=1e-12)
            assert s["ci_low"] <= s["median"] <= s["ci_high"]


def test_pairwise_tests_are_mann_whitney_with_holm(done):
    _, result = done
    for metric in bench.METRICS:
        pairs = result["stats"][BUDGET][metric]["pairs"]
        assert [(p["a"], p["b"]) for p in pairs] == [("paper", "nsga2"), ("paper", "random"), ("nsga2", "random")]
        raw = []
        for p in pairs:
            x = [float(r[metric]) for r in result["runs"] if r["arm"] == p["a"]]
            y = [float(r[metric]) for r in result["runs"] if r["arm"] == p["b"]]
            ref = mannwhitneyu(x, y, alternative="two-sided")
            assert p["u"] == ref.statistic and p["p"] == pytest.approx(ref.pvalue, rel=1e-12)
            assert p["a12"] == pytest.approx(ref.statistic / (len(x) * len(y)))
            raw.append(ref.pvalue)
        holm = multipletests(raw, alpha=0.05, method="holm")[1]
        assert [p["p_holm"] for p in pairs] == pytest.approx(list(holm), rel=1e-12)
        assert all(p["p_holm"] >= p["p"] for p in pairs)


def test_documents_are_rewritten_between_their_markers_only(done):
    tmp, result = done
    doc = (tmp / "docs" / "optimisers.md").read_text()
    assert doc.startswith("# Optimisers\n\nbefore\n\n") and doc.endswith("\n\nafter\n")
    assert "OLD SECTION" not in doc and f"### Budget {BUDGET}" in doc
    for arm in ARMS:  # every arm's row carries its median HV fraction as the JSON has it
        s = result["stats"][BUDGET]["hv_fraction"]["medians"][arm]
        assert f"| {arm} | {SEEDS} | {s['median']:.3f} [" in doc
    readme = (tmp / "README.md").read_text()
    assert readme.startswith("intro\n") and readme.endswith("\noutro\n") and "OLD TABLE" not in readme
    assert readme.count(f"| {BUDGET} |") == len(ARMS)
    for ext in ("png", "svg"):
        assert (tmp / "docs" / "images" / f"optimisers_attainment.{ext}").stat().st_size > 1000
    from PIL import Image

    with Image.open(tmp / "docs" / "images" / "optimisers_attainment.png") as im:
        assert round(im.info["dpi"][0]) == 200


def test_a_rerun_reads_the_cache_and_runs_nothing(done, monkeypatch):
    tmp, result = done

    def refuse(*args, **kwargs):
        raise AssertionError("a cached run was run again")

    monkeypatch.setattr(bench, "one_run", refuse)
    assert _main(tmp) == 0
    again = json.loads((tmp / "results" / "comparison.json").read_text())
    assert again["timing"]["computed"] == 0 and again["timing"]["cached"] == len(ARMS) * SEEDS
    assert again["stats"] == result["stats"]


def test_a_cached_run_of_another_config_or_reference_is_not_trusted(done):
    tmp, _ = done
    sha = bench.sha256(bench.FRONT)
    assert bench.cached(tmp / "cache", "nsga2", BUDGET, 0, sha) is not None
    assert bench.cached(tmp / "cache", "nsga2", BUDGET, 0, "0" * 64) is None  # another reference front
    p = bench.cache_path(tmp / "cache", BUDGET, "nsga2", 0)
    r = json.loads(p.read_text())
    for other in ("epscma", "paper"):  # a section of another algorithm (if it has one) does not decide the run
        r["config"][other] = {"a setting added later": 1}
    p.write_text(json.dumps(r))
    assert bench.cached(tmp / "cache", "nsga2", BUDGET, 0, sha) is not None
    r["config"]["nsga2"]["mutation_eta"] = 5.0
    p.write_text(json.dumps(r))
    assert bench.cached(tmp / "cache", "nsga2", BUDGET, 0, sha) is None
    assert bench.cached(tmp / "cache", "nsga2", "6x4", 0, sha) is None  # never run


def test_bad_arguments_exit_2(tmp_path, capsys):
    assert bench.main(["--algorithms", "nsga3", "--cache", str(tmp_path)]) == 2
    assert "nsga3" in capsys.readouterr().err
    assert bench.main(["--budgets", "lots", "--cache", str(tmp_path)]) == 2
    assert bench.main(["--budgets", "3x5", "--cache", str(tmp_path)]) == 2  # population 3 is refused
    assert not any(tmp_path.iterdir())


def test_the_registry_gives_the_arms():
    from brachiate.evolution.config import ALGORITHMS

    arms = bench.arms()
    assert arms["paper"] == ("paper", "paper") and arms["default"] == ("default", "paper")
    assert {a for _, a in arms.values()} >= set(ALGORITHMS)
    assert bench.parse_budget("paper") == (100, 53) and bench.evaluations(100, 53) == 5196
    assert bench.evaluations(*bench.parse_budget("10x")) == 51942
    assert math.isclose(bench.evaluations(100, 530) / 5196, 10, rel_tol=1e-3)


def test_a_run_against_another_reference_front_is_rescored_not_run_again(done, tmp_path, monkeypatch):
    """A new reference front changes the indicators only: they are computed again from the run's stored front."""
    import shutil

    from brachiate.analysis import indicators
    from brachiate.analysis.fronts import load_front

    tmp, _ = done
    cache = tmp_path / "cache"
    shutil.copytree(tmp / "cache", cache)
    other = bench.FRONT.with_name("torque_max_2.parquet")  # another reference (the same body and ceiling)
    sha = bench.sha256(other)
    monkeypatch.setattr(bench, "one_run", lambda *a, **k: (_ for _ in ()).throw(AssertionError("run again")))
    old = bench.cached(cache, "random", BUDGET, 1, None)
    r = bench.measured(cache, "random", BUDGET, 1, other, sha)
    ref = load_front(other)
    ceiling = indicators.distance_ceiling(ref.body, ref.settings)
    d, e = np.array(old["front"]["distance"], float), np.array(old["front"]["efficiency"], float)
    rd, re_ = ref.columns["distance"], ref.columns["efficiency"]
    assert r["hv_fraction"] == indicators.hypervolume(d, e, ceiling) / indicators.hypervolume(rd, re_, ceiling)
    assert r["igd_plus"] == indicators.igd_plus(d, e, rd, re_, ceiling)
    assert r["epsilon"] == indicators.epsilon(d, e, rd, re_, ceiling)
    assert r["hv_fraction"] != old["hv_fraction"]  # (else this checks nothing)
    assert r["rescored_from"] == old["reference_front_sha256"] and r["reference_front_sha256"] == sha
    keep = ("longest_complete", "best_efficiency_100", "front", "evaluations", "wall_s")
    assert {k: r[k] for k in keep} == {k: old[k] for k in keep}
    assert bench.cached(cache, "random", BUDGET, 1, sha) == json.loads(json.dumps(r))  # written back


def test_a_setting_added_after_a_run_counts_as_the_same_only_at_its_default():
    default = {"selection": {"fronts": 2, "objective": "paper"}, "new": {"x": 1}}
    stored = {"selection": {"fronts": 2}}  # made before `objective` and `new` existed
    same = {"selection": {"fronts": 2, "objective": "paper"}, "new": {"x": 1}}
    assert bench._added_at_default(stored, same, default) == same
    other = {"selection": {"fronts": 2, "objective": "distance"}, "new": {"x": 1}}
    assert bench._added_at_default(stored, other, default) == {"selection": {"fronts": 2}, "new": {"x": 1}}
    changed = {"selection": {"fronts": 3, "objective": "paper"}}  # a recorded setting is never filled in
    assert bench._added_at_default(stored, changed, default)["selection"]["fronts"] == 2


def test_the_cost_table_gives_both_units_and_the_goal_seed_by_seed():
    def run(seed, d, e, steps=None):
        r = {"budget": "paper", "arm": "best", "seed": seed, "evaluations": 5196, "distinct": 5000 + seed,
             "hv_fraction": 0.5 + seed / 10, "longest_complete": 164.0, "efficiency_of_longest_complete": 1.0,
             "best_efficiency_100": 2.0}
        r["front_best_efficiency_goal"] = bench.front_best({"front": {"distance": d, "efficiency": e}}, 160.0)
        return r if steps is None else {**r, "steps": steps}

    runs = [run(0, [10.0, 161.0], [9.0, 4.9], 3e8), run(1, [10.0, 162.0], [9.0, 5.1], 2e8),
            {**run(2, [1.0], [1.0]), "arm": "epscma"}]
    text = "\n".join(bench.cost_lines(runs, "paper", ["epscma", "best"]))
    assert "| epscma | 5,196 [5,196, 5,196] | 5,002 [5,002, 5,002] | not counted |" in text
    assert "| best | 5,196 [5,196, 5,196] | 5,000 [5,000, 5,001] | 250.0 [200.0, 300.0] |" in text
    assert "| 0 | 0.500 | 164.00 (1.00) | 2.00 | 4.90 | no | 5,196 | 5,000 | 300.0 |" in text
    assert "| 1 | 0.600 | 164.00 (1.00) | 2.00 | 5.10 | yes |" in text
    assert "Median HV fraction 0.550 (goal >= 0.9: not reached)" in text and ": 1 of 2 (goal: every seed; not" in text
    assert "`epscma` at budget" not in text  # no seed-by-seed table for runs that did not count their steps


# ---- --from-sweep: a sweep's runs read back and measured as an in-memory run is, on tiny runs.
# The paper's algorithm puts every child in its population, so its individuals table is everything it simulated:
# there the measure read back must be the in-memory run's to the last bit. NSGA-II keeps only the survivors, so
# there it can only be worse than or equal to the archive's. A folder of another arm's runs is one line and exit
# status 2, before anything is measured or written.

POP, GEN = 8, 3  # 8 + 2 × 6 = 20 simulations a run
COMPARED = ("hv_fraction", "igd_plus", "epsilon", "longest_complete", "best_efficiency_100", "front_size",
            "rejected_at_dt4", "evaluations", "distinct", "steps")


def _sweep_run(arm, seed, folder):
    """The run of `arm` at `seed` written to `folder`, and the same run in memory through the recorder, measured
    as studies.optimisers measures its own runs."""
    config = bench.run_config(arm, seed, POP, GEN)
    rec = Recorder()
    run = brachiate.evolve(config, out=folder, evaluator=rec)  # the folder and the recorded archive of one run
    X, m = rec.archive()
    here = bench.measure_archive(config, X, m, str(bench.FRONT), arm=arm, budget=f"{POP}x{GEN}",
                                 evaluations=run.evaluations, recorded=sum(len(x) for x in rec.X), distinct=len(X),
                                 steps=int(run.generations.column("steps")[-1].as_py()))
    return here, sw.measure_run(arm, str(folder), str(bench.FRONT))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """A sweep folder of two runs: paper seed 0, nsga2 seed 0."""
    root = tmp_path_factory.mktemp("sweep")
    out = {}
    for name, arm, seed in (("000-paper-0", "paper", 0), ("002-nsga2-0", "nsga2", 0)):
        out[name] = _sweep_run(arm, seed, root / name)
    return root, out


def test_a_run_read_back_measures_what_the_in_memory_run_measures(sweep):
    """The paper's algorithm: every genome it simulated is in its individuals table, so equal in every measure."""
    _, out = sweep
    here, there = out["000-paper-0"]
    assert there["survivors_distinct"] == here["distinct"]
    assert {k: there[k] for k in COMPARED} == {k: here[k] for k in COMPARED}
    assert there["front"] == here["front"] and here["front_size"] > 0


def test_survivors_are_a_lower_bound_on_the_archive(sweep):
    """NSGA-II: fewer distinct genomes kept than simulated, and no measure better than the archive's."""
    _, out = sweep
    here, there = out["002-nsga2-0"]
    assert there["survivors_distinct"] < here["distinct"] == there["distinct"]
    assert there["steps"] == here["steps"] and there["evaluations"] == here["evaluations"]
    assert there["hv_fraction"] <= here["hv_fraction"]
    assert there["igd_plus"] >= here["igd_plus"] and there["epsilon"] >= here["epsilon"]
    assert there["longest_complete"] <= here["longest_complete"]


def test_an_arm_takes_its_runs_and_leaves_other_algorithms_alone(sweep):
    root, _ = sweep
    runs, unfinished = sw.arm_runs("paper", root)
    assert [r.name for r, _ in runs] == ["000-paper-0"] and unfinished == 0
    assert [r.name for r, _ in sw.arm_runs("nsga2", root)[0]] == ["002-nsga2-0"]


@pytest.mark.parametrize(("arm", "said"), [
    ("default", "000-paper-0 is not a run of arm default (its config differs in mutation, preset)"),
    ("epscma", "no run of arm epscma (epscma); its runs are of nsga2, paper"),
])
def test_a_folder_of_another_arms_runs_is_one_line_and_exit_2(sweep, tmp_path, capsys, arm, said):
    root, _ = sweep
    code = bench.main(["--from-sweep", f"{arm}={root}", "--sweep-cache", str(tmp_path / "cache"),
                       "--docs", str(tmp_path / "docs"), "--results", str(tmp_path / "results")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("python -m studies.optimisers: error: --from-sweep ")
    assert said in err
    assert not (tmp_path / "results").exists() and not (tmp_path / "cache").exists()


def test_the_section_is_written_and_a_rerun_reads_the_cache(sweep, tmp_path, capsys):
    root, _ = sweep
    docs = tmp_path / "docs"
    docs.mkdir()
    begin, end = bench.markers(sw.DISJOINT_SECTION)
    (docs / "optimisers.md").write_text(f"# Optimisers\n\nbefore\n\n{begin}\nOLD\n{end}\n\nafter\n")
    # the same run made in memory too, into the cache that --from-sweep reads beside the sweep
    assert bench.main(["--first-seed", "0", "--seeds", "1", "--budgets", f"{POP}x{GEN}", "--algorithms", "paper",
                       "--cache", str(tmp_path / "memory"), "--docs", str(tmp_path / "elsewhere"),
                       "--results", str(tmp_path / "elsewhere"), "--readme", str(tmp_path / "README.md"),
                       "--workers", "1"]) == 0
    args = ["--from-sweep", f"paper={root}", "--sweep-cache", str(tmp_path / "cache"), "--docs", str(docs),
            "--results", str(tmp_path / "results"), "--cache", str(tmp_path / "memory"), "--workers", "1",
            "--algorithms", "random"]
    assert bench.main(args) == 0
    text = (docs / "optimisers.md").read_text()
    assert "OLD" not in text and text.startswith("# Optimisers\n\nbefore\n") and text.endswith("after\n")
    # the paper's algorithm keeps every child: its survivors are its archive, in every measure
    assert "| paper (sweep) | 8x3 | 0 | " + " | ".join("1 of 1, 0" for _ in bench.METRICS) + " | yes |" in text
    assert "### Disjoint seeds, budget 8x3 (8 × 3)" in text and "| paper (sweep) | 0 |" in text
    capsys.readouterr()
    assert bench.main(args) == 0
    assert "0 sweep run(s) measured, 1 read from" in capsys.readouterr().err
