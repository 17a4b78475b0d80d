"""Each test of the study calibrated on small null data (a rate that could fail), and beats_chance on
hand-made populations: duplicates counted once, untestable runs, the pool's subset simulation."""

from __future__ import annotations

import numpy as np
import pytest

from brachiate.analysis import calibration as cal
from brachiate.analysis import stats
from brachiate.analysis.claims import beats_chance_reading
from brachiate.analysis.study import by_cell, genomes_from_uniforms, uniform_width
from brachiate.genome import KNOTS, GenomeBounds, random_population


def _rate(rows, claim, test, null):
    (r,) = [r for r in rows if r["claim"] == claim and r["test"] == test and r["null"] == null]
    return r


def test_the_old_trend_interval_is_anti_conservative_and_the_new_test_holds_its_level():
    rng = np.random.default_rng(cal.SEED)
    old = cal.per_run(cal.BLOCK, cal.walks, samples=60, rng=rng, resamples=100)
    t = cal.test_of("trend", cal.BLOCK)
    assert old.mean() > cal.TOLERANCE * t.alpha  # far above its 2.5% on driftless random walks
    assert cal.row(t, "random walks", old)["flagged"]
    new = cal.two_groups("trend", cal.walks, samples=300, rng=rng)
    primary = cal.row(cal.test_of("trend", cal.BM_NEUTRAL), "random walks", new[cal.BM_NEUTRAL])
    assert primary["false_positive_rate"] <= cal.TOLERANCE * cal.ALPHA and not primary["flagged"]
    signs = cal.sign_of_tau(cal.walks, samples=300, rng=rng)
    assert signs.mean() <= cal.TOLERANCE * cal.ALPHA


def test_fig5_naive_p_and_threshold_pass_by_chance_the_neutral_comparison_does_not():
    rng = np.random.default_rng(cal.SEED + 1)
    naive = cal.per_run(cal.NAIVE, cal.walks, samples=300, rng=rng)
    assert naive.mean() > 10 * 0.01  # scipy's p < 0.01 on two independent random walks
    strong = cal.per_run(cal.THRESHOLD, cal.walks, samples=300, rng=rng)
    assert strong.mean() > 0.05  # r >= 0.7 by chance alone
    res = cal.two_groups("fig5", cal.walks, samples=300, rng=rng)
    assert res[cal.BM_NEUTRAL].mean() <= cal.TOLERANCE * cal.ALPHA
    mixed = cal.two_groups("fig5", cal.ar1(0.5), samples=300, rng=rng, other=cal.ar1(0.95))
    assert mixed[cal.BM_NEUTRAL].mean() <= cal.TOLERANCE * cal.ALPHA  # spread differs, centre does not


def _pool(rng, n=3000):
    d = rng.uniform(15, 100, n)
    return {"distance": d, "periodicity": 0.2 * d + rng.normal(0, 5, n)}


def test_beats_chance_holds_its_level_on_distinct_genomes_the_members_test_does_not():
    rng = np.random.default_rng(cal.SEED + 2)
    res = cal.beats_chance(_pool(rng), samples=30, rng=rng, runs=20)
    assert res[cal.SIGN_AUC].mean() <= cal.TOLERANCE * cal.ALPHA
    assert res[cal.MW_MEMBERS].mean() > cal.TOLERANCE * cal.ALPHA  # relatives counted as independent


def test_fig6_wilcoxon_holds_its_level_under_permutation():
    rng = np.random.default_rng(cal.SEED + 3)
    last = [(rng.normal(size=m), rng.normal(size=m)) for m in rng.integers(5, 30, 40)]
    rejects = cal.fig6(last, samples=400, rng=rng)
    assert rejects.mean() <= cal.TOLERANCE * cal.ALPHA


def test_calibrate_writes_every_test_and_flags_the_bad_ones():
    rng = np.random.default_rng(0)
    series = [(np.cumsum(rng.normal(size=53)), np.cumsum(rng.normal(size=53))) for _ in range(10)]
    rows = cal.calibrate(samples=20, per_run_samples=20, series=series, pool=_pool(rng), last=None, runs=10)
    assert {"claim", "test", "alpha", "null", "samples", "false_positive_rate"} <= set(rows[0])
    keys = {(r["claim"], r["test"]) for r in rows}
    assert ("fig5", cal.BM_NEUTRAL) in keys and ("beats_chance", cal.SIGN_AUC) in keys
    assert _rate(rows, "fig5", cal.NAIVE, "random walks")["flagged"]
    assert cal.worst(rows, "fig5", cal.BM_NEUTRAL)["samples"] == 20


