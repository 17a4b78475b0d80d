"""Correlations with p-values and bootstrap intervals, over the finite pairs only (the rest counted)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _scipy():
    """scipy.stats, imported when a statistic first needs it (its import is a large part of a report's)."""
    from scipy import stats

    return stats


@dataclass(frozen=True)
class Correlation:
    """Pearson and Spearman coefficients of (x, y) with p-values and bootstrap 95% intervals."""

    n: int  # finite pairs used
    excluded: int  # pairs with a non-finite value, not used
    pearson: float
    pearson_p: float
    spearman: float
    spearman_p: float
    pearson_ci: tuple[float, float] = (float("nan"), float("nan"))
    spearman_ci: tuple[float, float] = (float("nan"), float("nan"))

    def to_dict(self) -> dict:
        return {
            "n": self.n,
            "excluded": self.excluded,
            "pearson": self.pearson,
            "pearson_p": self.pearson_p,
            "pearson_ci": list(self.pearson_ci),
            "spearman": self.spearman,
            "spearman_p": self.spearman_p,
            "spearman_ci": list(self.spearman_ci),
        }


def _coefficients(x, y):
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return float("nan"), float("nan"), float("nan"), float("nan")
    p = _scipy().pearsonr(x, y)
    s = _scipy().spearmanr(x, y)
    return float(p.statistic), float(p.pvalue), float(s.statistic), float(s.pvalue)


def _rowwise_pearson(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Pearson's r of every row pair at once (NaN where a row is constant)."""
    xc = x - x.mean(axis=1, keepdims=True)
    yc = y - y.mean(axis=1, keepdims=True)
    den = np.sqrt((xc * xc).sum(axis=1) * (yc * yc).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (xc * yc).sum(axis=1) / den, np.nan)


def _percentiles(v: np.ndarray) -> tuple[float, float]:
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    lo, hi = np.percentile(v, [2.5, 97.5])
    return float(lo), float(hi)


def correlate(x, y, *, bootstrap: int = 0, seed: int = 0) -> Correlation:
    """Pearson's r and Spearman's ρ of the finite pairs of (x, y).

    With ``bootstrap`` > 0, percentile 95% intervals from that many resamples
    of the pairs (a fixed seed: the same data give the same interval).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    xf, yf = x[ok], y[ok]
    r, rp, rho, rhop = _coefficients(xf, yf)
    r_ci = rho_ci = (float("nan"), float("nan"))
    if bootstrap and xf.size >= 3:
        rng = np.random.default_rng(seed)
        idx = rng.integers(0, xf.size, size=(bootstrap, xf.size))
        bx, by = xf[idx], yf[idx]
        r_ci = _percentiles(_rowwise_pearson(bx, by))
        rho_ci = _percentiles(
            _rowwise_pearson(_scipy().rankdata(bx, axis=1), _scipy().rankdata(by, axis=1))
        )
    return Correlation(
        n=int(xf.size),
        excluded=int((~ok).sum()),
        pearson=r,
        pearson_p=rp,
        spearman=rho,
        spearman_p=rhop,
        pearson_ci=r_ci,
        spearman_ci=rho_ci,
    )


def block_length(n: int) -> int:
    """The moving-block bootstrap's block length for a series of `n`: n^(1/3), at least 2 (Künsch 1989's
    rate; for the 53 generations of a run, 4)."""
    return max(2, int(round(n ** (1 / 3))))


def block_bootstrap_ci(x, y, statistic, *, resamples: int = 1000, seed: int = 0,
                       level: float = 0.95) -> tuple[float, float]:
    """A percentile interval of ``statistic(x, y)`` for two aligned, autocorrelated series (one point a
    generation, say), by the moving-block bootstrap: the series are resampled in blocks of consecutive
    points (`block_length`), which keeps the dependence within a block that an i.i.d. bootstrap of the
    points would destroy. scipy.stats.bootstrap resamples points independently, so it does not apply;
    the resampling itself is these few lines. A fixed seed: the same data give the same interval."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    b = block_length(n)
    if n < 2 * b:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    starts = rng.integers(0, n - b + 1, size=(resamples, -(-n // b)))
    idx = (starts[:, :, None] + np.arange(b)).reshape(resamples, -1)[:, :n]
    values = np.array([statistic(x[i], y[i]) for i in idx])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return float("nan"), float("nan")
    lo, hi = np.percentile(values, [50 * (1 - level), 50 * (1 + level)])
    return float(lo), float(hi)


# --- per-run statistics and the tests across runs (docs/study.md, Pre-registration) ---------------------


def pearson(x, y) -> float:
    """Pearson's r of the finite pairs (NaN for fewer than 3, or a constant series)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return float("nan")
    xc, yc = x[ok] - x[ok].mean(), y[ok] - y[ok].mean()
    den = float(np.sqrt((xc * xc).sum() * (yc * yc).sum()))
    return float((xc * yc).sum() / den) if den > 0 else float("nan")


def spearman(x, y) -> float:
    """Spearman's ρ of the finite pairs (NaN for fewer than 3, or a constant series)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return float("nan")
    return pearson(_scipy().rankdata(x[ok]), _scipy().rankdata(y[ok]))


def kendall(x, y) -> float:
    """Kendall's τ-b of the finite pairs (NaN for fewer than 3, or a constant series)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return float("nan")
    return float(_scipy().kendalltau(x[ok], y[ok]).statistic)


def partial_spearman(x, y, given) -> float:
    """Spearman's partial correlation of x and y given `given`: Pearson's r of the residuals of the ranks
    of x and of y, each regressed on the ranks of `given` (finite triples only)."""
    x, y, g = (np.asarray(v, float) for v in (x, y, given))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(g)
    if ok.sum() < 4:
        return float("nan")
    rx, ry, rg = (_scipy().rankdata(v[ok]) for v in (x, y, g))
    A = np.column_stack([np.ones(rg.size), rg])

    def resid(v):
        return v - A @ np.linalg.lstsq(A, v, rcond=None)[0]

    return pearson(resid(rx), resid(ry))


def rowwise_kendall_b(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Kendall's τ-b of every row pair (ties corrected as scipy's kendalltau; NaN where a row is constant)."""
    x, y = np.atleast_2d(np.asarray(x, float)), np.atleast_2d(np.asarray(y, float))
    n = x.shape[1]
    i, j = np.triu_indices(n, 1)
    s = np.zeros(x.shape[0])
    tx = np.zeros(x.shape[0])
    ty = np.zeros(x.shape[0])
    for lo in range(0, i.size, 2048):
        sx = np.sign(x[:, j[lo:lo + 2048]] - x[:, i[lo:lo + 2048]])
        sy = np.sign(y[:, j[lo:lo + 2048]] - y[:, i[lo:lo + 2048]])
        s += (sx * sy).sum(axis=1)
        tx += (sx != 0).sum(axis=1)
        ty += (sy != 0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where((tx > 0) & (ty > 0), s / np.sqrt(tx * ty), np.nan)


def rowwise_kendall(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Kendall's τ-a of each row of `y` against the common, strictly increasing `t` (a trend over
    generations): Σ sign(y_j − y_i) over i < j, over n(n−1)/2. Vectorised over the rows for calibration."""
    y = np.atleast_2d(np.asarray(y, float))
    n = y.shape[1]
    i, j = np.triu_indices(n, 1)
    s = np.zeros(y.shape[0])
    for lo in range(0, i.size, 4096):  # bounded memory
        s += np.sign(y[:, j[lo:lo + 4096]] - y[:, i[lo:lo + 4096]]).sum(axis=1)
    return s / (n * (n - 1) / 2)


def lag1(x) -> float:
    """The lag-1 autocorrelation of a series (its finite points; NaN for fewer than 3 or a constant one)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size < 3 or np.ptp(x) == 0:
        return float("nan")
    c = x - x.mean()
    return float((c[1:] * c[:-1]).sum() / (c * c).sum())


def fisher_z(rs) -> dict:
    """Per-run correlations combined across independent runs: tanh of the mean Fisher z, with a t interval
    over the runs (valid whatever the dependence within a run, which per-run p-values are not)."""
    r = np.asarray([x for x in rs if np.isfinite(x)], float)
    r = np.clip(r, -0.999999, 0.999999)
    if r.size < 2:
        return {"runs": int(r.size), "r": float(r[0]) if r.size else float("nan"),
                "ci_low": float("nan"), "ci_high": float("nan")}
    z = np.arctanh(r)
    half = _scipy().t.ppf(0.975, z.size - 1) * z.std(ddof=1) / np.sqrt(z.size)
    return {"runs": int(r.size), "r": float(np.tanh(z.mean())), "ci_low": float(np.tanh(z.mean() - half)),
            "ci_high": float(np.tanh(z.mean() + half))}


def mann_whitney(a, b, alternative: str = "greater") -> float:
    """Mann-Whitney U's p of the runs' statistics `a` against `b` (scipy; finite values only; NaN with
    fewer than 2 on either side)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if a.size < 2 or b.size < 2:
        return float("nan")
    return float(_scipy().mannwhitneyu(a, b, alternative=alternative).pvalue)


def brunner_munzel(a, b, alternative: str = "greater") -> float:
    """Brunner-Munzel's p that P(a > b) differs from ½ in the stated direction (scipy; finite values; NaN with
    fewer than 2 on either side): the two-group test across runs that does not assume equal spread. With
    no overlap at all its variance estimate is 0: p is then the exact permutation p of complete
    separation."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if a.size < 2 or b.size < 2:
        return float("nan")
    import warnings

    with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p = float(_scipy().brunnermunzel(a, b, alternative=alternative).pvalue)
    if not np.isfinite(p):
        from math import comb

        sep = 1 / comb(a.size + b.size, a.size)
        lo, hi = a.min() > b.max(), a.max() < b.min()
        if alternative == "greater":
            p = sep if lo else 1.0
        elif alternative == "less":
            p = sep if hi else 1.0
        else:
            p = 2 * sep if (lo or hi) else 1.0
    return p


def sign_test(values, centre: float = 0.0, alternative: str = "greater") -> float:
    """The sign test's p that the runs' statistic exceeds `centre` (ties with it dropped; exact binomial,
    scipy). NaN with no untied value."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v) & (v != centre)]
    if v.size == 0:
        return float("nan")
    return float(_scipy().binomtest(int((v > centre).sum()), int(v.size), 0.5, alternative=alternative).pvalue)


def wilcoxon(values, alternative: str = "greater") -> float:
    """Wilcoxon's signed-rank p that the runs' statistic is centred above 0 (scipy; finite values; NaN
    with fewer than 3)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size < 3 or not np.any(v != 0):
        return float("nan")
    return float(_scipy().wilcoxon(v, alternative=alternative).pvalue)


def holm(ps) -> np.ndarray:
    """Holm-adjusted p-values (statsmodels); NaN entries stay NaN and are not counted in the family."""
    from statsmodels.stats.multitest import multipletests

    ps = np.asarray(ps, float)
    out = np.full(ps.size, np.nan)
    ok = np.isfinite(ps)
    if ok.any():
        out[ok] = multipletests(ps[ok], method="holm")[1]
    return out


def distinct_rows(X) -> np.ndarray:
    """Indices of the first occurrence of each distinct row of `X` (bitwise-identical rows count once), in
    order of first occurrence."""
    X = np.ascontiguousarray(np.asarray(X, float))
    if X.shape[0] == 0:
        return np.zeros(0, int)
    _, first = np.unique(X.view(np.dtype((np.void, X.dtype.itemsize * X.shape[1]))).ravel(),
                         return_index=True)
    return np.sort(first)


def matched_auc(p, d, pool_p, pool_d, *, k: int = 20, band: float = 2.5, lineage=None,
                index: LineageIndex | None = None) -> tuple[float, int]:
    """The per-run effect of beats_chance: for each (distinct) evolved brachiator of periodicity `p` and
    distance `d`, the fraction of its `k` distance-nearest random brachiators (`pool_*`) it exceeds in P
    (ties count ½), averaged over the evolved ones that have their `k` matches within ±`band` metres.
    Returns (AUC, evolved brachiators matched); AUC is NaN with none. Under the null (P independent of
    evolution given D) its expectation is ½. With `lineage` (each pool state's lineage), the `k` matches
    come from `k` distinct lineages, each its lineage's nearest state; `index` is `lineage_index` of the
    same pool, computed once for many calls."""
    p, d = np.asarray(p, float), np.asarray(d, float)
    if index is not None or lineage is not None:
        index = index if index is not None else lineage_index(pool_p, pool_d, lineage)
        return _matched_auc_lineages(p, d, index, k=k, band=band)
    pool_p, pool_d = np.asarray(pool_p, float), np.asarray(pool_d, float)
    if pool_d.size < k or p.size == 0:
        return float("nan"), 0
    order = np.argsort(pool_d, kind="stable")
    sd, sp = pool_d[order], pool_p[order]
    ok = np.isfinite(p) & np.isfinite(d)
    p, d = p[ok], d[ok]
    j = np.searchsorted(sd, d)
    cand = np.clip(j[:, None] + np.arange(-k, k)[None, :], 0, sd.size - 1)  # the k nearest lie among these
    gap = np.abs(sd[cand] - d[:, None])
    gap = np.where(np.diff(cand, axis=1, prepend=-1) == 0, np.inf, gap)  # clipped repeats count once
    near = np.take_along_axis(cand, np.argsort(gap, axis=1, kind="stable")[:, :k], axis=1)
    far = np.abs(sd[near] - d[:, None]).max(axis=1)
    use = far <= band
    if not use.any():
        return float("nan"), 0
    q = sp[near[use]]
    pi = p[use][:, None]
    auc = np.mean(pi > q, axis=1) + 0.5 * np.mean(pi == q, axis=1)
    return float(auc.mean()), int(use.sum())


@dataclass(frozen=True)
class LineageIndex:
    """A pool's distinct (distance, P, lineage) states (a chain's repeats once), in order of distance."""

    distance: np.ndarray
    periodicity: np.ndarray
    lineage: np.ndarray


def lineage_index(pool_p, pool_d, lineage) -> LineageIndex:
    keys = np.unique(np.column_stack([np.asarray(pool_d, float), np.asarray(pool_p, float),
                                      np.asarray(lineage, float)]), axis=0)
    keys = keys[np.argsort(keys[:, 0], kind="stable")]
    return LineageIndex(keys[:, 0], keys[:, 1], keys[:, 2])


#: States on each side of an evolved brachiator looked at first for its k lineages; the whole band when they
#: do not settle it.
_WINDOW = 512


def _matched_auc_lineages(p, d, index: LineageIndex, *, k: int, band: float) -> tuple[float, int]:
    sd, sp, sl = index.distance, index.periodicity, index.lineage
    ok = np.isfinite(p) & np.isfinite(d)
    lo, hi = np.searchsorted(sd, d - band), np.searchsorted(sd, d + band, side="right")
    at = np.searchsorted(sd, d)
    aucs = []
    for i in np.flatnonzero(ok):
        q = _lineage_matches(sd, sp, sl, d[i], int(lo[i]), int(hi[i]), int(at[i]), k)
        if q is not None:
            aucs.append(np.mean(p[i] > q) + 0.5 * np.mean(p[i] == q))
    return (float(np.mean(aucs)) if aucs else float("nan")), len(aucs)


def _lineage_matches(sd, sp, sl, x: float, lo: int, hi: int, at: int, k: int) -> np.ndarray | None:
    """The P of the k distinct lineages nearest `x` within the band [lo, hi) (each its nearest state; ties
    in distance broken by position), or None when the band holds fewer. A window of states around `x`
    decides when every state outside it lies strictly farther than its k-th lineage; else the band."""
    a, b = max(lo, at - _WINDOW), min(hi, at + _WINDOW)
    if (a, b) != (lo, hi):
        pick = _nearest_lineages(sd, sl, x, a, b, k)
        outside = min(x - sd[a - 1] if a > lo else np.inf, sd[b] - x if b < hi else np.inf)
        if pick is not None and abs(sd[pick[-1]] - x) < outside:
            return sp[pick]
    pick = _nearest_lineages(sd, sl, x, lo, hi, k)
    return None if pick is None else sp[pick]


def _nearest_lineages(sd, sl, x: float, a: int, b: int, k: int) -> np.ndarray | None:
    idx = np.arange(a, b)
    idx = idx[np.argsort(np.abs(sd[idx] - x), kind="stable")]
    _, first = np.unique(sl[idx], return_index=True)  # each lineage's nearest state
    return idx[np.sort(first)[:k]] if first.size >= k else None


# --- null series of the same shape and dependence (calibration) -----------------------------------------


def ar1_fit(x) -> tuple[float, float, float]:
    """(mean, φ, innovation sd) of an AR(1) fitted to a series by its lag-1 autocorrelation (φ clipped to
    [0, 0.999]: the fits are used to draw stationary surrogates)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    phi = lag1(x)
    phi = 0.0 if not np.isfinite(phi) else float(np.clip(phi, 0.0, 0.999))
    sd = float(x.std()) if x.size else 0.0
    return float(x.mean()) if x.size else 0.0, phi, sd * np.sqrt(1 - phi * phi)


def ar1_series(rng: np.random.Generator, n: int, length: int, phi, sd=1.0, mean=0.0) -> np.ndarray:
    """`n` stationary AR(1) series of `length` (φ and sd per series or common)."""
    phi = np.broadcast_to(np.asarray(phi, float), (n,))
    sd = np.broadcast_to(np.asarray(sd, float), (n,))
    e = rng.standard_normal((n, length)) * sd[:, None]
    x = np.empty((n, length))
    x[:, 0] = e[:, 0] / np.sqrt(np.maximum(1 - phi * phi, 1e-6))
    for t in range(1, length):
        x[:, t] = phi * x[:, t - 1] + e[:, t]
    return x + np.broadcast_to(np.asarray(mean, float), (n,))[:, None]


def random_walks(rng: np.random.Generator, n: int, length: int) -> np.ndarray:
    """`n` driftless Gaussian random walks of `length`."""
    return np.cumsum(rng.standard_normal((n, length)), axis=1)


def phase_surrogates(rng: np.random.Generator, x, n: int) -> np.ndarray:
    """`n` phase-randomised surrogates of the series `x`: its Fourier amplitudes (so its autocorrelation)
    kept, the phases drawn uniformly (Theiler et al. 1992)."""
    x = np.asarray(x, float)
    f = np.fft.rfft(x - x.mean())
    ph = rng.uniform(0, 2 * np.pi, size=(n, f.size))
    ph[:, 0] = 0
    if x.size % 2 == 0:
        ph[:, -1] = 0
    return np.fft.irfft(np.abs(f) * np.exp(1j * ph), n=x.size) + x.mean()


def rowwise_pearson(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Pearson's r of every row pair (NaN where a row is constant)."""
    return _rowwise_pearson(np.asarray(x, float), np.asarray(y, float))


def surrogate_p(x, y, *, resamples: int = 999, seed: int = 0) -> float:
    """A within-run test of r(x, y) > 0 for two autocorrelated series: the fraction of pairs of independent
    AR(1) surrogates, each fitted to one series, whose r reaches the observed (one-sided, (k + 1)/(B + 1)).
    Secondary only, and only where calibration says it holds its level (`brachiate.analysis.calibration`)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    r = pearson(x[ok], y[ok])
    if not np.isfinite(r):
        return float("nan")
    rng = np.random.default_rng(seed)
    (_, px, _), (_, py, _) = ar1_fit(x[ok]), ar1_fit(y[ok])
    sx = ar1_series(rng, resamples, int(ok.sum()), px)
    sy = ar1_series(rng, resamples, int(ok.sum()), py)
    null = rowwise_pearson(sx, sy)
    return float((np.sum(null >= r) + 1) / (resamples + 1))
