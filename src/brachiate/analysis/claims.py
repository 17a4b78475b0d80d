"""The paper's claims (docs/model.md#what-the-paper-reports): one declaration each, read by one run's report
(`claims`, `correlations`) and by the study over seeds (`brachiate.analysis.study`).

A declaration (`Declaration`, in `REGISTRY`) says what the paper states, how one run is read (a per-run
statistic and a descriptive rule: "holds" in that run), and which tests across runs decide it, with their
role (primary, secondary) as docs/study.md's pre-registration fixes them. `declare` adds one; nothing else
lists the claims.

The run is the unit of inference. Within one run nothing here gives a p-value: the generation means of
fig. 5 are two autocorrelated series (a naive p-value on them is far below its level on independent random
walks; brachiate.analysis.calibration measures it), and the members of a generation share parents. A run's
report states each statistic and its descriptive rule; over several runs it adds what is valid across
independent runs: the correlations' mean Fisher z with a t interval over the runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import stats as sps

from ..genome import GENE_NAMES
from ..orbit_periodicity import FIXED_POINT, variants
from ..periodicity import VARIANTS
from . import calibration as cal
from . import stats
from .data import RunData

STRONG = 0.7
SHOWCASE = (160.0, 0.26)
#: beats_chance: random matches per evolved brachiator, and how far (m) the farthest may lie.
MATCHES, BAND = 20, 2.5
#: Fewest distinct brachiators for beats_chance and fig6 in a run (fewer: the run is untestable).
MIN_BEATS, MIN_FIG6 = 3, 5


@dataclass(frozen=True)
class Reading:
    """One claim on one run: its statistic, whether the descriptive rule holds, and whether the run can be
    tested at all (an untestable run is reported, never counted as a failure)."""

    value: float
    holds: bool
    testable: bool = True
    note: str = ""


@dataclass
class Context:
    """One run as the claims read it: the run, the random pool of beats_chance (or None), the periodicity
    measure (a `brachiate.orbit_periodicity.MEASURES` name), and what is computed once per run."""

    run: RunData
    pool: dict | None = None
    measure: str = "paper"
    cache: dict = field(default_factory=dict)

    def periodicity(self, rows: np.ndarray) -> np.ndarray:
        """The periodicity (of `measure`) of the individuals at `rows` (indices into individuals)."""
        if self.measure == "paper":
            return self.run.individuals["periodicity"][rows]
        return self.variant(self.measure, rows)

    def variant(self, name: str, rows: np.ndarray) -> np.ndarray:
        """The periodicity by measure `name` of the individuals at `rows`, computing each distinct genome not
        yet computed once, batched (`brachiate.orbit_periodicity.variants`: the variants of it all kept, and
        its fixed point found only where `name` asks for it)."""
        ind = self.run.individuals
        rows = np.asarray(rows, int)
        X = np.ascontiguousarray(np.column_stack([ind[g][rows] for g in GENE_NAMES]))
        keys = [x.tobytes() for x in X]
        known = self.cache.setdefault("variants", {})
        todo = list(dict.fromkeys(k for k in keys if name not in known.get(k, ())))
        if todo:
            where = {k: i for i, k in reversed(list(enumerate(keys)))}
            names = VARIANTS + ((FIXED_POINT,) if name == FIXED_POINT else ())
            v = variants(X[[where[k] for k in todo]], body=self.run.config.body, settings=self.run.config.simulation,
                         bounds=self.run.config.genome, names=names)
            for j, k in enumerate(todo):
                known.setdefault(k, {}).update({n: float(v[n][j]) for n in names})
        return np.array([known[k][name] for k in keys], float)

    def generation_rows(self, g: int) -> np.ndarray:
        gen = self.run.individuals["generation"]
        return np.flatnonzero(gen == (self.run.last_generation if g == -1 else g))

    def distinct_complete(self) -> np.ndarray:
        """Rows of the last generation's distinct 60-swing brachiators (complete: every swing of max_swings)."""
        if "distinct_complete" not in self.cache:
            ind = self.run.individuals
            rows = self.generation_rows(-1)
            rows = rows[ind["stop_reason"][rows] == "complete"]
            X = np.column_stack([ind[g][rows] for g in GENE_NAMES])
            self.cache["distinct_complete"] = rows[stats.distinct_rows(X)]
        return self.cache["distinct_complete"]

    def means(self, movers: bool) -> tuple[np.ndarray, np.ndarray]:
        """Each generation's mean distance and mean periodicity (finite P; movers only: D > 0)."""
        key = ("means", movers)
        if key not in self.cache:
            ind = self.run.individuals
            d, g = ind["distance"], ind["generation"]
            p = self.periodicity(np.arange(d.size))
            md, mp = [], []
            for k in range(self.run.last_generation + 1):
                ok = (g == k) & np.isfinite(p) & ((d > 0) if movers else True)
                md.append(d[ok].mean() if ok.any() else np.nan)
                mp.append(p[ok].mean() if ok.any() else np.nan)
            self.cache[key] = (np.asarray(md), np.asarray(mp))
        return self.cache[key]


