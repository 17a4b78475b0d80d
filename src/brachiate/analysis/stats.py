"""Correlations with p-values and bootstrap intervals, over the finite pairs only (the rest counted)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats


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
    p = stats.pearsonr(x, y)
    s = stats.spearmanr(x, y)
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
            _rowwise_pearson(stats.rankdata(bx, axis=1), stats.rankdata(by, axis=1))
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
