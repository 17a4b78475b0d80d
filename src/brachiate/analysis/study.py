"""A sweep's study: every declared claim (brachiate.analysis.claims.REGISTRY) on every run, and the tests
across runs that decide them (docs/study.md, Pre-registration).

`write_study(sweep_dir)` reads every finished run of a sweep (its ``sweep.parquet`` names them, with their
grid values), reads each claim on each run, and writes ``SWEEP_DIR/study/``:

- ``claims_by_run.parquet``: run, cell (the grid values but the seed), claim, value, holds, testable;
- ``claims_by_cell.parquet``: cell, claim, runs, testable, holds, rate over the testable runs, and its
  Wilson 95% interval (statsmodels);
- ``runs.parquet``: run, cell, simulations counted and distinct genomes simulated (individuals.parquet);
- ``tests.parquet``: each cell's tests across runs (the claim's declared tests: against the sweep's neutral
  control where it has one, one-sample otherwise), with the test's calibrated false-positive rate beside
  its p-value, Holm-corrected within the primary family and within each secondary one;
- ``calibration.parquet``: every test's false-positive rate at its α on null data of the sweep's shape
  and dependence (brachiate.analysis.calibration): claim, test, role, alpha, null, samples,
  false_positive_rate; a test over TOLERANCE × α is flagged and decides nothing;
- ``effects.parquet``: Fisher's exact test of each factor's pairs of levels on the pooled hold counts
  (descriptive rules, Holm over the table; secondary);
- ``emergence.parquet``: per cell, the correlations combined across seeds by Fisher's z;
- ``study.md`` and ``study.html``: all of it, and the runs that failed or did not finish, by name.

Each run is one independent sample (its seed); nothing here assumes the generations of a run, or the
members of a generation, independent. `compare` runs the pre-registered primary family across sweeps (the
arms and their controls live in different sweeps).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from .. import runs
from ..genome import GENE_NAMES, KNOTS, split
from ..orbit_periodicity import MEASURES, variants
from ..simulation import evaluate
from . import calibration as cal
from . import stats
from .claims import BAND, MATCHES, REGISTRY, Context, Reading, beats_chance_reading
from .data import RunData, load_run

STUDY = "study"
ALPHA = 0.05
#: Random first-generation brachiators drawn for the null model of `beats_chance`, per distinct model.
NULL_SAMPLES = 20_000
#: Null studies drawn per test by the calibration of `brachiate study` (benchmarks and studies run more).
CALIBRATION_SAMPLES = 300
#: The grid key of the selection control and its levels (the neutral one is the null of fig5 and trend).
OBJECTIVE, NEUTRAL, DISTANCE = "selection.objective", "neutral", "distance"


class StudyError(ValueError):
    """A folder that is not a sweep, a sweep with nothing to study, or an unknown setting of the study."""


class _Readings(Mapping):
    """The declared claims, key -> how a run is read: a live view of the registry."""

    def __getitem__(self, key):
        return REGISTRY[key].reading

    def __iter__(self):
        return iter(REGISTRY)

    def __len__(self):
        return len(REGISTRY)


CLAIMS = _Readings()


def check_measure(measure: str) -> None:
    """An unknown periodicity measure is a StudyError naming the allowed ones."""
    if measure not in MEASURES:
        raise StudyError(f"unknown measure {measure!r} (allowed: {', '.join(MEASURES)})")


@dataclass(frozen=True)
class SweepRuns:
    """A sweep's runs: the finished ones by name with their cell, and those that are not."""

    folder: Path
    factors: list[str]  # grid keys, the seed excluded
    finished: dict[str, dict]  # run name -> its grid values (strings)
    failed: dict[str, str]  # run name -> status and error


def read_sweep_runs(folder: str | Path) -> SweepRuns:
    folder = Path(folder)
    table_path = folder / "sweep.parquet"
    if not folder.is_dir():
        raise StudyError(f"{folder}: no such folder")
    if not table_path.is_file():
        raise StudyError(f"{folder}: not a sweep folder (no sweep.parquet; run `brachiate sweep` into it)")
    try:
        rows = runs.read_table(table_path).to_pylist()
    except (OSError, pa.ArrowException) as e:
        raise StudyError(f"{table_path}: unreadable ({runs.one_line(str(e))})") from None
    if not rows or "run" not in rows[0] or "status" not in rows[0]:
        raise StudyError(f"{table_path}: not a sweep table (no run and status columns)")
    grid = [k for k in rows[0] if k.startswith("grid.")]
    factors = [k[5:] for k in grid if k != "grid.seed"]
    finished, failed = {}, {}
    for r in rows:
        if r["status"] == "finished" and (folder / r["run"] / runs.BEST).is_file():
            finished[r["run"]] = {k[5:]: r[k] for k in grid}
        else:
            failed[r["run"]] = f"{r['status']}{': ' + r['error'] if r.get('error') else ''}"
    if not finished:
        raise StudyError(f"{folder}: no finished run to study ({len(failed)} failed or unfinished)")
    return SweepRuns(folder, factors, finished, failed)


def cell_of(values: dict, factors: list[str]) -> str:
    """A cell's name: its grid values but the seed, ``key=value`` joined by commas ("all" with no factor)."""
    return ", ".join(f"{k}={values[k]}" for k in factors) or "all"


# --- the random pool of beats_chance --------------------------------------------------------------------