def test_beats_chance_counts_duplicates_once_and_reports_untestable_runs():
    rng = np.random.default_rng(4)
    pool = _pool(rng)
    # a run whose last generation is 3 genomes, each 30 times: 3 distinct, all more periodic than chance
    d = np.repeat([40.0, 50.0, 60.0], 30)
    p = 0.2 * d + 30
    first = stats.distinct_rows(np.column_stack([d, p]))
    assert first.tolist() == [0, 30, 60]
    r = beats_chance_reading(p[first], d[first], pool)
    assert r.testable and r.value == 1.0 and r.holds and "3 of 3" in r.note
    # two distinct brachiators, or three beyond the pool's range: untestable, not a failure
    two = beats_chance_reading(np.array([20.0, 21.0]), np.array([40.0, 50.0]), pool)
    far = beats_chance_reading(np.array([50.0, 51.0, 52.0]), np.array([150.0, 151.0, 152.0]), pool)
    assert not two.testable and not far.testable and "fewer than 3" in far.note
    rows = [{"cell": "c", "claim": "beats_chance", "holds": x.holds, "testable": x.testable} for x in (r, two, far)]
    (cell,) = by_cell(rows)
    assert cell["runs"] == 3 and cell["testable"] == 1 and cell["rate"] == 1.0
    assert stats.sign_test([r.value, np.nan, np.nan], 0.5) == pytest.approx(0.5)


def test_the_pool_draws_are_the_first_population_distribution():
    bounds = GenomeBounds()
    n = 50
    ns = 3
    rng = np.random.default_rng(7)
    u = np.empty((n, uniform_width(bounds)))
    u[:, :ns] = rng.random((n, ns))
    for m in range(2):
        for k in range(KNOTS + 1):
            u[:, ns + m * (KNOTS + 1) + k] = rng.random(n)
    np.testing.assert_allclose(genomes_from_uniforms(u, bounds), random_population(np.random.default_rng(7), n, bounds),
                               rtol=1e-12, atol=1e-12)


def test_matched_auc_is_a_half_on_null_data_and_one_above_every_match():
    rng = np.random.default_rng(5)
    pool = _pool(rng, 20000)
    d = rng.uniform(30, 80, 400)
    auc, m = stats.matched_auc(0.2 * d + rng.normal(0, 5, 400), d, pool["periodicity"], pool["distance"])
    assert m == 400 and abs(auc - 0.5) < 0.05
    auc, _ = stats.matched_auc(np.full(3, 1e9), np.array([30.0, 50.0, 70.0]), pool["periodicity"], pool["distance"])
    assert auc == 1.0


def test_brunner_munzel_on_separated_groups_is_the_exact_permutation_p():
    from math import comb

    p = stats.brunner_munzel(np.arange(5.0) + 10, np.arange(5.0))
    assert p == pytest.approx(1 / comb(10, 5))
    assert stats.brunner_munzel(np.arange(5.0), np.arange(5.0) + 10) == 1.0


def test_the_arms_are_tested_against_the_neutral_cell_and_holm_runs_over_the_primary_family():
    from brachiate.analysis.study import compare, tests_of

    values = {"selection.objective=paper": {"selection.objective": "paper"},
              "selection.objective=neutral": {"selection.objective": "neutral"}}
    rows = []
    for cell, shift in (("selection.objective=paper", 0.6), ("selection.objective=neutral", 0.0)):
        for i in range(20):
            rows.append({"run": f"{cell}{i}", "cell": cell, "claim": "fig5", "holds": False, "testable": True,
                         "value": float(np.tanh(shift + 0.02 * i))})
    calibration = [cal.row(cal.test_of("fig5", cal.BM_NEUTRAL), "walks", np.zeros(100, bool))]
    tests = tests_of(rows, values, calibration)
    (t,) = [r for r in tests if r["claim"] == "fig5" and r["test"] == cal.BM_NEUTRAL]
    assert t["cell"] == "selection.objective=paper" and t["reference"] == "selection.objective=neutral"
    assert t["p"] < 1e-6 and t["verdict"] == "rejects the null" and t["false_positive_rate"] == 0.0
    assert not [r for r in tests if r["cell"] == "selection.objective=neutral"]
    arm = [dict(r, cell="a") for r in rows if r["cell"].endswith("paper")]
    neutral = [r for r in rows if r["cell"].endswith("neutral")]
    fam = compare({"a": arm, "b": neutral}, neutral, calibration=calibration)
    primary = [r for r in fam if r["claim"] == "fig5"]
    assert len(primary) == 2 and all(r["family"] == "primary" for r in fam)
    # Holm over the whole primary family: the adjusted p is at least the raw one
    assert all(r["p_holm"] >= r["p"] for r in fam if np.isfinite(r["p"]))
    flagged = [cal.row(cal.test_of("fig5", cal.BM_NEUTRAL), "walks", np.ones(100, bool))]
    (t,) = [r for r in tests_of(rows, values, flagged) if r["test"] == cal.BM_NEUTRAL and r["claim"] == "fig5"]
    assert t["verdict"] == "test flagged: no verdict"