@dataclass(frozen=True)
class TestSpec:
    """A test across runs of a claim's per-run statistic: a key of brachiate.analysis.calibration, its role,
    and its reference: "neutral" (against the neutral control's runs) or None (one sample)."""

    key: str
    role: str
    reference: str | None = None


@dataclass(frozen=True)
class Declaration:
    key: str
    paper: str  # what the paper states
    reading: str  # how one run is read: the statistic and its descriptive rule
    measure: Callable[[Context], Reading]
    tests: tuple[TestSpec, ...] = ()  # none: a descriptive claim (hold rates only)
    correlation: bool = False  # the statistic is a correlation (combined across runs by Fisher z)
    needs_pool: bool = False
    lineage_matches: bool = False  # a pool claim whose matches come from distinct lineages

    @property
    def role(self) -> str:
        roles = {t.role for t in self.tests}
        for role in ("primary", "confirmatory", "secondary"):
            if role in roles:
                return role
        return "descriptive"


REGISTRY: dict[str, Declaration] = {}


def declare(d: Declaration) -> Declaration:
    """Add a claim to the registry (a key already declared is an error)."""
    if d.key in REGISTRY:
        raise ValueError(f"claim {d.key!r} is declared twice")
    REGISTRY[d.key] = d
    return d


# --- the per-run measures -------------------------------------------------------------------------------


