"""Every test of the study, calibrated: its false-positive rate at its nominal α on null data of the same
shape and dependence as the study's (docs/study.md, Pre-registration and Calibration).

A *test* here is what decides a claim: the primary tests across runs (an arm's per-run statistics against
the neutral control's, a sign test of the per-run AUC, a Wilcoxon test of the per-run Fisher z), the
secondary ones, and the earlier study's per-run rules, kept to show what they were worth. Each is run on
`samples` null data sets drawn so that the null holds by construction:

- emergence (fig5) and trend: series of `length` generations, one pair (mean D, mean P) a run, drawn as
  driftless random walks, stationary AR(1) series, two groups of different dependence, or surrogates of a
  sweep's own runs (joint phase randomisation keeps each run's auto- and cross-spectrum, AR(1) fits keep
  each series' lag-1 dependence);
- beats_chance: "evolved" brachiators drawn from a random pool, held apart from the reference part it is
  matched against (a label permutation between evolved and random), with duplicates as in a generation
  whose members share parents;
- fig6: each run's (P, η) pairs with η permuted within the run.

`calibrate(...)` returns one row per test and null: claim, test, role, alpha, null, samples,
false_positive_rate, its Wilson 95% interval, and `flagged` (the rate exceeds `TOLERANCE` × α: the test is
not used for a verdict).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps

from . import stats

#: A test whose measured false-positive rate exceeds TOLERANCE × its α is flagged and not used.
TOLERANCE = 1.5
ALPHA = 0.05
RUNS = 30  # runs an arm has (the study's seeds)
LENGTH = 53  # generations of a run at the paper's budget
SEED = 10_000  # null data are drawn from seeds apart from the study's (0-29)

#: Test keys: the study's tables name a test by them.
BM_NEUTRAL = "brunner_munzel_vs_neutral"
MW_NEUTRAL = "mann_whitney_vs_neutral"
SIGN_AUC = "sign_test_auc"
WILCOXON_Z = "wilcoxon_fisher_z"
BM_SELECTION = "brunner_munzel_two_sided"
SIGN_TAU = "sign_test_tau"
SURROGATE = "ar1_surrogate_p"
NAIVE = "pearson_p_naive"
THRESHOLD = "r_at_least_0.7"
BLOCK = "moving_block_interval"
MW_MEMBERS = "mann_whitney_over_members"


@dataclass(frozen=True)
class Test:
    claim: str
    key: str
    role: str  # primary | secondary | earlier (the earlier study's rule, not used)
    alpha: float
    about: str


TESTS = (
    Test("fig5", BM_NEUTRAL, "primary", ALPHA, "per-run r of the generation means, arm > neutral (Brunner-Munzel)"),
    Test("trend", SIGN_TAU, "primary", ALPHA, "per-run Kendall τ of mean P over generations > 0 (sign test)"),
    Test("beats_chance", SIGN_AUC, "primary", ALPHA, "per-run distance-matched AUC > 0.5 (sign test)"),
    Test("fig6", WILCOXON_Z, "primary", ALPHA, "per-run Fisher z of Spearman ρ(P, η) > 0 (Wilcoxon)"),
    Test("selection", BM_SELECTION, "primary", ALPHA, "per-run AUC, paper selection ≠ distance control "
                                                      "(Brunner-Munzel)"),
    Test("fig5", MW_NEUTRAL, "secondary", ALPHA, "per-run r, arm > neutral (Mann-Whitney)"),
    Test("trend", MW_NEUTRAL, "secondary", ALPHA, "per-run τ, arm > neutral (Mann-Whitney)"),
    Test("trend", BM_NEUTRAL, "secondary", ALPHA, "per-run τ, arm > neutral (Brunner-Munzel; the neutral "
                                                  "control's P falls, docs/study.md)"),
    Test("fig5", SURROGATE, "secondary", ALPHA, "within one run: r against AR(1) surrogates of each series"),
    Test("fig5", NAIVE, "earlier", 0.01, "within one run: scipy's Pearson p < 0.01 (the old run report)"),
    Test("fig5", THRESHOLD, "earlier", ALPHA, "within one run: r ≥ 0.7 (the old hold rule; no nominal α: "
                                              "compared with 0.05)"),
    Test("trend", BLOCK, "earlier", 0.025, "within one run: moving-block 95% interval of τ above 0"),
    Test("beats_chance", MW_MEMBERS, "earlier", ALPHA, "within one run: Mann-Whitney over the last generation's "
                                                       "members, duplicates counted"),
    Test("beats_chance_lineage", SIGN_AUC, "confirmatory", ALPHA, "per-run AUC, each match from a lineage of its "
                                                                  "own, > 0.5 (sign test; amendment 2)"),
    Test("selection_lineage", BM_SELECTION, "secondary", ALPHA, "per-run AUC with each match from a lineage of "
                                                               "its own, paper selection ≠ distance control"),
)

#: The claim a beats_chance test's rows are calibrated under: plain matching, or each match from its own
#: lineage (amendment 2).
BEATS = {False: ("beats_chance", "selection"), True: ("beats_chance_lineage", "selection_lineage")}


def test_of(claim: str, key: str) -> Test:
    for t in TESTS:
        if t.claim == claim and t.key == key:
            return t
    raise KeyError(f"no test {key!r} of claim {claim!r}")


def row(test: Test, null: str, rejects) -> dict:
    rejects = np.asarray(rejects, bool)
    n, k = int(rejects.size), int(rejects.sum())
    lo, hi = _wilson(k, n)
    rate = k / n if n else float("nan")
    return {"claim": test.claim, "test": test.key, "role": test.role, "alpha": test.alpha, "null": null,
            "samples": n, "false_positive_rate": rate, "ci_low": lo, "ci_high": hi,
            "flagged": bool(n and rate > TOLERANCE * test.alpha)}


def _wilson(k: int, n: int) -> tuple[float, float]:
    if n == 0:
        return float("nan"), float("nan")
    z = sps.norm.ppf(0.975)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return float(mid - half), float(mid + half)


# --- null series -----------------------------------------------------------------------------------------

#: A pair maker: (rng, n, length) -> (x, y), n independent runs' series, the null true by construction.
Pairs = Callable[[np.random.Generator, int, int], tuple[np.ndarray, np.ndarray]]


def walks(rng, n, length):
    return stats.random_walks(rng, n, length), stats.random_walks(rng, n, length)


def ar1(phi: float) -> Pairs:
    def make(rng, n, length):
        return stats.ar1_series(rng, n, length, phi), stats.ar1_series(rng, n, length, phi)
    return make


def fitted(series: list[tuple[np.ndarray, np.ndarray]]) -> Pairs:
    """Independent AR(1) surrogates of a sweep's runs: each null run takes one run's two fitted AR(1)s."""
    fits = [(stats.ar1_fit(x), stats.ar1_fit(y)) for x, y in series]

    def make(rng, n, length):
        pick = rng.integers(0, len(fits), n)
        px = np.array([fits[i][0][1] for i in pick])
        py = np.array([fits[i][1][1] for i in pick])
        return stats.ar1_series(rng, n, length, px), stats.ar1_series(rng, n, length, py)
    return make


def joint_phase(series: list[tuple[np.ndarray, np.ndarray]]) -> Pairs:
    """Joint phase surrogates of a sweep's runs: the same random phases added to both series of a run keep
    their autocorrelations and their cross-correlation; each null run is a surrogate of one random run."""
    clean = [(np.asarray(x, float), np.asarray(y, float)) for x, y in series]
    clean = [(x, y) for x, y in clean if x.size >= 8 and np.all(np.isfinite(x)) and np.all(np.isfinite(y))]

    def make(rng, n, length):
        xs, ys = np.empty((n, length)), np.empty((n, length))
        for k, i in enumerate(rng.integers(0, len(clean), n)):
            x, y = clean[i]
            fx, fy = np.fft.rfft(x - x.mean()), np.fft.rfft(y - y.mean())
            ph = np.exp(1j * rng.uniform(0, 2 * np.pi, fx.size))
            ph[0] = 1
            if x.size % 2 == 0:
                ph[-1] = 1
            sx = np.fft.irfft(fx * ph, n=x.size) + x.mean()
            sy = np.fft.irfft(fy * ph, n=x.size) + y.mean()
            xs[k], ys[k] = np.resize(sx, length), np.resize(sy, length)
        return xs, ys
    return make


def _group_stat(kind: str, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return stats.rowwise_pearson(x, y) if kind == "fig5" else stats.rowwise_kendall(np.arange(y.shape[1]), y)


# --- the series tests ------------------------------------------------------------------------------------


def two_groups(claim: str, pairs: Pairs, *, samples: int, rng, runs: int = RUNS, length: int = LENGTH,
               other: Pairs | None = None) -> dict[str, np.ndarray]:
    """The fig5/trend tests against the neutral control on `samples` null studies: `runs` arm runs and `runs`
    neutral runs, both drawn from `pairs` (or the arm from `other`: same centre, different dependence);
    rejections at α of Brunner-Munzel (primary) and Mann-Whitney (secondary)."""
    ax, ay = (other or pairs)(rng, samples * runs, length)
    bx, by = pairs(rng, samples * runs, length)
    a = _group_stat(claim, ax, ay).reshape(samples, runs)
    b = _group_stat(claim, bx, by).reshape(samples, runs)
    mw = sps.mannwhitneyu(a, b, alternative="greater", axis=1).pvalue
    import warnings

    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        bm = sps.brunnermunzel(a, b, alternative="greater", axis=1).pvalue
    bad = ~np.isfinite(bm)  # complete separation: the exact p (stats.brunner_munzel)
    bm[bad] = [stats.brunner_munzel(a[i], b[i]) for i in np.flatnonzero(bad)]
    return {BM_NEUTRAL: bm < ALPHA, MW_NEUTRAL: mw < ALPHA}


def sign_of_tau(pairs: Pairs, *, samples: int, rng, runs: int = RUNS, length: int = LENGTH) -> np.ndarray:
    _, y = pairs(rng, samples * runs, length)
    tau = stats.rowwise_kendall(np.arange(length), y).reshape(samples, runs)
    pos, n = (tau > 0).sum(axis=1), (tau != 0).sum(axis=1)
    p = sps.binom.sf(pos - 1, n, 0.5)
    return p < ALPHA


def per_run(test_key: str, pairs: Pairs, *, samples: int, rng, length: int = LENGTH,
            resamples: int = 199) -> np.ndarray:
    """A within-run rule on `samples` null runs (x and y independent, no trend): the fraction that pass."""
    x, y = pairs(rng, samples, length)
    if test_key == THRESHOLD:
        return stats.rowwise_pearson(x, y) >= 0.7
    if test_key == NAIVE:
        r = stats.rowwise_pearson(x, y)
        t = r * np.sqrt((length - 2) / np.maximum(1 - r * r, 1e-12))
        return 2 * sps.t.sf(np.abs(t), length - 2) < 0.01
    if test_key == SURROGATE:
        return np.array([stats.surrogate_p(x[i], y[i], resamples=resamples, seed=int(rng.integers(1 << 31)))
                         < ALPHA for i in range(samples)])
    if test_key == BLOCK:  # stats.block_bootstrap_ci's resampling, its statistic (τ-b) vectorised
        g = np.arange(length, dtype=float)
        b = stats.block_length(length)
        out = []
        for i in range(samples):
            starts = rng.integers(0, length - b + 1, size=(resamples, -(-length // b)))
            idx = (starts[:, :, None] + np.arange(b)).reshape(resamples, -1)[:, :length]
            tau = stats.rowwise_kendall_b(g[idx], y[i][idx])
            tau = tau[np.isfinite(tau)]
            out.append(bool(tau.size) and np.percentile(tau, 2.5) > 0)
        return np.array(out)
    raise KeyError(test_key)


# --- beats_chance ----------------------------------------------------------------------------------------


def _null_run(rng, held_d, free: np.ndarray, distinct: int, members: int, at_least: float = -math.inf):
    """One null 'evolved' generation: `distinct` held-out random brachiators near a random distance (as a
    converged population is; at least `at_least` m), none used by another null run of the same study (runs
    are independent), each repeated so that the generation has `members` (shared parents). `free` marks the
    unused ones; None when no free one lies at `at_least` or beyond."""
    idx = np.flatnonzero(free)
    far = idx[held_d[idx] >= at_least]
    if far.size == 0:
        return None
    centre = held_d[far[rng.integers(far.size)]]
    pick = idx[np.argsort(np.abs(held_d[idx] - centre), kind="stable")[:distinct]]
    free[pick] = False
    reps = rng.multinomial(members - pick.size, np.full(pick.size, 1 / pick.size)) + 1
    return pick, reps


def split_pool(pool: dict, rng, by: str = "state", *, groups=None) -> tuple[np.ndarray, np.ndarray]:
    """A random half of the pool's distinct brachiators as the reference, the other half held out (the
    null's 'evolved' ones): by `state` (each distinct (distance, periodicity) once), or by `lineage` (the
    subset simulation's chains that descend from one plain draw kept on one side, so that the held-out ones
    are not relatives of their matches). `groups` is `split_groups(pool, by)`, computed once for many
    splits."""
    labels, once = groups if groups is not None else split_groups(pool, by)
    ref = np.isin(labels, rng.permutation(np.unique(labels))[: np.unique(labels).size // 2])
    return np.flatnonzero(ref), np.flatnonzero(~ref & once)


def split_groups(pool: dict, by: str) -> tuple[np.ndarray, np.ndarray]:
    """Each pool state's group for `split_pool` (its lineage, or its distinct state) and whether it is the
    first of its distinct state."""
    d, p = np.asarray(pool["distance"], float), np.asarray(pool["periodicity"], float)
    _, first, inverse = np.unique(np.column_stack([d, p]), axis=0, return_index=True, return_inverse=True)
    if by == "lineage" and "lineage" in pool:
        labels = np.asarray(pool["lineage"])
    elif by in {"state", "lineage"}:
        labels = inverse.ravel()
    else:
        raise ValueError(f"unknown split {by!r} (allowed: state, lineage)")
    once = np.zeros(d.size, bool)
    once[first] = True
    return labels, once


def beats_chance(pool: dict, *, samples: int, rng, runs: int = RUNS, distinct: int = 20, members: int = 90,
                 k: int = 20, band: float = 2.5, at_least: float = -math.inf, split: str = "state",
                 earlier: bool = True, lineage_matches: bool = False) -> dict[str, np.ndarray]:
    """The primary test (sign test of the per-run AUC on distinct brachiators), the earlier one (Mann-Whitney
    over members with duplicates, each matched to its nearest random one) and the selection contrast
    (two-sided Brunner-Munzel of two arms' AUC), on null runs drawn from `pool` (distance, periodicity of
    random 60-swing brachiators): each sample splits the pool at random (`split_pool`, by `split`) into a
    reference half and a held-out half from which the null runs' 'evolved' brachiators come, centred at
    `at_least` m or beyond (the strong range). A sample whose runs are all untestable rejects nothing; the
    returned `testable` holds each sample's testable runs. With `lineage_matches`, each match of a
    brachiator comes from a lineage of its own (`stats.matched_auc`'s `lineage`)."""
    d, p = np.asarray(pool["distance"], float), np.asarray(pool["periodicity"], float)
    primary, earlier_rejects, selection, testable = [], [], [], []
    groups = split_groups(pool, split)
    for _ in range(samples):
        ref, held = split_pool(pool, rng, split, groups=groups)
        index = stats.lineage_index(p[ref], d[ref], np.asarray(pool["lineage"])[ref]) if lineage_matches else None
        aucs = []
        free = np.ones(held.size, bool)
        for r in range(2 * runs):
            drawn = _null_run(rng, d[held], free, distinct, members, at_least) if free.sum() >= distinct else None
            if drawn is None:
                aucs.append(np.nan)
                continue
            pick, reps = drawn
            ev_d, ev_p = d[held][pick], p[held][pick]
            auc, matched = stats.matched_auc(ev_p, ev_d, p[ref], d[ref], k=k, band=band, index=index)
            aucs.append(auc if matched >= 3 else np.nan)
            if r == 0 and earlier:  # the earlier test, one run per sample
                md, mp = np.repeat(ev_d, reps), np.repeat(ev_p, reps)
                sd_order = np.argsort(d[ref], kind="stable")
                sd, sp = d[ref][sd_order], p[ref][sd_order]
                j = np.clip(np.searchsorted(sd, md), 1, sd.size - 1)
                j = np.where(np.abs(sd[j - 1] - md) <= np.abs(sd[j] - md), j - 1, j)
                earlier_rejects.append(sps.mannwhitneyu(mp, sp[j], alternative="greater").pvalue < ALPHA)
        a = np.asarray(aucs)
        testable.append(int(np.isfinite(a[:runs]).sum()))
        primary.append(stats.sign_test(a[:runs], 0.5) < ALPHA)
        selection.append(stats.brunner_munzel(a[:runs], a[runs:], "two-sided") < ALPHA)
    return {SIGN_AUC: np.array(primary), MW_MEMBERS: np.array(earlier_rejects), BM_SELECTION: np.array(selection),
            "testable": np.array(testable)}


# --- fig6 ------------------------------------------------------------------------------------------------


def fig6(last: list[tuple[np.ndarray, np.ndarray]], *, samples: int, rng, runs: int = RUNS) -> np.ndarray:
    """The primary fig6 test on null studies: `runs` runs drawn from `last` (each run's distinct 60-swing
    brachiators' P and η), η permuted within each run; the per-run Spearman ρ as Fisher z; Wilcoxon z > 0."""
    ranks = []
    for a, b in last:
        a, b = np.asarray(a, float), np.asarray(b, float)
        ok = np.isfinite(a) & np.isfinite(b)
        if ok.sum() >= 5 and np.ptp(a[ok]) > 0 and np.ptp(b[ok]) > 0:
            ranks.append((sps.rankdata(a[ok]), sps.rankdata(b[ok])))
    if not ranks:
        return np.zeros(0, bool)
    pick = rng.integers(0, len(ranks), (samples, runs))
    z = np.empty((samples, runs))
    for i, (ra, rb) in enumerate(ranks):  # every draw of run i at once: η's ranks permuted within the run
        where = pick == i
        m = int(where.sum())
        if m:
            perm = np.argsort(rng.random((m, rb.size)), axis=1)
            rho = stats.rowwise_pearson(np.broadcast_to(ra, (m, ra.size)), rb[perm])
            z[where] = np.arctanh(np.clip(rho, -0.999999, 0.999999))
    p = sps.wilcoxon(z, alternative="greater", axis=1).pvalue
    return p < ALPHA


# --- all of them -----------------------------------------------------------------------------------------


def calibrate(*, samples: int = 1000, seed: int = SEED, runs: int = RUNS, length: int = LENGTH,
              series: list | None = None, pool: dict | None = None, last: list | None = None,
              per_run_samples: int | None = None, earlier: bool = True) -> list[dict]:
    """Every test's false-positive rate on null data (the module docstring says which): `samples` null
    studies for the tests across runs, `per_run_samples` (default `samples`) null runs for the within-run
    rules. `series` (each run's (mean D, mean P) over generations), `pool` (random 60-swing brachiators'
    distance and periodicity) and `last` (each run's distinct 60-swing brachiators' (P, η)) add the nulls
    drawn from a sweep's own data; without them only the generic nulls run (no beats_chance or fig6 row)."""
    rng = np.random.default_rng(seed)
    per = per_run_samples or samples
    nulls: list[tuple[str, Pairs]] = [("random walks", walks), ("AR(1) φ = 0.8", ar1(0.8))]
    usable = [(x, y) for x, y in series or [] if len(x) >= 8 and np.all(np.isfinite(x)) and np.all(np.isfinite(y))]
    if usable:  # the sweep's own runs, when they are long enough to be fitted
        nulls += [("AR(1) fits of the sweep's runs", fitted(usable)),
                  ("joint phase surrogates of the sweep's runs", joint_phase(usable))]
    rows = []
    for claim in ("fig5", "trend"):
        cases = [(name, pairs, None) for name, pairs in nulls]
        cases += [("arm AR(1) φ = 0.95 against neutral φ = 0.5", ar1(0.5), ar1(0.95)),
                  ("arm AR(1) φ = 0.5 against neutral φ = 0.95", ar1(0.95), ar1(0.5))]
        for name, pairs, other in cases:
            res = two_groups(claim, pairs, samples=samples, rng=rng, runs=runs, length=length, other=other)
            for key, rejects in res.items():
                rows.append(row(test_of(claim, key), name, rejects))
    for name, pairs in nulls:
        rows.append(row(test_of("trend", SIGN_TAU), name, sign_of_tau(pairs, samples=samples, rng=rng, runs=runs,
                                                                      length=length)))
    within = [("fig5", SURROGATE)] + ([("fig5", NAIVE), ("fig5", THRESHOLD), ("trend", BLOCK)] if earlier else [])
    for claim, key in within:
        for name, pairs in nulls[:2]:
            rows.append(row(test_of(claim, key), name, per_run(key, pairs, samples=per, rng=rng, length=length)))
    if pool is not None and np.asarray(pool["distance"]).size >= 200:
        split = "lineage" if "lineage" in pool else "state"
        for own in (False, True) if split == "lineage" else (False,):
            res = beats_chance(pool, samples=max(1, samples // 5), rng=rng, runs=runs, split=split,
                               earlier=earlier and not own, lineage_matches=own)
            null = f"label permutation: evolved drawn from half of the random pool, split by {split}"
            null += ", each match from a lineage of its own" if own else ""
            claim, contrast = BEATS[own]
            rows.append(row(test_of(claim, SIGN_AUC), null, res[SIGN_AUC]))
            rows.append(row(test_of(contrast, BM_SELECTION), null, res[BM_SELECTION]))
            if earlier and not own:
                rows.append(row(test_of("beats_chance", MW_MEMBERS), null + ", 90 members of 20 distinct",
                                res[MW_MEMBERS]))
    rejects = fig6(last, samples=samples, rng=rng, runs=runs) if last else np.zeros(0, bool)
    if rejects.size:
        rows.append(row(test_of("fig6", WILCOXON_Z), "η permuted within each run", rejects))
    return rows


def worst(rows: list[dict], claim: str, test: str) -> dict | None:
    """The calibration row of a test with its highest measured rate over the nulls (None if not measured)."""
    mine = [r for r in rows if r["claim"] == claim and r["test"] == test]
    return max(mine, key=lambda r: r["false_positive_rate"]) if mine else None