# --- the pool's subset simulation on a toy score of uniforms, whose conditional distribution is known -------

_D = 10


def _toy(u):
    """A score of uniform draws (the sum of their normal scores over √d, standard normal) and a measure
    independent of it (z₁ minus the mean of z, normal with variance 1 − 1/d whatever the score)."""
    from scipy.special import ndtri

    z = ndtri(np.clip(u, 1e-12, 1 - 1e-12))
    return z.sum(1) / np.sqrt(_D), z[:, 0] - z.mean(1)


def _random_walk(rng, z, step):  # a proposal that does not keep the standard normal distribution
    return z + step * rng.standard_normal(z.shape)


def _band_draws(propose, reps=200):
    """One state a band [3.5, 4) of the score (probability 2e-4: beyond 500 plain draws) from each of `reps`
    independent subset simulations: independent draws, so that a KS test is exact."""
    from brachiate.analysis.study import subset_simulation

    rng = np.random.default_rng(11)
    picks, levels = [], []
    for _ in range(reps):
        s = subset_simulation(_toy, rng.random((500, _D)), rng=rng, cover=4.0, level_samples=500, propose=propose)
        band = np.flatnonzero((s["score"] >= 3.5) & (s["score"] < 4.0))
        levels.append(int(s["level"].max()))
        if band.size:
            picks.append(s["extra"][rng.choice(band)])
    return np.array(picks), np.array(levels)


def test_subset_simulation_draws_the_conditional_distribution_and_a_biased_sampler_fails_the_check():
    from scipy import stats as sps

    known = sps.norm(0, np.sqrt(1 - 1 / _D)).cdf  # the measure's distribution given any band of the score
    picks, levels = _band_draws(None)
    assert picks.size >= 190 and levels.min() >= 2  # the band is reached, through levels
    assert sps.kstest(picks, known).pvalue > 0.05
    biased, _ = _band_draws(_random_walk)  # random-walk proposals kept inside the level: too wide a spread
    assert sps.kstest(biased, known).pvalue < 1e-4


def test_the_pool_extension_stops_at_its_cost_cap_and_traces_each_level():
    from brachiate.analysis.study import subset_simulation

    rng = np.random.default_rng(12)
    trace = []
    s = subset_simulation(_toy, rng.random((1000, _D)), rng=rng, cover=10.0, level_samples=500,
                          max_simulations=4000, trace=trace)
    assert 2 <= len(trace) and trace[-1].simulations <= 4000  # cover 10 is out of reach: the cap stops it
    assert all(a.threshold < b.threshold for a, b in zip(trace, trace[1:], strict=False))
    assert all(a.lineages >= b.lineages for a, b in zip(trace, trace[1:], strict=False))
    for lv in trace:  # every state of a level lies at or above its threshold, and descends from a plain draw
        mine = s["level"] == lv.level
        assert mine.any() and s["score"][mine].min() >= lv.threshold
    assert s["lineage"].max() < 1000 and (s["level"] == 0).sum() == 1000


def test_the_long_range_null_draws_far_and_keeps_lineages_apart():
    rng = np.random.default_rng(13)
    n = 4000
    d = np.concatenate([rng.uniform(15, 100, n), rng.uniform(100, 130, n)])
    pool = {"distance": d, "periodicity": 0.2 * d + rng.normal(0, 5, 2 * n), "lineage": np.repeat(np.arange(80), 100)}
    ref, held = cal.split_pool(pool, rng, "lineage")
    assert not set(pool["lineage"][ref]) & set(pool["lineage"][held]) and held.size + ref.size == 2 * n
    res = cal.beats_chance(pool, samples=20, rng=rng, runs=10, at_least=110.0, split="state", earlier=False)
    assert res["testable"].min() >= 8 and res[cal.SIGN_AUC].mean() <= cal.TOLERANCE * cal.ALPHA
    with pytest.raises(ValueError, match="unknown split"):
        cal.split_pool(pool, rng, "genome")


def test_the_pools_reach_is_the_first_distance_without_its_matches():
    from brachiate.analysis.study import matched_reach

    d = np.concatenate([np.linspace(20, 80, 2401), [90.0] * 30])  # 40 a metre up to 80 m, then one gap
    assert matched_reach(d, k=20, band=2.5) == pytest.approx(82.5, abs=0.5)
    assert matched_reach(np.linspace(20, 80, 2401), k=20, band=2.5) >= 82.0
    assert matched_reach(np.zeros(0)) == 30.0