def periodic_long_fraction(run: RunData) -> float:
    """Of the most periodic quarter of the last generation, the fraction with at least half the longest D."""
    g = run.generation(-1)
    p = np.where(np.isnan(g["periodicity"]), -np.inf, g["periodicity"])
    d = g["distance"]
    top = np.argsort(-p, kind="stable")[: max(1, len(p) // 4)]
    return float(np.mean(d[top] >= 0.5 * d.max())) if d.max() > 0 else 0.0


def _correlation(value: float, threshold: float = STRONG) -> Reading:
    if not np.isfinite(value):
        return Reading(float("nan"), False, False, "undefined (a constant series or too few points)")
    return Reading(value, value >= threshold)


def _fig3(c: Context) -> Reading:
    fail = float(np.mean(c.run.generation(0)["distance"] == 0))
    return Reading(fail, 0.35 <= fail <= 0.65)


def _fig4(c: Context) -> Reading:
    f = periodic_long_fraction(c.run) if c.measure == "paper" else _fig4_variant(c)
    return Reading(f, f >= 0.9)


def _fig4_variant(c: Context) -> float:
    rows = c.generation_rows(-1)
    p = c.periodicity(rows)
    p = np.where(np.isnan(p), -np.inf, p)
    d = c.run.individuals["distance"][rows]
    top = np.argsort(-p, kind="stable")[: max(1, len(p) // 4)]
    return float(np.mean(d[top] >= 0.5 * d.max())) if d.max() > 0 else 0.0


def _fig5(movers: bool):
    def measure(c: Context) -> Reading:
        if movers:
            md, mp = c.means(True)
        elif c.measure == "paper":
            md, mp = c.run.generations["mean_distance"], c.run.generations["mean_periodicity"]
        else:
            md, mp = c.means(False)
        return _correlation(stats.pearson(md, mp))
    return measure


def _trend(movers: bool):
    def measure(c: Context) -> Reading:
        if movers or c.measure != "paper":
            _, mp = c.means(movers)
        else:
            mp = c.run.generations["mean_periodicity"]
        tau = stats.kendall(np.arange(len(mp), dtype=float), mp)
        return _correlation(tau, threshold=np.nextafter(0, 1))
    return measure


def _fig6_primary(c: Context, name: str | None = None) -> Reading:
    rows = c.distinct_complete()
    p = c.periodicity(rows) if name is None else c.variant(name, rows)
    eta = c.run.individuals["efficiency"][rows]
    ok = np.isfinite(p) & np.isfinite(eta)
    if ok.sum() < MIN_FIG6:
        return Reading(float("nan"), False, False, f"{int(ok.sum())} distinct 60-swing brachiators with finite η "
                                                     f"(fewer than {MIN_FIG6})")
    return _correlation(stats.spearman(p[ok], eta[ok]))


def _fig6_generation(kind: str):
    def measure(c: Context) -> Reading:
        rows = c.generation_rows(-1)
        p, eta = c.periodicity(rows), c.run.individuals["efficiency"][rows]
        return _correlation(stats.pearson(p, eta) if kind == "pearson" else stats.spearman(p, eta))
    return measure


def _fig6_partial(c: Context) -> Reading:
    rows = c.distinct_complete()
    ind = c.run.individuals
    p, eta, d = c.periodicity(rows), ind["efficiency"][rows], ind["distance"][rows]
    ok = np.isfinite(p) & np.isfinite(eta) & np.isfinite(d)
    if ok.sum() < MIN_FIG6:
        return Reading(float("nan"), False, False, f"fewer than {MIN_FIG6} distinct 60-swing brachiators")
    return _correlation(stats.partial_spearman(p[ok], eta[ok], d[ok]))


def _fig2(c: Context) -> Reading:
    last = c.run.generation(-1)
    complete = last["stop_reason"] == "complete"
    ok = complete & (last["distance"] >= SHOWCASE[0]) & (last["efficiency"] >= SHOWCASE[1])
    best = float(last["distance"][complete].max()) if complete.any() else 0.0
    return Reading(best, bool(ok.any()))


def _improves(c: Context) -> Reading:
    g0, last = c.run.generation(0), c.run.generation(-1)
    complete, first_complete = last["stop_reason"] == "complete", g0["stop_reason"] == "complete"
    best = float(last["distance"][complete].max()) if complete.any() else 0.0
    first = float(g0["distance"][first_complete].max()) if first_complete.any() else 0.0
    return Reading(best - first, best >= 1.1 * first and best > 0)


def _not_collapsed(c: Context) -> Reading:
    d = c.run.generation(-1)["distance"]
    reach = int((d >= 0.5 * d.max()).sum()) if d.size and d.max() > 0 else 0
    return Reading(float(reach), reach >= 3)


def beats_chance_reading(p, d, pool: dict | None, *, k: int = MATCHES, band: float = BAND,
                         minimum: int = MIN_BEATS, by_lineage: bool = False,
                         index: stats.LineageIndex | None = None) -> Reading:
    """beats_chance on one run's distinct 60-swing brachiators (periodicity `p`, distance `d`) against the
    random pool: the matched AUC (`brachiate.analysis.stats.matched_auc`), untestable with fewer than
    `minimum` matched. With `by_lineage`, each of the `k` matches is the nearest state of a lineage of its
    own (the pool's `lineage`: the plain draw a subset-simulation state descends from; docs/study.md,
    amendment 2); `index`, `stats.lineage_index` of this pool, saves computing it again for each run."""
    if pool is None:
        return Reading(float("nan"), False, False, "needs the random pool (brachiate study)")
    lineage = None
    if by_lineage:
        if "lineage" not in pool:
            return Reading(float("nan"), False, False, "needs the random pool's lineages (brachiate study)")
        lineage = pool["lineage"]
    auc, matched = stats.matched_auc(p, d, pool["periodicity"], pool["distance"], k=k, band=band, lineage=lineage,
                                     index=index if by_lineage else None)
    if matched < minimum:
        whom = f"{k} random ones of distinct lineages" if by_lineage else f"{k} random ones"
        return Reading(float("nan"), False, False, f"{matched} distinct 60-swing brachiators matched within "
                                                   f"±{band} m of {whom} (fewer than {minimum})")
    return Reading(auc, auc > 0.5, True, f"{matched} of {len(p)} distinct matched")


def _beats_chance(by_lineage: bool):
    def measure(c: Context) -> Reading:
        rows = c.distinct_complete()
        pool = c.pool
        if pool is not None and c.measure != "paper":
            pool = {**pool, "periodicity": pool.get(c.measure, pool["periodicity"])}
        return beats_chance_reading(c.periodicity(rows), c.run.individuals["distance"][rows], pool,
                                    by_lineage=by_lineage)
    return measure


# --- the declarations ------------------------------------------------------------------------------------

_VS_NEUTRAL = (TestSpec(cal.BM_NEUTRAL, "primary", "neutral"), TestSpec(cal.MW_NEUTRAL, "secondary", "neutral"))
_VS_NEUTRAL_SECONDARY = (TestSpec(cal.BM_NEUTRAL, "secondary", "neutral"),)

declare(Declaration(
    "fig3", "About half of 100 random brachiators fail to swing once for a positive distance.",
    "first generation's failure fraction within [0.35, 0.65]", _fig3))
declare(Declaration(
    "fig4", "After 53 generations the long-distance brachiators are the only periodic ones.",
    "≥ 90% of the last generation's most periodic quarter reach half its longest distance", _fig4))
declare(Declaration(
    "fig5", "Mean periodicity and mean distance of the population are strongly correlated.",
    "Pearson r of the generation means of P and D (one point a generation); holds: r ≥ 0.7",
    _fig5(False), _VS_NEUTRAL, correlation=True))
declare(Declaration(
    "fig5_movers", "(fig. 5 without the failures, D = 0, that tie the means together)",
    "fig5 over movers (D > 0) only; holds: r ≥ 0.7", _fig5(True), _VS_NEUTRAL_SECONDARY, correlation=True))
declare(Declaration(
    "trend", "Periodicity emerges over the generations.",
    "Kendall τ of the generation mean of P against the generation; holds: τ > 0", _trend(False),
    # the sign test of τ > 0 decides (docs/study.md, the amendment: the neutral control's P falls, so
    # "arm > neutral" passes for arms whose P does not rise); against neutral is a secondary reading
    (TestSpec(cal.SIGN_TAU, "primary"),) + _VS_NEUTRAL_SECONDARY + (TestSpec(cal.MW_NEUTRAL, "secondary", "neutral"),),
    correlation=True))
declare(Declaration(
    "trend_movers", "(the trend over movers, D > 0)", "trend over movers only; holds: τ > 0", _trend(True),
    _VS_NEUTRAL_SECONDARY + (TestSpec(cal.SIGN_TAU, "secondary"),), correlation=True))
declare(Declaration(
    "fig6", "Efficiency and periodicity are strongly correlated.",
    f"Spearman ρ(P, η) among the last generation's distinct 60-swing brachiators (finite η; untestable with "
    f"fewer than {MIN_FIG6}); holds: ρ ≥ 0.7", _fig6_primary,
    (TestSpec(cal.WILCOXON_Z, "primary"),), correlation=True))
declare(Declaration(
    "fig6_generation", "(fig. 6 read over the whole last generation, as the earlier study did)",
    "Pearson r(P, η) over the last generation, finite pairs; holds: r ≥ 0.7", _fig6_generation("pearson"),
    (TestSpec(cal.WILCOXON_Z, "secondary"),), correlation=True))
declare(Declaration(
    "fig6_generation_spearman", "(fig. 6, the whole last generation, by ranks)",
    "Spearman ρ(P, η) over the last generation, finite pairs; holds: ρ ≥ 0.7", _fig6_generation("spearman"),
    (TestSpec(cal.WILCOXON_Z, "secondary"),), correlation=True))
declare(Declaration(
    "fig6_partial", "(fig. 6 with distance held fixed)",
    "partial Spearman ρ(P, η | D) among the last generation's distinct 60-swing brachiators; holds: ≥ 0.7",
    _fig6_partial, (TestSpec(cal.WILCOXON_Z, "secondary"),), correlation=True))
for _name in VARIANTS:
    if _name != "paper":
        declare(Declaration(
            f"fig6_{_name}", f"(fig. 6 with the {_name} periodicity)",
            f"fig6's primary reading with the {_name} periodicity; holds: ρ ≥ 0.7",
            lambda c, _n=_name: _fig6_primary(c, _n), (TestSpec(cal.WILCOXON_Z, "secondary"),), correlation=True))
declare(Declaration(
    "fig2", "A brachiator travels 167 m in 60 swings at 0.26 m/J.",
    f"a 60-swing brachiator of the last generation with D ≥ {SHOWCASE[0]:.0f} m and η ≥ {SHOWCASE[1]} m/J "
    "(the model's ceiling is 164.4 m)", _fig2))
declare(Declaration(
    "improves", "(evolution finds long-range brachiators)",
    "the last generation's longest 60-swing D ≥ 1.1 × the first generation's", _improves))
declare(Declaration(
    "not_collapsed", "(the stable-brachiator rule exists to prevent collapse)",
    "≥ 3 brachiators of the last generation reach half its longest distance", _not_collapsed))
declare(Declaration(
    "beats_chance", "Periodicity comes from evolution, not from reaching 60 swings.",
    f"AUC of the last generation's distinct 60-swing brachiators against their {MATCHES} distance-nearest "
    f"random 60-swing brachiators (within ±{BAND} m; untestable with fewer than {MIN_BEATS} matched); "
    "holds: AUC > 0.5", _beats_chance(False), (TestSpec(cal.SIGN_AUC, "primary"),), needs_pool=True))
declare(Declaration(
    "beats_chance_lineage", "(beats_chance with each random match from a lineage of its own: amendment 2)",
    f"beats_chance's AUC, each of the {MATCHES} matches the distance-nearest state of a distinct lineage of the "
    f"random pool (within ±{BAND} m; untestable with fewer than {MIN_BEATS} matched); holds: AUC > 0.5",
    _beats_chance(True), (TestSpec(cal.SIGN_AUC, "confirmatory"),), needs_pool=True, lineage_matches=True))


def measure_run(run: RunData, *, pool: dict | None = None, measure: str = "paper",
                registry: dict[str, Declaration] | None = None) -> dict[str, Reading]:
    """Every declared claim on one run."""
    c = Context(run, pool, measure)
    return {k: d.measure(c) for k, d in (REGISTRY if registry is None else registry).items()}


# --- one run's report (or a few runs') -------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    key: str
    paper: str
    reading: str
    measured: str
    per_run: tuple[bool, ...]
    testable: tuple[bool, ...] = ()

    @property
    def verdict(self) -> str:
        """Over the testable runs: "holds" in every one, "partly" in some, "no" in none; "untestable" if no
        run could be read."""
        tested = [h for h, t in zip(self.per_run, self.testable or (True,) * len(self.per_run), strict=True) if t]
        if not tested:
            return "untestable"
        if all(tested):
            return "holds"
        return "partly" if any(tested) else "no"

    def to_dict(self) -> dict:
        return {"key": self.key, "paper": self.paper, "reading": self.reading, "measured": self.measured,
                "holds_per_run": list(self.per_run), "testable_per_run": list(self.testable),
                "verdict": self.verdict}


def _correlation_entry(x, y, reading: str) -> dict:
    """One run's correlation, descriptive: no p-value and no interval (none is valid within a run)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    return {"n": int(ok.sum()), "excluded": int((~ok).sum()), "pearson": stats.pearson(x, y),
            "pearson_p": float("nan"), "pearson_ci": [float("nan"), float("nan")],
            "spearman": stats.spearman(x, y), "spearman_p": float("nan"),
            "spearman_ci": [float("nan"), float("nan")], "lag1": [stats.lag1(x), stats.lag1(y)], "reading": reading}


def _across(entries: list[dict]) -> dict:
    """Per-run correlations combined across independent runs: mean Fisher z with a t interval, and the
    one-sample t test of the mean z = 0 (valid across runs, whatever the dependence within each)."""
    out = {"n": len(entries), "excluded": 0, "reading": "across runs: mean Fisher z, t interval over the runs"}
    for key in ("pearson", "spearman"):
        rs = [e[key] for e in entries if np.isfinite(e[key])]
        f = stats.fisher_z(rs)
        z = np.arctanh(np.clip(rs, -0.999999, 0.999999))
        p = float(sps.ttest_1samp(z, 0).pvalue) if len(z) >= 2 and np.ptp(z) > 0 else float("nan")
        out[key], out[f"{key}_ci"], out[f"{key}_p"] = f["r"], [f["ci_low"], f["ci_high"]], p
    return out


def correlations(runs: list[RunData], **_ignored) -> dict:
    """Figs. 5 and 6 per run (descriptive) and, over two runs or more, combined across the runs."""
    out = {"fig5": {}, "fig6": {}}
    for r in runs:
        gen = r.generations
        out["fig5"][r.name] = _correlation_entry(gen["mean_distance"], gen["mean_periodicity"],
                                                 "generation means of D and P (autocorrelated: no p-value)")
        c = Context(r)
        rows = c.distinct_complete()
        out["fig6"][r.name] = _correlation_entry(r.individuals["periodicity"][rows], r.individuals["efficiency"][rows],
                                                 "P and η of the last generation's distinct 60-swing brachiators")
    if len(runs) > 1:
        for fig in ("fig5", "fig6"):
            out[fig]["across runs"] = _across([out[fig][r.name] for r in runs])
    return out


def _measured(d: Declaration, readings: list[Reading]) -> str:
    vals = ", ".join("untestable" if not x.testable else f"{x.value:.2f}" for x in readings)
    if d.correlation and len(readings) > 1:
        f = stats.fisher_z([x.value for x in readings if x.testable])
        return (f"per run: {vals}; across runs {f['r']:.2f} [95% {f['ci_low']:.2f}, {f['ci_high']:.2f}] "
                "(mean Fisher z, t interval)")
    return ("per run: " if len(readings) > 1 else "") + vals + (
        f" ({readings[0].note})" if len(readings) == 1 and readings[0].note else "")


def claims(runs: list[RunData], corr: dict | None = None, *, pool: dict | None = None) -> list[Claim]:
    """The claims table over `runs` (one or more): every declared claim, read on each run."""
    per = [measure_run(r, pool=pool) for r in runs]
    out = []
    for key, d in REGISTRY.items():
        readings = [p[key] for p in per]
        out.append(Claim(key, d.paper, d.reading, _measured(d, readings), tuple(bool(x.holds) for x in readings),
                         tuple(bool(x.testable) for x in readings)))
    return out
