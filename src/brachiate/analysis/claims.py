"""The paper's claims (docs/model.md#what-the-paper-reports), each measured on runs, with a computed verdict.

Every claim has a stated, checkable reading (docs/report.md says why each
threshold):

- **fig3**: about half of 100 random brachiators fail to reach a positive
  distance: the first generation's failure fraction lies in [0.35, 0.65].
- **fig4**: after 53 generations the long-distance brachiators are the only
  periodic ones: of the most periodic quarter of the last generation, at
  least 90% are long-distance (at least half the generation's longest
  distance).
- **fig5**: the population's mean periodicity and mean distance, one point
  a generation, are strongly correlated: Pearson r >= 0.7 with p < 0.01.
- **fig6**: efficiency and periodicity are strongly correlated (last
  generation, finite pairs): Pearson r >= 0.7 with p < 0.01.
- **fig2**: a brachiator travels 167 m in 60 swings at 0.26 m/J; our model's
  ceiling is 164.4 m (docs/model.md, What the paper reports), so: some brachiator of the last generation
  completes 60 swings with D >= 160 m and η >= 0.26 m/J.

Over several runs a claim "holds" if it holds in every run, "partly" if in
some, "no" if in none; the correlations are also pooled over the runs with
bootstrap 95% intervals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .data import RunData
from .stats import correlate

STRONG = 0.7
P_MAX = 0.01
SHOWCASE = (160.0, 0.26)
BOOTSTRAP = 2000


@dataclass(frozen=True)
class Claim:
    key: str
    paper: str
    reading: str
    measured: str
    per_run: tuple[bool, ...]

    @property
    def verdict(self) -> str:
        if all(self.per_run):
            return "holds"
        return "partly" if any(self.per_run) else "no"

    def to_dict(self) -> dict:
        return {
            "key": self.key,
            "paper": self.paper,
            "reading": self.reading,
            "measured": self.measured,
            "holds_per_run": list(self.per_run),
            "verdict": self.verdict,
        }


def _failure_fraction(run: RunData) -> float:
    return float(np.mean(run.generation(0)["distance"] == 0))


def periodic_long_fraction(run: RunData) -> float:
    """Of the most periodic quarter of the last generation, the fraction with at least half the longest D."""
    g = run.generation(-1)
    p = np.where(np.isnan(g["periodicity"]), -np.inf, g["periodicity"])
    d = g["distance"]
    top = np.argsort(-p, kind="stable")[: max(1, len(p) // 4)]
    return float(np.mean(d[top] >= 0.5 * d.max())) if d.max() > 0 else 0.0


def fig5_correlation(run: RunData, *, bootstrap: int = BOOTSTRAP):
    gen = run.generations
    return correlate(gen["mean_distance"], gen["mean_periodicity"], bootstrap=bootstrap)


def fig6_correlation(run: RunData, *, bootstrap: int = BOOTSTRAP):
    g = run.generation(-1)
    return correlate(g["periodicity"], g["efficiency"], bootstrap=bootstrap)


def _showcase(run: RunData) -> tuple[bool, float, float]:
    g = run.generation(-1)
    ok = (g["stop_reason"] == "complete") & (g["distance"] >= SHOWCASE[0]) & (g["efficiency"] >= SHOWCASE[1])
    complete = g["stop_reason"] == "complete"
    best_d = float(g["distance"][complete].max()) if complete.any() else 0.0
    return bool(ok.any()), best_d, float(g["efficiency"][complete].max()) if complete.any() else 0.0


def correlations(runs: list[RunData], *, bootstrap: int = BOOTSTRAP) -> dict:
    """Figs. 5 and 6 per run and pooled over the runs, with bootstrap 95% intervals."""
    out = {"fig5": {}, "fig6": {}}
    for r in runs:
        out["fig5"][r.name] = fig5_correlation(r, bootstrap=bootstrap).to_dict()
        out["fig6"][r.name] = fig6_correlation(r, bootstrap=bootstrap).to_dict()
    if len(runs) > 1:
        x5 = np.concatenate([r.generations["mean_distance"] for r in runs])
        y5 = np.concatenate([r.generations["mean_periodicity"] for r in runs])
        out["fig5"]["pooled"] = correlate(x5, y5, bootstrap=bootstrap).to_dict()
        x6 = np.concatenate([r.generation(-1)["periodicity"] for r in runs])
        y6 = np.concatenate([r.generation(-1)["efficiency"] for r in runs])
        out["fig6"]["pooled"] = correlate(x6, y6, bootstrap=bootstrap).to_dict()
    return out


def claims(runs: list[RunData], corr: dict | None = None) -> list[Claim]:
    """The claims table over `runs` (one or more)."""
    corr = corr or correlations(runs)
    n = len(runs)
    fails = [_failure_fraction(r) for r in runs]
    plong = [periodic_long_fraction(r) for r in runs]
    show = [_showcase(r) for r in runs]

    def correlation_claim(key: str, paper: str, over: str) -> Claim:
        per_run = [corr[key][r.name] for r in runs]
        c = corr[key].get("pooled", per_run[0])
        lo, hi = c["pearson_ci"]
        measured = f"r = {c['pearson']:.2f} [95% {lo:.2f}, {hi:.2f}], ρ = {c['spearman']:.2f}"
        if n > 1:
            measured += "; per run r: " + ", ".join(f"{x['pearson']:.2f}" for x in per_run)
        return Claim(key, paper, f"Pearson r ≥ {STRONG} with p < {P_MAX}, {over}", measured,
                     tuple(_strong(x) for x in per_run))

    return [
        Claim(
            "fig3",
            "About half of 100 random brachiators fail to swing once for a positive distance.",
            "first generation's failure fraction within [0.35, 0.65]",
            f"failure fraction {np.mean(fails):.2f} (runs: {', '.join(f'{f:.2f}' for f in fails)})",
            tuple(0.35 <= f <= 0.65 for f in fails),
        ),
        Claim(
            "fig4",
            "After 53 generations the long-distance brachiators are the only periodic ones.",
            "≥ 90% of the most periodic quarter have at least half the longest distance",
            f"fraction {np.mean(plong):.2f} (runs: {', '.join(f'{p:.2f}' for p in plong)})",
            tuple(p >= 0.9 for p in plong),
        ),
        correlation_claim("fig5", "Mean periodicity and mean distance of the population are strongly correlated.",
                          "one point a generation"),
        correlation_claim("fig6", "Efficiency and periodicity are strongly correlated.",
                          "last generation, finite pairs"),
        Claim(
            "fig2",
            "A brachiator travels 167 m in 60 swings at 0.26 m/J.",
            f"a 60-swing brachiator of the last generation with D ≥ {SHOWCASE[0]:.0f} m and η ≥ {SHOWCASE[1]} m/J "
            "(the model's ceiling is 164.4 m)",
            "longest 60-swing D per run: " + ", ".join(f"{s[1]:.1f} m" for s in show)
            + "; best 60-swing η: " + ", ".join(f"{s[2]:.3f}" for s in show),
            tuple(s[0] for s in show),
        ),
    ]


def _strong(c: dict) -> bool:
    return bool(np.isfinite(c["pearson"]) and c["pearson"] >= STRONG and c["pearson_p"] < P_MAX)