def test_lineage_aware_matching_counts_a_chain_once():
    # 200 repeats of one chain right at 50 m with a high P, and 30 other lineages' states nearby with a low one
    d = np.concatenate([np.full(200, 50.0), np.linspace(48, 52, 30)])
    p = np.concatenate([np.full(200, 9.0), np.full(30, 1.0)])
    lineage = np.concatenate([np.zeros(200, int), np.arange(1, 31)])
    plain, _ = stats.matched_auc([5.0], [50.0], p, d, k=20)
    own, m = stats.matched_auc([5.0], [50.0], p, d, k=20, lineage=lineage)
    assert plain == 0.0  # every match a repeat of the one chain
    assert m == 1 and own == pytest.approx(19 / 20)  # the chain once, 19 other lineages
    auc, m = stats.matched_auc([5.0], [50.0], p, d, k=40, lineage=lineage)  # 31 lineages: too few
    assert m == 0 and np.isnan(auc)


def test_a_pool_under_another_measure_computes_only_that_measure_within_the_runs_bounds(monkeypatch):
    """The pool's periodicity under a secondary measure comes from the batched variants, asked for that measure
    alone (the fixed point's Newton is not run for steady) and within the run's own genome bounds."""
    from brachiate.analysis import study
    from brachiate.evolution.config import preset

    config = preset("paper")
    calls = []

    def spy(genomes, **kw):
        calls.append(kw)
        return {m: np.zeros(len(genomes)) for m in kw["names"]}

    monkeypatch.setattr(study, "variants", spy)
    pool = study.null_pool(config, samples=60, measure="steady")
    assert calls and all(c["names"] == ("steady",) and c["bounds"] is config.genome for c in calls)
    assert pool["periodicity"] is pool["steady"] and pool["steady"].shape == pool["distance"].shape


def _chained_pool(rng, *, local=300, wide=3, per_local=10, per_wide=800):
    """A pool with lineages as a subset simulation leaves them: many local chains (a few states near one
    distance, each with its own offset in P) and a few wide ones that wander over every distance and hold most
    of the states, so that a brachiator's 20 nearest states are mostly the wide chains'."""
    d, p, lineage = [], [], []
    for i in range(local + wide):
        n = per_local if i < local else per_wide
        x = rng.uniform(20, 100) + rng.uniform(-2, 2, n) if i < local else rng.uniform(20, 100, n)
        offset = rng.normal(0, 1.0 if i < local else 4.0)
        d.append(x), p.append(0.2 * x + offset + rng.normal(0, 0.3, n)), lineage.append(np.full(n, i))
    return {"distance": np.concatenate(d), "periodicity": np.concatenate(p), "lineage": np.concatenate(lineage)}


def test_the_plain_sign_test_fails_a_pool_of_few_wide_chains_split_by_lineage():
    # the failure amendment 2 answers: every null run matched against the same few chains of the one pool
    rng = np.random.default_rng(cal.SEED + 30)
    pool = _chained_pool(rng)
    res = cal.beats_chance(pool, samples=30, rng=rng, runs=15, split="lineage", earlier=False)
    assert res["testable"].min() == 15 and res[cal.SIGN_AUC].mean() > 4 * cal.ALPHA
    far = cal.beats_chance(pool, samples=5, rng=rng, runs=15, split="lineage", earlier=False, lineage_matches=True,
                           at_least=1e9)
    assert far["testable"].max() == 0 and not far[cal.SIGN_AUC].any()  # nothing testable rejects nothing


def test_calibrate_keys_the_lineage_matched_rows_apart_and_splits_by_lineage():
    rng = np.random.default_rng(cal.SEED + 31)
    rows = cal.calibrate(samples=20, per_run_samples=5, pool=_chained_pool(rng), runs=10, earlier=False)
    beats = {(r["claim"], r["test"]): r for r in rows if "permutation" in r["null"]}
    assert set(beats) == {("beats_chance", cal.SIGN_AUC), ("selection", cal.BM_SELECTION),
                          ("beats_chance_lineage", cal.SIGN_AUC), ("selection_lineage", cal.BM_SELECTION)}
    assert all("split by lineage" in r["null"] for r in beats.values())
    assert "lineage of its own" in beats["beats_chance_lineage", cal.SIGN_AUC]["null"]
    assert beats["beats_chance_lineage", cal.SIGN_AUC]["role"] == "confirmatory"
    assert beats["beats_chance", cal.SIGN_AUC]["flagged"]  # the few wide chains, as above