def genomes_from_uniforms(u: np.ndarray, bounds) -> np.ndarray:
    """The first-population genome that `random_population` makes from its uniform draws `u` (one row a
    genome: the start's coordinates, then each motor's value, slope and KNOTS − 1 turbulences): the map
    that lets the pool be sampled conditionally (subset simulation) without leaving that distribution."""
    u = np.atleast_2d(np.asarray(u, float))
    lo, hi = split(bounds.lower).start, split(bounds.upper).start
    ns = lo.shape[0]
    out = [lo + (hi - lo) * u[:, :ns]]
    t = bounds.torque_max
    for m in range(2):
        w = u[:, ns + m * (KNOTS + 1): ns + (m + 1) * (KNOTS + 1)]
        curves = np.empty((u.shape[0], KNOTS))
        value = -t + 2 * t * w[:, 0]
        slope = -bounds.walk_slope * t + 2 * bounds.walk_slope * t * w[:, 1]
        curves[:, 0] = value
        for k in range(1, KNOTS):
            turb = -bounds.walk_turbulence * t + 2 * bounds.walk_turbulence * t * w[:, 1 + k]
            slope = slope + turb
            value = value + slope
            over = np.abs(value) > t
            value = np.clip(value, -t, t)
            slope = np.where(over, -slope, slope)
            curves[:, k] = value
        out.append(curves)
    return np.hstack(out)


def uniform_width(bounds) -> int:
    """How many uniform draws make one first-population genome."""
    return split(bounds.lower).start.shape[0] + 2 * (KNOTS + 1)


#: The random pool's extension toward long distances by subset simulation: the chains' states a level, the
#: quantile of the states that sets the next level, the simulations it may spend beyond the plain draws (its
#: cost cap), and the most levels.
LEVEL_SAMPLES, LEVEL_QUANTILE, POOL_SIMULATIONS, MAX_LEVELS = 5000, 0.9, 150_000, 40


@dataclass(frozen=True)
class PoolLevel:
    """One level of the pool's subset simulation: what it reached and what it cost."""

    level: int
    threshold: float  # m: the chains' states all lie at or above it
    seeds: int  # chains started (states of the level below at or above the threshold)
    lineages: int  # distinct plain draws the level's states descend from
    steps: int  # proposals a chain
    step: float  # the pCN step, sqrt(1 - ρ²)
    acceptance: float  # share of the proposals kept
    simulations: int  # cumulative, the plain draws included
    longest: float  # m: the level's longest state