def test_beats_chance_by_lineage_needs_twenty_lineages_where_plain_matching_needs_twenty_states():
    rng = np.random.default_rng(5)
    # 25 lineages at 40-60 m (P low), and one chain of 500 states at 80 m (P high)
    d = np.concatenate([rng.uniform(40, 60, 25 * 40), rng.uniform(79, 81, 500)])
    p = np.concatenate([rng.uniform(0, 1, 25 * 40), rng.uniform(5, 6, 500)])
    pool = {"distance": d, "periodicity": p, "lineage": np.concatenate([np.repeat(np.arange(25), 40),
                                                                         np.full(500, 99)])}
    near = beats_chance_reading(np.full(4, 3.0), np.array([45.0, 50.0, 52.0, 55.0]), pool, by_lineage=True)
    assert near.testable and near.value == 1.0 and "4 of 4" in near.note
    far_p, far_d = np.full(4, 3.0), np.array([79.5, 80.0, 80.2, 80.5])
    plain = beats_chance_reading(far_p, far_d, pool)
    own = beats_chance_reading(far_p, far_d, pool, by_lineage=True)
    assert plain.testable and plain.value == 0.0  # 20 states of the one chain
    assert not own.testable and "distinct lineages" in own.note and "fewer than 3" in own.note
    bare = beats_chance_reading(far_p, far_d, {"distance": d, "periodicity": p}, by_lineage=True)
    assert not bare.testable and "lineages" in bare.note


def test_the_confirmatory_family_is_its_own_holm_family_and_leaves_the_primary_one_alone():
    from brachiate.analysis.study import compare

    def arm(values, claim):
        return [{"run": f"r{i}", "cell": "c", "claim": claim, "value": v, "holds": v > 0.5, "testable": True}
                for i, v in enumerate(values)]

    high = np.linspace(0.6, 0.9, 20)
    arms = {"a": arm(high, "beats_chance") + arm(high, "beats_chance_lineage"),
            "b": arm(high - 0.4, "beats_chance") + arm(high - 0.4, "beats_chance_lineage")}
    primary = compare(arms, [], calibration=[])
    assert {r["claim"] for r in primary} >= {"beats_chance"} and "beats_chance_lineage" not in {
        r["claim"] for r in primary}
    conf = compare(arms, [], calibration=[], role="confirmatory")
    assert [(r["cell"], r["claim"], r["role"]) for r in conf] == [("a", "beats_chance_lineage", "confirmatory"),
                                                                   ("b", "beats_chance_lineage", "confirmatory")]
    assert {r["family"] for r in conf} == {"confirmatory"}
    (a,) = [r for r in conf if r["cell"] == "a"]
    assert a["p"] == pytest.approx(stats.sign_test(high, 0.5)) and a["p_holm"] == pytest.approx(2 * a["p"])
    assert a["verdict"] == "not calibrated"  # no calibration row: no verdict


def test_lineage_matching_by_a_window_is_the_whole_bands_reading():
    # the windowed search (a few hundred states either side) must pick what a scan of the whole band picks,
    # ties and chains' repeats included; a dense pool makes the window decide, a sparse one the band
    rng = np.random.default_rng(8)
    for n, lineages, decimals in ((60_000, 300, 1), (3000, 40, 0), (20_000, 2000, 2)):
        d = np.round(rng.uniform(15, 125, n), decimals)
        p, lineage = np.round(rng.normal(size=n), 1), rng.integers(0, lineages, n)
        qd, qp = rng.uniform(10, 130, 40), np.round(rng.normal(size=40), 1)
        index = stats.lineage_index(p, d, lineage)
        got = stats.matched_auc(qp, qd, p, d, lineage=lineage)
        assert stats.matched_auc(qp, qd, p, d, index=index) == got
        keys = np.unique(np.column_stack([d, p, lineage]), axis=0)
        sd, sp, sl = keys[:, 0], keys[:, 1], keys[:, 2]
        aucs = []
        for x, y in zip(qp, qd, strict=True):  # the whole band, by hand
            inside = np.flatnonzero(np.abs(sd - y) <= 2.5)
            inside = inside[np.lexsort((inside, np.abs(sd[inside] - y)))]
            _, first = np.unique(sl[inside], return_index=True)
            if first.size >= 20:
                q = sp[inside[np.sort(first)[:20]]]
                aucs.append(np.mean(x > q) + 0.5 * np.mean(x == q))
        assert got[1] == len(aucs) and (got[0] == pytest.approx(np.mean(aucs)) if aucs else np.isnan(got[0]))