def subset_simulation(score, u, *, rng, cover: float, level_samples: int = LEVEL_SAMPLES,
                      quantile: float = LEVEL_QUANTILE, max_levels: int = MAX_LEVELS,
                      max_simulations: int | None = POOL_SIMULATIONS, step: float = 0.6, target: float = 0.3,
                      propose=None, trace: list | None = None) -> dict[str, np.ndarray]:
    """Draws of the uniform distribution on [0, 1]^width conditioned on ever higher levels of `score` (Au &
    Beck 2001), from the plain draws `u` up: `score(u)` gives each row's value (−inf outside the domain of
    interest) and one extra measure. Each level's threshold is the `quantile` of the states below (or, where
    that quantile falls on a stuck chain's repeats and would not rise, the next value above the last
    threshold); the states at or above it (at most `level_samples` of them, drawn at random) seed Markov
    chains in the normal scores z of the draws, with preconditioned Crank–Nicolson proposals
    z' = ρ z + √(1−ρ²) ε, which keep the standard normal distribution (`propose(rng, z, step)` replaces
    them), a proposal kept only if its score stays at or above the threshold, so that each chain keeps the
    distribution conditioned on the level. The step √(1−ρ²) is fixed within a level and set for the next
    one from this one's acceptance (toward `target`). It stops when a threshold passes `cover`, after
    `max_levels`, or when the next level would spend more than `max_simulations` in all (the plain draws
    counted). Returns every state (the plain draws inside the domain, then each level's chain states, a
    chain's repeats included: they are part of its weighting): u, score, extra, level, and lineage (the
    plain draw each descends from); `trace` gets one PoolLevel a level."""
    from scipy.special import ndtr, ndtri

    propose = propose or _pcn
    f, extra = score(u)
    spent = len(u)
    inside = np.isfinite(f)
    out = {"u": [u[inside]], "score": [f[inside]], "extra": [extra[inside]],
           "level": [np.zeros(int(inside.sum()), int)], "lineage": [np.flatnonzero(inside)]}
    z, fz, xz, lineage = ndtri(np.clip(u, 1e-12, 1 - 1e-12)), f, extra, np.arange(len(u))
    level, previous = 0, -math.inf
    while fz.size and level < max_levels:
        threshold = float(np.quantile(fz, quantile, method="higher"))
        if not math.isfinite(threshold):  # most states outside: the level is the domain itself
            threshold = float(fz[np.isfinite(fz)].min()) if np.isfinite(fz).any() else math.inf
        if threshold <= previous:  # the quantile fell on a stuck chain's repeats: the next value above
            above = fz[fz > previous]
            threshold = float(above.min()) if above.size else math.inf
        if not math.isfinite(threshold) or threshold >= cover:
            break
        seeds = np.flatnonzero(fz >= threshold)
        if seeds.size > level_samples:
            seeds = rng.choice(seeds, level_samples, replace=False)
        steps = max(1, -(-level_samples // seeds.size))
        if max_simulations is not None and spent + steps * seeds.size > max_simulations:
            break
        cz, cf, cx, cl = z[seeds], fz[seeds], xz[seeds], lineage[seeds]
        states = []
        accepted = 0
        for _ in range(steps):
            prop = propose(rng, cz, step)
            pf, px = score(ndtr(prop))
            take = pf >= threshold
            accepted += int(take.sum())
            cz, cf, cx = np.where(take[:, None], prop, cz), np.where(take, pf, cf), np.where(take, px, cx)
            states.append((cz, cf, cx))
        spent += steps * seeds.size
        level, previous = level + 1, threshold
        z, fz, xz = (np.concatenate([s[i] for s in states]) for i in range(3))
        lineage = np.tile(cl, steps)
        out["u"].append(ndtr(z)), out["score"].append(fz), out["extra"].append(xz)
        out["level"].append(np.full(fz.size, level)), out["lineage"].append(lineage)
        rate = accepted / (steps * seeds.size)
        if trace is not None:
            trace.append(PoolLevel(level, threshold, int(seeds.size), int(np.unique(cl).size), steps, step, rate,
                                   spent, float(fz.max())))
        step = float(np.clip(step * math.exp(rate - target), 1e-3, 0.9))
    return {k: np.concatenate(v) for k, v in out.items()}


def _pcn(rng, z, step):
    return math.sqrt(1 - step * step) * z + step * rng.standard_normal(z.shape)


def null_pool(config, *, samples: int = NULL_SAMPLES, seed: int = 0, cover: float | None = None,
              level_samples: int | None = None, quantile: float = LEVEL_QUANTILE, max_levels: int = MAX_LEVELS,
              max_simulations: int | None = None, measure: str = "paper",
              trace: list | None = None) -> dict[str, np.ndarray]:
    """Random first-generation brachiators (the run's own first-population distribution) that complete their
    swings: their distance and periodicity (`measure`'s too), the subset-simulation `level` each comes from
    and its `lineage` (the plain draw it descends from). The null model of `beats_chance`: what survivorship
    alone gives, with no evolution.

    With `cover` (m), the pool is extended toward long brachiators, which plain draws almost never reach,
    by `subset_simulation` on the uniform draws that `random_population` maps to a genome
    (`genomes_from_uniforms`), the score a draw's distance if it completes its swings, until a level passes
    `cover`, after `max_levels`, or at `max_simulations` (plain draws counted; the cost cap). A smaller
    pool scales both down: by default `level_samples` is a quarter of `samples` (at most LEVEL_SAMPLES) and
    `max_simulations` eight times `samples` (at most POOL_SIMULATIONS). Every state
    at distance D is distributed as the first population restricted to distance D, so an evolved
    brachiator is matched with random ones of its own distance however long it is, as far as the pool
    reaches (`trace` gets each level's PoolLevel: how far it got and at what cost)."""
    rng = np.random.default_rng(seed)
    width = uniform_width(config.genome)
    level_samples = level_samples or max(100, min(LEVEL_SAMPLES, samples // 4))
    max_simulations = max_simulations or min(POOL_SIMULATIONS, 8 * samples)

    def score(u):
        m = evaluate(genomes_from_uniforms(u, config.genome), body=config.body, settings=config.simulation)
        return np.where(m["stop_reason"] == "complete", m["distance"], -np.inf), m["periodicity"]

    u = rng.random((samples, width))
    if samples == 0:
        states = {"u": u, "score": np.zeros(0), "extra": np.zeros(0), "level": np.zeros(0, int),
                  "lineage": np.zeros(0, int)}
    else:
        states = subset_simulation(score, u, rng=rng, cover=math.inf if cover is None else cover,
                                   level_samples=level_samples, quantile=quantile,
                                   max_levels=max_levels if cover is not None else 0,
                                   max_simulations=max_simulations, trace=trace)
    pool = {"distance": states["score"], "periodicity": states["extra"], "level": states["level"],
            "lineage": states["lineage"]}
    if measure != "paper":
        distinct, back = np.unique(states["u"], axis=0, return_inverse=True)
        v = variants(genomes_from_uniforms(distinct, config.genome), body=config.body, settings=config.simulation,
                     bounds=config.genome, names=(measure,))
        pool[measure] = np.asarray(v[measure])[back.ravel()]
        pool["periodicity"] = pool[measure]
    return pool


def matched_reach(distance, *, k: int = MATCHES, band: float = BAND, start: float = 30.0) -> float:
    """How far the pool serves beats_chance: the first distance from `start` on (a 0.5 m grid) without `k`
    pool states within ±`band` m (the last distance held, plus 0.5 m, where none is missing)."""
    d = np.sort(np.asarray(distance, float))
    if d.size == 0:
        return start
    grid = np.arange(start, d[-1] + band + 0.5, 0.5)
    held = np.searchsorted(d, grid + band, side="right") - np.searchsorted(d, grid - band)
    return float(grid[np.argmax(held < k)]) if (held < k).any() else float(grid[-1] + 0.5)


_POOLS: dict[tuple, dict[str, np.ndarray]] = {}


def _shared_pool(key: str, config, *, samples: int, cover: float, measure: str) -> dict[str, np.ndarray]:
    """`null_pool`, built once for the sweeps of one process that share a model: a pool whose longest state
    falls short of both covers stopped before either (at its cost cap or its levels), so it is the pool
    either cover gives, draw for draw."""
    kept = _POOLS.get((key, samples, measure))
    if kept is not None and float(kept["distance"].max(initial=0.0)) < min(cover, float(kept["cover"][0])):
        return kept
    pool = null_pool(config, samples=samples, cover=cover, measure=measure)
    pool["cover"] = np.array([cover])
    _POOLS[(key, samples, measure)] = pool
    return pool


# --- the claims of one run ------------------------------------------------------------------------------


def run_claims(run: RunData, pool: dict[str, np.ndarray] | None = None, *,
               measure: str = "paper") -> dict[str, tuple[float, bool]]:
    """Every declared claim on one run: its measured value and whether its descriptive rule holds."""
    from .claims import measure_run

    return {k: (r.value, r.holds) for k, r in measure_run(run, pool=pool, measure=measure).items()}


def distinct_genomes(run: RunData) -> int:
    """How many distinct genomes the run simulated (bitwise-identical genes counted once)."""
    X = np.column_stack([run.individuals[g] for g in GENE_NAMES])
    return int(stats.distinct_rows(X).size)


def _model_key(run: RunData) -> str:
    return json.dumps([run.config.body.to_dict(), run.config.genome.to_dict(), run.config.simulation.to_dict()],
                      sort_keys=True)


# --- across runs ----------------------------------------------------------------------------------------


def wilson(holds: int, n: int) -> tuple[float, float]:
    """The Wilson score 95% interval of a rate `holds`/`n` (statsmodels)."""
    from statsmodels.stats.proportion import proportion_confint

    if n == 0:
        return float("nan"), float("nan")
    lo, hi = proportion_confint(holds, n, alpha=0.05, method="wilson")
    return float(lo), float(hi)


def by_cell(by_run: list[dict]) -> list[dict]:
    """One row per cell and claim: runs, testable runs, holds, the rate over the testable runs and its Wilson
    interval (an untestable run is neither a success nor a failure)."""
    groups: dict[tuple[str, str], list[tuple[bool, bool]]] = {}
    for r in by_run:
        groups.setdefault((r["cell"], r["claim"]), []).append((r["holds"], r.get("testable", True)))
    out = []
    for (cell, claim), hs in groups.items():
        tested = [h for h, t in hs if t]
        n, k = len(tested), int(sum(tested))
        lo, hi = wilson(k, n)
        out.append({"cell": cell, "claim": claim, "runs": len(hs), "testable": n, "holds": k,
                    "rate": k / n if n else float("nan"), "ci_low": lo, "ci_high": hi})
    return out


def effects(by_run: list[dict], values: dict[str, dict], factors: list[str]) -> list[dict]:
    """Each factor's effect on each claim: every pair of its levels, Fisher's exact test on the hold counts
    pooled over the other factors, p-values Holm-corrected over the whole table."""
    from scipy.stats import fisher_exact
    from statsmodels.stats.multitest import multipletests

    rows = []
    for f in factors:
        levels = sorted({values[r["run"]][f] for r in by_run})
        for claim in dict.fromkeys(r["claim"] for r in by_run):
            counts = {}
            for lv in levels:
                hs = [r["holds"] for r in by_run if r["claim"] == claim and values[r["run"]][f] == lv
                      and r.get("testable", True)]
                counts[lv] = (sum(hs), len(hs))
            for i, a in enumerate(levels):
                for b in levels[i + 1:]:
                    (ha, na), (hb, nb) = counts[a], counts[b]
                    p = fisher_exact([[ha, na - ha], [hb, nb - hb]]).pvalue if na and nb else float("nan")
                    rows.append({"factor": f, "claim": claim, "level_a": a, "level_b": b, "holds_a": ha, "runs_a": na,
                                 "holds_b": hb, "runs_b": nb, "p": float(p)})
    ps = np.array([r["p"] for r in rows], float)
    ok = np.isfinite(ps)
    holm = np.full(ps.size, np.nan)
    if ok.any():
        holm[ok] = multipletests(ps[ok], method="holm")[1]
    for r, h in zip(rows, holm, strict=True):
        r["p_holm"] = float(h)
    return rows


def fisher_z(rs) -> dict:
    """Per-run correlations combined across independent seeds (`brachiate.analysis.stats.fisher_z`)."""
    return stats.fisher_z(rs)


def neutral_cells(values: dict[str, dict]) -> set[str]:
    """The cells (names) of a sweep's neutral control: `selection.objective` = neutral."""
    return {cell for cell, v in values.items() if str(v.get(OBJECTIVE, "")) == NEUTRAL}


def _statistic(rows: list[dict]) -> np.ndarray:
    return np.array([r["value"] for r in rows if r.get("testable", True) and np.isfinite(r["value"])], float)


def _z(values: np.ndarray) -> np.ndarray:
    return np.arctanh(np.clip(values, -0.999999, 0.999999))


def run_test(key: str, arm: list[dict], reference: list[dict] | None = None) -> float:
    """The p-value of test `key` (a brachiate.analysis.calibration key) on an arm's per-run rows (and the
    reference arm's, for the two-group tests); NaN where it cannot be run."""
    a = _statistic(arm)
    if key == cal.SIGN_AUC:
        return stats.sign_test(a, 0.5)
    if key == cal.SIGN_TAU:
        return stats.sign_test(a, 0.0)
    if key == cal.WILCOXON_Z:
        return stats.wilcoxon(_z(a))
    if reference is None:
        return float("nan")
    b = _statistic(reference)
    if key == cal.BM_NEUTRAL:
        return stats.brunner_munzel(a, b, "greater")
    if key == cal.MW_NEUTRAL:
        return stats.mann_whitney(a, b, "greater")
    if key == cal.BM_SELECTION:
        return stats.brunner_munzel(a, b, "two-sided")
    raise KeyError(key)


def _effect(claim: str, rows: list[dict]) -> dict:
    v = _statistic(rows)
    out = {"median": float(np.median(v)) if v.size else float("nan"), "combined": float("nan"),
           "ci_low": float("nan"), "ci_high": float("nan")}
    if REGISTRY[claim].correlation:
        f = stats.fisher_z(v)
        out.update(combined=f["r"], ci_low=f["ci_low"], ci_high=f["ci_high"])
    return out


def _verdict(p_holm: float, flagged: bool | None, testable: int) -> str:
    if testable == 0:
        return "untestable"
    if not np.isfinite(p_holm):
        return "not run (no reference runs)"
    if flagged is None:
        return "not calibrated"
    if flagged:
        return "test flagged: no verdict"
    return "rejects the null" if p_holm < ALPHA else "does not reject the null"


def holm_families(rows: list[dict]) -> None:
    """Holm-adjust `p` in place: the primary rows together (the pre-registered family), the confirmatory ones
    together (amendment 2's), each secondary (claim, test) together."""
    fams: dict[tuple, list[int]] = {}
    for i, r in enumerate(rows):
        fam = (r["role"],) if r["role"] in ("primary", "confirmatory") else ("secondary", r["claim"], r["test"])
        r["family"] = " / ".join(fam)
        fams.setdefault(fam, []).append(i)
    for idx in fams.values():
        adj = stats.holm([rows[i]["p"] for i in idx])
        for i, q in zip(idx, adj, strict=True):
            rows[i]["p_holm"] = float(q)


def _attach_calibration(rows: list[dict], calibration: list[dict]) -> None:
    for r in rows:
        w = cal.worst(calibration, r["claim"] if r["claim"] in {t.claim for t in cal.TESTS} else
                      _base_claim(r["claim"]), r["test"])
        r["false_positive_rate"] = w["false_positive_rate"] if w else float("nan")
        r["calibration_null"] = w["null"] if w else ""
        flagged = None if w is None else bool(w["flagged"])
        r["verdict"] = _verdict(r["p_holm"], flagged, r["testable"])


def _base_claim(claim: str) -> str:
    """The calibrated claim whose test a variant reading shares (fig6_steady's is fig6's)."""
    for base in ("fig5", "trend", "fig6", "beats_chance"):
        if claim.startswith(base):
            return base
    return claim


def tests_of(by_run: list[dict], cell_values: dict[str, dict], calibration: list[dict],
             reference_rows: list[dict] | None = None) -> list[dict]:
    """Every cell's declared tests across runs: one-sample tests on the cell's runs, the two-group tests
    against the neutral control (this sweep's neutral cell, or `reference_rows`: another sweep's), the
    selection levels against each other; Holm over the families; each test's calibrated rate beside it."""
    neutral = neutral_cells(cell_values)
    by = {}
    for r in by_run:
        by.setdefault((r["cell"], r["claim"]), []).append(r)
    ref_by = {}
    for r in reference_rows or []:
        ref_by.setdefault(r["claim"], []).append(r)
    rows = []
    for cell in dict.fromkeys(r["cell"] for r in by_run):
        if cell in neutral:
            continue
        for claim, d in REGISTRY.items():
            arm = by.get((cell, claim), [])
            for t in d.tests:
                ref, ref_name = None, ""
                if t.reference == NEUTRAL:
                    if neutral:
                        ref_name = sorted(neutral)[0]
                        ref = by.get((ref_name, claim), [])
                    elif claim in ref_by:
                        ref_name, ref = "the neutral control (another sweep)", ref_by[claim]
                testable = int(_statistic(arm).size)
                rows.append({"cell": cell, "claim": claim, "test": t.key, "role": t.role, "reference": ref_name,
                             "runs": len(arm), "testable": testable, "untestable": len(arm) - testable,
                             **_effect(claim, arm), "p": run_test(t.key, arm, ref) if (ref is not None or
                                                                                       t.reference is None)
                             else float("nan")})
    levels = sorted({str(v.get(OBJECTIVE)) for v in cell_values.values() if OBJECTIVE in v})
    for i, a in enumerate(levels):  # the selection levels' beats_chance against each other (secondary here)
        for b in levels[i + 1:]:
            ca = [c for c, v in cell_values.items() if str(v.get(OBJECTIVE)) == a]
            cb = [c for c, v in cell_values.items() if str(v.get(OBJECTIVE)) == b]
            arm = [r for c in ca for r in by.get((c, "beats_chance"), [])]
            other = [r for c in cb for r in by.get((c, "beats_chance"), [])]
            rows.append({"cell": f"{OBJECTIVE}={a} against {b}", "claim": "selection", "test": cal.BM_SELECTION,
                         "role": "secondary", "reference": f"{OBJECTIVE}={b}", "runs": len(arm),
                         "testable": int(_statistic(arm).size), "untestable": len(arm) - int(_statistic(arm).size),
                         **_effect("beats_chance", arm), "p": run_test(cal.BM_SELECTION, arm, other)})
    holm_families(rows)
    _attach_calibration(rows, calibration)
    return rows


# --- the study folder -----------------------------------------------------------------------------------


def study(folder: str | Path, *, null_samples: int = NULL_SAMPLES, on_run=None, measure: str = "paper",
          calibration_samples: int = CALIBRATION_SAMPLES, reference_rows: list[dict] | None = None) -> dict:
    """Every table of the study of the sweep in `folder` (nothing written)."""
    check_measure(measure)
    if not 0 <= calibration_samples <= 100_000:
        raise StudyError(f"calibration samples must lie within [0, 100000], got {calibration_samples}")
    sweep = read_sweep_runs(folder)
    by_run, run_rows, pending, series, last, configs = [], [], {}, [], [], {}
    cell_values = {}
    for name, values in sweep.finished.items():
        run = load_run(sweep.folder / name)
        ctx = Context(run, None, measure)
        cell = cell_of(values, sweep.factors)
        cell_values[cell] = values
        for claim, d in REGISTRY.items():
            if d.needs_pool:
                continue
            r = d.measure(ctx)
            by_run.append({"run": name, "cell": cell, "claim": claim, "value": float(r.value), "holds": bool(r.holds),
                           "testable": bool(r.testable)})
        rows = ctx.distinct_complete()
        key = _model_key(run)
        configs.setdefault(key, run.config)
        pending[name] = (cell, key, ctx.periodicity(rows), run.individuals["distance"][rows])
        series.append(ctx.means(False))
        last.append((ctx.periodicity(rows), run.individuals["efficiency"][rows]))
        run_rows.append({"run": name, "cell": cell, "simulations": int(run.individuals["generation"].size),
                         "distinct": distinct_genomes(run)})
        if on_run is not None:
            on_run(name)
    pools = {}
    if null_samples:
        for key, config in configs.items():
            cover = max((float(np.max(d)) for _, k, _, d in pending.values() if k == key and len(d)), default=0.0)
            pools[key] = _shared_pool(key, config, samples=null_samples, cover=cover + BAND, measure=measure)
    indexes = {key: stats.lineage_index(pool["periodicity"], pool["distance"], pool["lineage"])
               for key, pool in pools.items()}  # once a pool, not once a run
    for name, (cell, key, p, d) in pending.items():
        for claim, dcl in REGISTRY.items():
            if dcl.needs_pool:
                r: Reading = beats_chance_reading(p, d, pools.get(key), by_lineage=dcl.lineage_matches,
                                                  index=indexes.get(key))
                by_run.append({"run": name, "cell": cell, "claim": claim, "value": float(r.value),
                               "holds": bool(r.holds), "testable": bool(r.testable)})
    # null studies of this sweep's shape: its runs' length and its cells' number of runs
    length = max(4, int(np.median([len(x) for x, _ in series])))
    per_cell = max(2, int(np.median([sum(r["cell"] == c for r in run_rows) for c in cell_values])))
    calibration = cal.calibrate(samples=calibration_samples, series=series, runs=per_cell, length=length,
                                pool=next(iter(pools.values()), None), last=last) if calibration_samples else []
    tests = tests_of(by_run, cell_values, calibration, reference_rows)
    cells = by_cell(by_run)
    eff = effects(by_run, sweep.finished, sweep.factors)
    emergence = []
    for cell in dict.fromkeys(r["cell"] for r in by_run):
        for claim, d in REGISTRY.items():
            if d.correlation:
                z = fisher_z([r["value"] for r in by_run if r["cell"] == cell and r["claim"] == claim
                              and r["testable"]])
                emergence.append({"cell": cell, "claim": claim, **z})
    pool_rows = [{"model": i, "random_brachiators": int(p["distance"].size),
                  "distinct": int(np.unique(np.column_stack([p["distance"], p["periodicity"]]), axis=0).shape[0]),
                  "longest": float(p["distance"].max()) if p["distance"].size else float("nan"),
                  "levels": int(p["level"].max()) if p["level"].size else 0,
                  "lineages": int(np.unique(p["lineage"]).size), "reach": matched_reach(p["distance"])}
                 for i, p in enumerate(pools.values())]
    return {"sweep": sweep, "by_run": by_run, "by_cell": cells, "effects": eff, "emergence": emergence,
            "runs": run_rows, "tests": tests, "calibration": calibration, "pools": pool_rows, "measure": measure}


def write_study(folder: str | Path, *, out: str | Path | None = None, null_samples: int = NULL_SAMPLES,
                on_run=None, measure: str = "paper", calibration_samples: int = CALIBRATION_SAMPLES,
                reference_rows: list[dict] | None = None) -> Path:
    """Write the study of the sweep in `folder` into `out` (default SWEEP_DIR/study/; the module docstring
    says what it holds); its study.md's path. The sweep is only read, so a sweep shared read-only is studied
    with an `out` elsewhere. Nothing is written before every run has been read and checked."""
    s = study(folder, null_samples=null_samples, on_run=on_run, measure=measure,
              calibration_samples=calibration_samples, reference_rows=reference_rows)
    out = Path(folder) / STUDY if out is None else Path(out)
    runs.make_dirs(out)
    for name in ("by_run", "by_cell", "effects", "emergence", "runs", "tests", "calibration"):
        file = {"by_run": "claims_by_run", "by_cell": "claims_by_cell"}.get(name, name)
        rows = s[name]
        if rows:
            runs.write_parquet(out / f"{file}.parquet", pa.Table.from_pylist(rows))
    runs.atomic_write(out / "study.md", markdown(s).encode())
    runs.atomic_write(out / "study.html", html(s).encode())
    return out / "study.md"


def summary_lines(s: dict) -> list[str]:
    """The tests with their calibrated rates, one line each (what `brachiate study` prints)."""
    out = []
    for t in s["tests"]:
        fpr = t["false_positive_rate"]
        out.append(f"{t['cell']} | {t['claim']} | {t['test']} ({t['role']}) | testable {t['testable']}/{t['runs']} | "
                   f"p = {_fmt(t['p'], 3)}, Holm {_fmt(t['p_holm'], 3)} | false-positive rate "
                   f"{_fmt(fpr, 3)} at α = {cal.test_of(_calibrated_claim(t), t['test']).alpha} | {t['verdict']}")
    return out


def summary_of(study_dir: str | Path) -> list[str]:
    """`summary_lines` of a written study (its tests.parquet; none if it has no test)."""
    path = Path(study_dir) / "tests.parquet"
    return summary_lines({"tests": runs.read_table(path).to_pylist()}) if path.is_file() else []


def _calibrated_claim(t: dict) -> str:
    return t["claim"] if t["claim"] == "selection" else _base_claim(t["claim"])


# --- across sweeps: the pre-registered primary family ---------------------------------------------------


def read_by_run(study_dir: str | Path) -> list[dict]:
    """A study's claims_by_run.parquet (one sweep's `write_study`)."""
    path = Path(study_dir) / "claims_by_run.parquet"
    if not path.is_file():
        raise StudyError(f"{path}: no such table (run `brachiate study` on the sweep first)")
    return runs.read_table(path).to_pylist()


def compare(arms: dict[str, list[dict]], neutral: list[dict], *, distance: list[dict] | None = None,
            selection_arm: str | None = None, calibration: list[dict] | None = None,
            role: str = "primary") -> list[dict]:
    """The pre-registered primary family (docs/study.md, Pre-registration): for each primary arm (label ->
    its runs' claims_by_run rows), its primary tests (fig5 and trend against the `neutral` control's rows,
    beats_chance and fig6 one-sample), and the selection contrast (`selection_arm`'s beats_chance AUC
    against the `distance` control's); Holm over the whole family; the calibrated rates beside. With
    `role="confirmatory"`, the tests of that role instead (amendment 2's family)."""
    rows = []
    for label, arm_rows in arms.items():
        for claim, d in REGISTRY.items():
            for t in d.tests:
                if t.role != role:
                    continue
                arm = [r for r in arm_rows if r["claim"] == claim]
                ref = [r for r in neutral if r["claim"] == claim] if t.reference == NEUTRAL else None
                testable = int(_statistic(arm).size)
                rows.append({"cell": label, "claim": claim, "test": t.key, "role": role,
                             "reference": "neutral" if ref is not None else "", "runs": len(arm),
                             "testable": testable, "untestable": len(arm) - testable, **_effect(claim, arm),
                             "p": run_test(t.key, arm, ref)})
    if role == "primary" and distance is not None and selection_arm in arms:
        arm = [r for r in arms[selection_arm] if r["claim"] == "beats_chance"]
        ref = [r for r in distance if r["claim"] == "beats_chance"]
        testable = int(_statistic(arm).size)
        rows.append({"cell": f"{selection_arm} against distance", "claim": "selection", "test": cal.BM_SELECTION,
                     "role": "primary", "reference": "distance", "runs": len(arm), "testable": testable,
                     "untestable": len(arm) - testable, **_effect("beats_chance", arm),
                     "p": run_test(cal.BM_SELECTION, arm, ref)})
    holm_families(rows)
    _attach_calibration(rows, calibration or [])
    return rows


def _fmt(x: float, nd: int = 2) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:.{nd}f}"


def _matrix(s: dict) -> tuple[list[str], list[str], dict]:
    cells = list(dict.fromkeys(r["cell"] for r in s["by_cell"]))
    claims = list(dict.fromkeys(r["claim"] for r in s["by_cell"]))
    at = {(r["cell"], r["claim"]): r for r in s["by_cell"]}
    return cells, claims, at


def tests_markdown(tests: list[dict]) -> list[str]:
    """The tests across runs as a markdown table, each with its calibrated false-positive rate."""
    out = ["| cell | claim | test | role | testable / runs | median | combined [95%] | p | p (Holm) | "
           "false-positive rate | verdict |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for t in tests:
        comb = (f"{_fmt(t['combined'])} [{_fmt(t['ci_low'])}, {_fmt(t['ci_high'])}]"
                if np.isfinite(t["combined"]) else "—")
        out.append(f"| {t['cell']} | {t['claim']} | {t['test']} | {t['role']} | {t['testable']}/{t['runs']} | "
                   f"{_fmt(t['median'])} | {comb} | {_p(t['p'])} | {_p(t['p_holm'])} | "
                   f"{_fmt(t['false_positive_rate'], 3)} | {t['verdict']} |")
    return out


def calibration_markdown(rows: list[dict]) -> list[str]:
    out = ["| claim | test | role | α | null | samples | false-positive rate [95%] | |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['claim']} | {r['test']} | {r['role']} | {r['alpha']} | {r['null']} | {r['samples']} | "
                   f"{r['false_positive_rate']:.3f} [{r['ci_low']:.3f}, {r['ci_high']:.3f}] | "
                   f"{'**over 1.5 α: not used**' if r['flagged'] else ''} |")
    return out


def _p(p: float) -> str:
    return "—" if p is None or not np.isfinite(p) else f"{p:.2g}"


def markdown(s: dict) -> str:
    sweep: SweepRuns = s["sweep"]
    cells, claims, at = _matrix(s)
    lines = [f"# Study of {sweep.folder.name}", "",
             f"{len(sweep.finished)} finished runs in {len(cells)} cells "
             f"(factors: {', '.join(sweep.factors) or 'none'}; seeds within a cell are independent samples); "
             f"periodicity measure: {s.get('measure', 'paper')}.", ""]
    if sweep.failed:
        lines += [f"Not studied ({len(sweep.failed)}, failed or unfinished): "
                  + ", ".join(f"{k} ({v})" for k, v in sweep.failed.items()), ""]
    lines += ["## Claims", ""] + [f"- **{k}** ({REGISTRY[k].role}): {v}" for k, v in CLAIMS.items() if k in claims]
    lines += ["", "## Tests across runs (the run is the unit; each test's calibrated false-positive rate beside it)",
              ""]
    lines += tests_markdown(s.get("tests", [])) if s.get("tests") else ["No test could be run."]
    lines += ["", "## Simulations: counted and distinct", "", "| cell | runs | simulations (median) | "
              "distinct genomes (median) |", "|---|---|---|---|"]
    for c in cells:
        rr = [r for r in s.get("runs", []) if r["cell"] == c]
        if rr:
            lines.append(f"| {c} | {len(rr)} | {np.median([r['simulations'] for r in rr]):.0f} | "
                         f"{np.median([r['distinct'] for r in rr]):.0f} |")
    for p in s.get("pools", []):
        lines += ["", f"Random pool of beats_chance (model {p['model']}): {p['random_brachiators']} random 60-swing "
                  f"brachiators ({p.get('distinct', p['random_brachiators'])} distinct; a chain's repeats are part of "
                  f"its weighting), the longest {p['longest']:.1f} m, {p['levels']} levels of subset simulation"
                  + (f"; every distance from 30 m to {p['reach']:.1f} m has its {MATCHES} matches within ±{BAND} m."
                     if "reach" in p else ".")]
    lines += ["", "## Hold rates of the descriptive rules (over the testable runs; Wilson 95% intervals)", "",
              "| cell | " + " | ".join(claims) + " |", "|---|" + "---|" * len(claims)]
    for c in cells:
        row = [f"{at[c, k]['holds']}/{at[c, k]['testable']} [{_fmt(at[c, k]['ci_low'])}, "
               f"{_fmt(at[c, k]['ci_high'])}]" + (f" ({at[c, k]['runs'] - at[c, k]['testable']} untestable)"
                                                  if at[c, k]["runs"] > at[c, k]["testable"] else "")
               for k in claims]
        lines.append(f"| {c} | " + " | ".join(row) + " |")
    lines += ["", "## Correlations combined across seeds (Fisher z, t interval over runs)", "",
              "| cell | claim | runs | r | 95% interval |", "|---|---|---|---|---|"]
    for e in s["emergence"]:
        lines.append(f"| {e['cell']} | {e['claim']} | {e['runs']} | {_fmt(e['r'])} | "
                     f"[{_fmt(e['ci_low'])}, {_fmt(e['ci_high'])}] |")
    sig = [e for e in s["effects"] if np.isfinite(e["p_holm"]) and e["p_holm"] < 0.05]
    lines += ["", "## Effects of the factors on the hold rates (secondary; Fisher's exact test, Holm-corrected "
              f"over all {len(s['effects'])} comparisons)", ""]
    if not sig:
        lines.append("No factor changes any claim's hold rate at Holm-corrected p < 0.05.")
    else:
        lines += ["| factor | claim | level a | holds a | level b | holds b | p (Holm) |",
                  "|---|---|---|---|---|---|---|"]
        for e in sig:
            lines.append(f"| {e['factor']} | {e['claim']} | {e['level_a']} | {e['holds_a']}/{e['runs_a']} | "
                         f"{e['level_b']} | {e['holds_b']}/{e['runs_b']} | {e['p_holm']:.2g} |")
    if s.get("calibration"):
        lines += ["", "## Calibration: each test's false-positive rate on null data of this sweep's shape", ""]
        lines += calibration_markdown(s["calibration"])
    return "\n".join(lines) + "\n"


HTML = """<!doctype html><html><head><meta charset="utf-8"><title>{{ title }}</title>
<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}td,th{border:1px solid #ccc;
padding:4px 8px;text-align:center}td.c{text-align:left}</style></head><body>
<h1>{{ title }}</h1><p>{{ summary }}</p>
<table><tr><th>cell</th>{% for k in claims %}<th title="{{ about[k] }}">{{ k }}</th>{% endfor %}</tr>
{% for c in cells %}<tr><td class="c">{{ c }}</td>{% for k in claims %}{% set r = at[(c, k)] %}
<td style="background:{{ colour(r.rate) }}" title="{{ r.holds }}/{{ r.testable }} ({{ r.runs }} runs)">
{{ "%.2f"|format(r.rate) }}<br>
<small>[{{ "%.2f"|format(r.ci_low) }}, {{ "%.2f"|format(r.ci_high) }}]</small></td>{% endfor %}</tr>{% endfor %}
</table><p>Rate of runs in which each claim holds, with Wilson 95% intervals. The columns:</p>
<dl>{% for k in claims %}<dt><b>{{ k }}</b></dt><dd>{{ about[k] }}</dd>{% endfor %}</dl>
{% if failed %}<p>Not studied: {{ failed }}</p>{% endif %}</body></html>
"""


def _colour(rate: float) -> str:
    # white (0) to green (1); a pale red tint where the claim never holds; grey where no run was testable
    if not np.isfinite(rate):
        return "#dddddd"
    if rate == 0:
        return "#f6d5d5"
    g = int(255 - 120 * rate)
    return f"rgb({g},{255 - int(40 * rate)},{g})"


def html(s: dict) -> str:
    from jinja2 import Environment

    sweep: SweepRuns = s["sweep"]
    cells, claims, at = _matrix(s)
    env = Environment(autoescape=True)
    return env.from_string(HTML).render(
        title=f"Study of {sweep.folder.name}", claims=claims, cells=cells, at=at, about=CLAIMS, colour=_colour,
        summary=f"{len(sweep.finished)} finished runs in {len(cells)} cells.",
        failed=", ".join(f"{k} ({v})" for k, v in sweep.failed.items()))
