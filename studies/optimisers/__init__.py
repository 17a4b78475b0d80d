"""Fair comparisons of the optimisers against the reference front (writes results/optimisers/
and docs/optimisers.md).

    nice -n 10 .venv/bin/python -m studies.optimisers                  # every algorithm, 10 seeds, 1x and 10x
    .venv/bin/python -m studies.optimisers --seeds 2 --budgets 8x3 --algorithms nsga2,random   # a quick look

**What runs.** Every *arm*: ``paper`` (the paper preset: its rules, no
mutation), ``default`` (the paper's rules with mutation), and each other
algorithm of the registry (`brachiate.evolution.config.ALGORITHMS`) on the
default preset, so that an algorithm added there is compared without an
edit here (a preset named ``best`` joins as its own arm). Each arm runs on
the same seeds (0, 1, ...), and every run is what ``brachiate evolve --preset
P --algorithm A --seed S --population N --generations G`` would make, in
memory. Budgets (``--budgets``): ``paper`` is the paper's 100 × 53, 5196
simulations (the first population, then ``population - 2`` new ones a
generation: the run loop's count, ``EvolveRun.evaluations``); ``10x`` is 100
× 530, 51 942 simulations (99.97 % of ten times; 531 generations would be
100.15 %): the same population, so the larger budget changes only how long
each algorithm runs, not its settings; any ``PxG`` is population P for G
generations. Every arm of one budget spends the same number of simulations,
which the table checks.

**What is measured, per run** (on the *archive*: every genome the run
simulated, recorded through the run's evaluator, so that an algorithm whose
population forgets good genomes is not judged on what it kept; the same for
every algorithm): its non-dominated (D, η) front, each member re-simulated
at dt/4 (`brachiate.analysis.fronts.confirm`; a member that fails is dropped
and counted, and the front taken again, until every member holds), then

- ``hv_fraction``: its hypervolume as a fraction of the reference front's,
  both on the normalised square of `brachiate.analysis.indicators` (D /
  ceiling, η / (η + 1 m/J), reference point (0, 0));
- ``igd_plus`` and ``epsilon`` (additive ε) against the reference front, on
  the same square (smaller is better);
- ``longest_complete``: the longest confirmed 60-swing distance [m] (0 for
  none);
- ``best_efficiency_100``: the best efficiency [m/J] among confirmed 60-swing
  brachiators of D >= 100 m (0 for none).

The reference front is results/fronts/torque_max_1.parquet (paper body, ±1 N·m,
the default bounds). Per budget and measure: the median of each arm with a
95 % percentile bootstrap interval (`scipy.stats.bootstrap`, 9999 resamples,
seeded), and every pair of arms by a two-sided Mann–Whitney U test
(`scipy.stats.mannwhitneyu`) with Holm's correction over the pairs
(`statsmodels.stats.multitest.multipletests`), with the Vargha–Delaney A
(U / (n1 n2), the chance that the first arm's run beats the second's).

**Resumable**: each run's result is a JSON file in the cache folder
(``--cache``, default results/optimisers/results/<budget>/<arm>/seed<N>.json),
written atomically; a rerun reads it back instead of running again, unless
the run's config changed. A run measured against another reference front is
rescored (`rescored`: its indicators computed again from its stored confirmed
front and the new reference, ``rescored_from`` naming the old one), not run
again. Runs go to ``--workers``
processes (2), one numba thread each, with a progress bar on stderr.

**From a sweep** (``--from-sweep ARM=DIR``, repeatable; runs nothing): a sweep's finished runs of ARM
measured as these runs are, on their individuals tables, beside the cached runs of the untuned arms, into
the section ``optimisers-disjoint`` of docs/optimisers.md and results/optimisers/disjoint.json
(`studies.optimisers.sweep` says what is read and what that measure is; ``best_epscma``, the preset
``best`` as it was, is an arm only there: `PAST_ARMS`).

**Writes**: results/optimisers/comparison.json (every run's row and every
statistic), docs/images/optimisers_attainment.png (200 dpi) and .svg (the
median attainment surface of each arm, one panel per budget, against the
reference front), the section of docs/optimisers.md between its
``optimisers-comparison`` markers, and README.md's between its
``optimisers`` markers (when there).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from brachiate.docsection import markers, write_section
from studies import git_commit

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
RESULTS = ROOT / "results" / "optimisers"
FRONT = ROOT / "results" / "fronts" / "torque_max_1.parquet"
BUDGETS = {"paper": (100, 53), "10x": (100, 530)}
#: The measures compared, and whether larger is better.
METRICS = {"hv_fraction": True, "igd_plus": False, "epsilon": False, "longest_complete": True,
           "best_efficiency_100": True}
LABELS = {"hv_fraction": "HV / reference", "igd_plus": "IGD+", "epsilon": "ε (additive)",
          "longest_complete": "longest 60-swing D [m]", "best_efficiency_100": "best η, 60-swing D ≥ 100 m [m/J]"}
#: Bootstrap settings: resamples, confidence, and the seed of its generator.
N_RESAMPLES, CONFIDENCE, BOOT_SEED = 9999, 0.95, 2026
ALPHA = 0.05
DOC_SECTION, README_SECTION = "optimisers-comparison", "optimisers"  # their marked sections
DOC_BEGIN, DOC_END = markers(DOC_SECTION)
README_BEGIN, README_END = markers(README_SECTION)
#: Confirmed at dt/4 in batches of this many candidates when looking for a run's best brachiator.
CONFIRM_BATCH = 8
#: The version of what `one_run` measures: a cached result of another version is run again.
HARNESS_VERSION = 1


def arms() -> dict[str, tuple[str, str]]:
    """Every arm by name: (preset, algorithm), taken from the registry of algorithms and presets."""
    from brachiate.evolution import config as cfg

    out = {"paper": ("paper", "paper"), "default": ("default", "paper")}
    for a in cfg.ALGORITHMS:
        if a != "paper":
            out[a] = ("default", a)
    if "best" in cfg.PRESET_NAMES and "best" not in aliases():
        out["best"] = ("best", cfg.preset("best").algorithm)
    return out


#: Settings that only the paper's algorithm and random search read (the pymoo and CMA-ES ones ignore them).
PAPER_ONLY = ("preset", "mutation", "crossover")


def aliases() -> dict[str, str]:
    """Presets left out as arms because they run an arm's algorithm with its settings (the same runs)."""
    from brachiate.evolution import config as cfg

    if "best" not in cfg.PRESET_NAMES:
        return {}
    best = cfg.preset("best")
    if best.algorithm in ("paper", "random"):
        return {}
    same = dataclasses.replace(cfg.preset("default"), algorithm=best.algorithm).to_dict()
    mine = best.to_dict()
    if all(mine[k] == same[k] for k in mine if k not in PAPER_ONLY):
        return {"best": best.algorithm}
    return {}


def parse_budget(spec: str) -> tuple[int, int]:
    """``paper``, ``10x`` or ``PxG`` (population P, G generations)."""
    if spec in BUDGETS:
        return BUDGETS[spec]
    p, x, g = spec.partition("x")
    if not (x and p.isdigit() and g.isdigit()):
        raise ValueError(f"budget {spec!r}: expected {', '.join(BUDGETS)} or PxG (e.g. 100x53)")
    return int(p), int(g)


def evaluations(population: int, generations: int) -> int:
    """Simulations of a run: the first population, then ``population - 2`` a generation."""
    return population + (generations - 1) * (population - 2)


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


#: Arms of a setting no longer in the registry, kept so that runs made of it can be measured (`--from-sweep`,
#: `--algorithms`): name -> (preset, algorithm, {section: {setting: value}} changed from the preset).
PAST_ARMS = {
    # the preset best before it became orbitcma: epscma with "completes its swings" as a constraint
    "best_epscma": ("best", "epscma", {"epscma": {"distance_share": 0.5}}),
}


def run_config(arm: str, seed: int, population: int, generations: int):
    from brachiate.evolution import preset

    if arm in PAST_ARMS:
        p, a, changed = PAST_ARMS[arm]
    else:
        (p, a), changed = arms()[arm], {}
    config = dataclasses.replace(preset(p), algorithm=a, seed=seed, population=population, generations=generations)
    for section, values in changed.items():
        config = dataclasses.replace(config, **{section: dataclasses.replace(getattr(config, section), **values)})
    return config


def confirmed_front(X, m, body, settings) -> tuple[np.ndarray, int]:
    """Indices of the archive's non-dominated members that hold at dt/4, taken again until all hold, and
    how many failed (`brachiate.analysis.archive.confirm_front`)."""
    from brachiate.analysis.archive import confirm_front

    front, bad, _ = confirm_front(X, m, body, settings)
    return front, int(bad.size)


def best_confirmed(X, m, rows: np.ndarray, score: np.ndarray, body, settings) -> int | None:
    """The row of `rows` with the highest `score` that holds at dt/4 (None if none does)."""
    from brachiate.analysis.fronts import confirm

    order = rows[np.argsort(-score[rows], kind="stable")]
    for at in range(0, order.size, CONFIRM_BATCH):
        batch = order[at:at + CONFIRM_BATCH]
        c = confirm(X[batch], body, settings, measures={k: v[batch] for k, v in m.items()})
        if c["confirmed"].any():
            return int(batch[np.argmax(c["confirmed"])])
    return None


def one_run(arm: str, budget: str, seed: int, front_path: str) -> dict:
    """One run of `arm` on `seed` at `budget`, and its measures against the reference front (a JSON-able dict)."""
    import brachiate
    from brachiate.analysis.archive import Recorder

    population, generations = parse_budget(budget)
    config = run_config(arm, seed, population, generations)
    rec = Recorder()
    t0 = time.perf_counter()
    run = brachiate.evolve(config, evaluator=rec)
    wall_run = time.perf_counter() - t0
    X, m = rec.archive()
    out = measure_archive(config, X, m, front_path, arm=arm, budget=budget, evaluations=run.evaluations,
                          recorded=int(sum(len(x) for x in rec.X)), distinct=len(X),
                          steps=int(run.generations.column("steps")[-1].as_py()))
    return {**out, "wall_s": time.perf_counter() - t0, "wall_run_s": wall_run}


def measure_archive(config, X, m: dict, front_path: str, *, arm: str, budget: str, evaluations: int, recorded: int,
                    distinct: int, steps: int | None) -> dict:
    """The measures of one run's archive `X`, `m` (one row a distinct genome, in the order first seen) against
    the reference front `front_path`, and what the run cost (a JSON-able dict, `one_run`'s without its wall
    times): the one measure of an in-memory run and of a sweep's run read back (`studies.optimisers.sweep`)."""
    import brachiate
    from brachiate.analysis import indicators
    from brachiate.analysis.fronts import load_front
    from brachiate.runs import json_safe

    ref = load_front(front_path)
    ceiling = config.distance_ceiling
    body, settings = config.body, config.simulation
    front, rejected = confirmed_front(X, m, body, settings)
    d, e = m["distance"], m["efficiency"]
    rd, re_ = ref.columns["distance"], ref.columns["efficiency"]
    complete = m["stop_reason"] == "complete"
    rows = np.flatnonzero(complete)
    i_long = best_confirmed(X, m, rows, d, body, settings) if rows.size else None
    rows100 = np.flatnonzero(complete & (d >= 100.0))
    i_eff = best_confirmed(X, m, rows100, e, body, settings) if rows100.size else None
    hv = indicators.hypervolume(d[front], e[front], ceiling)
    out = {
        "harness": HARNESS_VERSION,
        "arm": arm,
        "preset": config.preset,
        "algorithm": config.algorithm,
        "budget": budget,
        "population": config.population,
        "generations": config.generations,
        "seed": config.seed,
        "evaluations": evaluations,
        "recorded": recorded,
        "distinct": distinct,
        # RK4 steps of everything the run simulated (orbit projections included): the other unit of its budget
        "steps": steps,
        "hypervolume_u": hv,
        "hv_fraction": hv / indicators.hypervolume(rd, re_, ceiling),
        "igd_plus": indicators.igd_plus(d[front], e[front], rd, re_, ceiling),
        "epsilon": indicators.epsilon(d[front], e[front], rd, re_, ceiling),
        "longest_complete": float(d[i_long]) if i_long is not None else 0.0,
        "efficiency_of_longest_complete": float(e[i_long]) if i_long is not None else None,
        "best_efficiency_100": float(e[i_eff]) if i_eff is not None else 0.0,
        "distance_of_best_efficiency_100": float(d[i_eff]) if i_eff is not None else None,
        "front_size": int(front.size),
        "rejected_at_dt4": rejected,
        "front": {"distance": d[front].tolist(), "efficiency": e[front].tolist()},
        "config": config.to_dict(),
        "reference_front_sha256": sha256(Path(front_path)),
        # provenance only (not a cache key): the algorithms' code this run imported (their package, one
        # module an algorithm: each file's name and bytes, in name order)
        "algorithms_sha256": hashlib.sha256(b"".join(
            p.name.encode() + b"\0" + p.read_bytes()
            for p in sorted((Path(brachiate.__file__).parent / "evolution" / "algorithms").glob("*.py")))).hexdigest(),
    }
    return json_safe(out)


def cache_path(cache: Path, budget: str, arm: str, seed: int) -> Path:
    return cache / budget / arm / f"seed{seed}.json"


def _jsonable(config) -> dict:
    return json.loads(json.dumps(config.to_dict()))


def _key(config: dict) -> dict:
    """What of a run's config decides it: all but the sections of other algorithms (``epscma`` for an NSGA-II
    run), so that a setting added to one algorithm does not send every other arm's runs round again. The
    ``nsga2`` section stays: every pymoo algorithm reads its operators."""
    from brachiate.evolution.config import ALGORITHMS

    return {k: v for k, v in config.items() if not (k in ALGORITHMS and k not in (config.get("algorithm"), "nsga2"))}


def _added_at_default(stored: dict, want: dict, default: dict) -> dict:
    """`stored` with every setting it does not record (added to the config after the run was made) taken from
    `want` where `want` holds it at its default: a setting is added with the old behaviour as its default, so
    the run made without it is the run with it at its default. Elsewhere left out, so the keys differ."""
    out = dict(stored)
    for k, v in want.items():
        if k not in stored:
            if isinstance(default, dict) and k in default and default[k] == v:
                out[k] = v
        elif isinstance(v, dict) and isinstance(stored[k], dict):
            out[k] = _added_at_default(stored[k], v, default.get(k, {}) if isinstance(default, dict) else {})
    return out


def cached(cache: Path, arm: str, budget: str, seed: int, front_sha: str | None) -> dict | None:
    """The cached result of the run, or None if missing, unreadable, or of another config or reference
    (`front_sha` None: against any reference). A setting the cached run does not record counts as the same
    where the run asks for it at its default (`_added_at_default`)."""
    from brachiate.evolution.config import EvolveConfig

    p = cache_path(cache, budget, arm, seed)
    try:
        r = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    want = _jsonable(run_config(arm, seed, *parse_budget(budget)))
    stored = _added_at_default(r.get("config") or {}, want, _jsonable(EvolveConfig()))
    if (r.get("harness") != HARNESS_VERSION or _key(stored) != _key(want)
            or front_sha is not None and r.get("reference_front_sha256") != front_sha):
        return None
    return r


def rescored(r: dict, front: Path, front_sha: str) -> dict:
    """`r` measured against the reference front `front` instead of the one it was run against.

    The indicators are a function of the run's own confirmed front (kept in `r`) and the reference alone, so
    they are computed again from them: what a run again would give, without its hours of simulation. What
    does not depend on the reference (the run, its archive, its longest and most efficient brachiators) is kept.
    """
    from brachiate.analysis import indicators
    from brachiate.analysis.fronts import load_front

    ref = load_front(front)
    ceiling = indicators.distance_ceiling(ref.body, ref.settings)
    d = np.array([_num(v) for v in r["front"]["distance"]], dtype=float)
    e = np.array([_num(v) for v in r["front"]["efficiency"]], dtype=float)
    rd, re_ = ref.columns["distance"], ref.columns["efficiency"]
    hv = indicators.hypervolume(d, e, ceiling)
    return {**r, "hypervolume_u": hv, "hv_fraction": hv / indicators.hypervolume(rd, re_, ceiling),
            "igd_plus": indicators.igd_plus(d, e, rd, re_, ceiling),
            "epsilon": indicators.epsilon(d, e, rd, re_, ceiling),
            "reference_front_sha256": front_sha,
            "rescored_from": r.get("rescored_from") or r.get("reference_front_sha256")}


def measured(cache: Path, arm: str, budget: str, seed: int, front: Path, front_sha: str) -> dict | None:
    """The cached run (None if there is none of this config), measured against `front`: a run measured
    against another reference front is rescored and written back (`rescored`), not run again."""
    r = cached(cache, arm, budget, seed, None)
    if r is None or r.get("reference_front_sha256") == front_sha:
        return r
    r = rescored(r, front, front_sha)
    write_cached(cache, r)
    return r


def write_cached(cache: Path, r: dict) -> None:
    p = cache_path(cache, r["budget"], r["arm"], r["seed"])
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp")
    tmp.write_text(json.dumps(r, indent=1) + "\n")
    tmp.replace(p)


def _init_worker() -> None:
    import numba

    numba.set_num_threads(1)  # the workers share the cores; a run's results do not depend on the thread count


def run_all(tasks: list[tuple[str, str, int]], cache: Path, front: Path, workers: int) -> dict:
    """Run every (arm, budget, seed) not in the cache; returns how many were computed and cached."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    sha = sha256(front)
    todo = [t for t in tasks if measured(cache, *t, front, sha) is None]
    counts = {"runs": len(tasks), "cached": len(tasks) - len(todo), "computed": 0}
    if not todo:
        return counts
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True, width=120)) as bar:
        job = bar.add_task("optimiser runs", total=len(todo))
        if workers <= 1:
            for arm, budget, seed in todo:
                bar.update(job, description=f"{budget} {arm} seed {seed}")
                write_cached(cache, one_run(arm, budget, seed, str(front)))
                counts["computed"] += 1
                bar.advance(job)
            return counts
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                                 initializer=_init_worker) as pool:
            futures = {pool.submit(one_run, arm, budget, seed, str(front)): (arm, budget, seed)
                       for arm, budget, seed in todo}
            for f in as_completed(futures):
                r = f.result()
                write_cached(cache, r)
                counts["computed"] += 1
                bar.update(job, advance=1, description=f"{r['budget']} {r['arm']} seed {r['seed']} done")
    return counts


# ---- statistics ----------------------------------------------------------------------------------------------

def _num(v) -> float:
    return float(v) if not isinstance(v, str) else float(v)  # json_safe wrote "inf" / "nan" as strings


def median_ci(values) -> dict:
    """Median and its 95 % percentile bootstrap interval (scipy.stats.bootstrap; NaN bounds for one value)."""
    from scipy.stats import bootstrap

    x = np.asarray(values, dtype=float)
    out = {"n": int(x.size), "median": float(np.median(x)) if x.size else math.nan}
    if x.size < 2:
        return {**out, "ci_low": math.nan, "ci_high": math.nan}
    if np.all(x == x[0]):  # every resample's median is that value
        return {**out, "ci_low": float(x[0]), "ci_high": float(x[0])}
    res = bootstrap((x,), np.median, n_resamples=N_RESAMPLES, confidence_level=CONFIDENCE, method="percentile",
                    random_state=np.random.default_rng(BOOT_SEED))
    return {**out, "ci_low": float(res.confidence_interval.low), "ci_high": float(res.confidence_interval.high)}


def pairwise(samples: dict[str, list[float]]) -> list[dict]:
    """Every pair of arms: two-sided Mann–Whitney U, Holm-adjusted over the pairs, and Vargha–Delaney A."""
    from scipy.stats import mannwhitneyu
    from statsmodels.stats.multitest import multipletests

    names = [a for a in samples if len(samples[a]) >= 1]
    pairs = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            x, y = np.asarray(samples[a], float), np.asarray(samples[b], float)
            res = mannwhitneyu(x, y, alternative="two-sided")
            pairs.append({"a": a, "b": b, "u": float(res.statistic), "p": float(res.pvalue),
                          "a12": float(res.statistic) / (x.size * y.size)})
    if pairs:
        reject, p_holm, _, _ = multipletests([p["p"] for p in pairs], alpha=ALPHA, method="holm")
        for p, r, q in zip(pairs, reject, p_holm, strict=True):
            p["p_holm"] = float(q)
            p["significant"] = bool(r)
    return pairs


def statistics(rows: list[dict], budgets: list[str], arm_names: list[str]) -> dict:
    out: dict = {}
    for budget in budgets:
        here = [r for r in rows if r["budget"] == budget]
        out[budget] = {}
        for metric in METRICS:
            samples = {a: [_num(r[metric]) for r in sorted(here, key=lambda r: r["seed"]) if r["arm"] == a]
                       for a in arm_names}
            samples = {a: v for a, v in samples.items() if v}
            out[budget][metric] = {"medians": {a: median_ci(v) for a, v in samples.items()},
                                   "pairs": pairwise(samples)}
    return out


# ---- the figure ----------------------------------------------------------------------------------------------

def attainment_figure(rows: list[dict], budgets: list[str], arm_names: list[str], ref, ceiling: float,
                      images: Path) -> dict:
    """The median attainment surface of each arm, per budget, against the reference front (normalised axes)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from brachiate.analysis.indicators import attainment_surfaces, normalise, staircase

    colours = plt.get_cmap("tab10")
    fig, axes = plt.subplots(1, len(budgets), figsize=(6.2 * len(budgets), 5.4), squeeze=False, sharey=True)
    rp = normalise(ref.columns["distance"], ref.columns["efficiency"], ceiling)
    levels = {}
    for ax, budget in zip(axes[0], budgets, strict=True):
        ax.plot(*staircase(rp[:, 0], rp[:, 1]), color="black", lw=2.2, label="reference front")
        levels[budget] = {}
        for k, arm in enumerate(arm_names):
            runs = [r for r in rows if r["budget"] == budget and r["arm"] == arm]
            if not runs:
                continue
            fronts = [([_num(v) for v in r["front"]["distance"]], [_num(v) for v in r["front"]["efficiency"]])
                      for r in runs]
            surf = attainment_surfaces(fronts, ceiling, normalised=True)
            level = math.ceil(len(runs) / 2)  # attained by at least half the runs: the median surface
            levels[budget][arm] = f"{level}/{len(runs)}"
            p = surf[level]
            ax.plot(*staircase(p[:, 0], p[:, 1]), color=colours(k % 10), lw=1.4,
                    label=f"{arm} ({level} of {len(runs)})")
        sp = normalise([160.0], [0.26], ceiling)[0]
        ax.plot(*sp, marker="*", color="crimson", ms=11, ls="none", label="paper's showcase (160 m, 0.26 m/J)")
        d_ticks = [0, 40, 80, 120, 160]
        ax.set_xticks([t / ceiling for t in d_ticks], [str(t) for t in d_ticks])
        e_ticks = [0.1, 0.25, 0.5, 1, 2, 4, 10]
        ax.set_yticks([t / (t + 1) for t in e_ticks], [f"{t:g}" for t in e_ticks])
        ax.set_xlim(0, 1.0)
        ax.set_ylim(0, 1.0)
        ax.grid(alpha=0.3)
        pop, gen = parse_budget(budget)
        ax.set_title(f"budget {budget}: {pop} × {gen} ({evaluations(pop, gen):,} simulations)")
        ax.set_xlabel(f"distance D [m] (axis: D / {ceiling:.1f} m)")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.55, 0.77), framealpha=0.9)  # clear of the curves
    axes[0][0].set_ylabel("efficiency η [m/J] (axis: η / (η + 1 m/J))")
    fig.suptitle("Median attainment surfaces of the runs' archives (confirmed at dt/4)\n"
                 "against the reference front (paper body, ±1 N·m)", fontsize=10)
    fig.tight_layout()
    images.mkdir(parents=True, exist_ok=True)
    fig.savefig(images / "optimisers_attainment.png", dpi=200, metadata={"Software": None})
    fig.savefig(images / "optimisers_attainment.svg", metadata={"Date": None})
    plt.close(fig)
    return levels


# ---- the documents -------------------------------------------------------------------------------------------

def _fmt(metric: str, v: float) -> str:
    if not math.isfinite(v):
        return "–" if math.isnan(v) else "∞"
    if metric == "longest_complete":
        return f"{v:.1f}"
    return f"{v:.3f}" if metric in ("hv_fraction", "igd_plus", "epsilon") else f"{v:.2f}"


def _cell(metric: str, s: dict) -> str:
    if s["n"] < 2:
        return _fmt(metric, s["median"])
    return f"{_fmt(metric, s['median'])} [{_fmt(metric, s['ci_low'])}, {_fmt(metric, s['ci_high'])}]"


#: The goal of the stronger optimisers (docs/best_preset.md): a 60-swing brachiator of >= 160 m at >= 5 m/J on
#: every seed, and a median HV fraction >= 0.9.
GOAL_D, GOAL_ETA, GOAL_HV = 160.0, 5.0, 0.9


def front_best(r: dict, at_least: float) -> float | None:
    """The best efficiency among the run's confirmed front members of D >= `at_least` (None for none)."""
    d = np.array([_num(v) for v in r["front"]["distance"]], dtype=float)
    e = np.array([_num(v) for v in r["front"]["efficiency"]], dtype=float)
    return float(e[d >= at_least].max()) if (d >= at_least).any() else None


def _count(v) -> str:
    return "not counted" if v is None else f"{v:,}"


def cost_lines(runs: list[dict], budget: str, arm_names: list[str]) -> list[str]:
    """The cost of each arm's runs in both budget units (simulations, RK4 steps) and in distinct genomes, and,
    for the arms whose runs record their steps, every run seed by seed against the goal."""
    lines = ["", "Cost per run, in both units of the budget (`[budget] unit`), and the distinct genomes among the "
             "simulations: median [min, max] over the arm's runs; \"not counted\": runs made before the harness "
             "(or the run loop) recorded them.", "", "| arm | simulations | distinct genomes | RK4 steps [10^6] |",
             "| --- | ---: | ---: | ---: |"]

    def span(v, f):
        return f"{f(float(np.median(v)))} [{f(min(v))}, {f(max(v))}]" if v else "not counted"

    counted = []
    for a in arm_names:
        mine = [r for r in runs if r["budget"] == budget and r["arm"] == a]
        if not mine:
            continue
        steps = [r["steps"] for r in mine if r.get("steps") is not None]
        if steps:
            counted.append(a)
        lines.append(f"| {a} | {span([r['evaluations'] for r in mine], '{:,.0f}'.format)} | "
                     f"{span([r['distinct'] for r in mine if r.get('distinct') is not None], '{:,.0f}'.format)} | "
                     f"{span([s / 1e6 for s in steps], '{:.1f}'.format)} |")
    for a in counted:
        mine = sorted((r for r in runs if r["budget"] == budget and r["arm"] == a), key=lambda r: r["seed"])
        lines += ["", f"`{a}` at budget {budget}, seed by seed. Goal: on every seed a confirmed 60-swing brachiator "
                  f"of >= {GOAL_D:g} m at >= {GOAL_ETA:g} m/J, and a median HV fraction >= {GOAL_HV:g}. The column "
                  f"\"front at >= {GOAL_D:g} m, >= {GOAL_ETA:g} m/J\" is a necessary condition (the run's confirmed "
                  "front holds such a member; a 60-swing brachiator of the goal would be one or be dominated by one): "
                  "\"no\" means the goal is not reached on that seed.", "",
                  f"| seed | HV / reference | longest 60-swing D [m] (its η) | best η, 60-swing D ≥ 100 m [m/J] | "
                  f"best η of the front at D ≥ {GOAL_D:g} m [m/J] | front at >= {GOAL_D:g} m, >= {GOAL_ETA:g} m/J | "
                  "simulations | distinct genomes | RK4 steps [10^6] |",
                  "| ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: |"]
        for r in mine:
            at = r["front_best_efficiency_goal"]
            met = at is not None and at >= GOAL_ETA
            eff_long = r.get("efficiency_of_longest_complete")
            steps = f"{r['steps'] / 1e6:.1f}" if r.get("steps") is not None else "not counted"
            lines.append(f"| {r['seed']} | {r['hv_fraction']:.3f} | {r['longest_complete']:.2f} "
                         f"({'–' if eff_long is None else f'{eff_long:.2f}'}) | {r['best_efficiency_100']:.2f} | "
                         f"{'–' if at is None else f'{at:.2f}'} | {'yes' if met else 'no'} | "
                         f"{r['evaluations']:,} | {_count(r.get('distinct'))} | {steps} |")
        hv = [r["hv_fraction"] for r in mine]
        hit = sum(r["front_best_efficiency_goal"] is not None and r["front_best_efficiency_goal"] >= GOAL_ETA
                  for r in mine)
        lines += ["", f"Median HV fraction {float(np.median(hv)):.3f} (goal >= {GOAL_HV:g}: "
                  f"{'reached' if float(np.median(hv)) >= GOAL_HV else 'not reached'}); seeds whose front holds a "
                  f"member of >= {GOAL_D:g} m at >= {GOAL_ETA:g} m/J: {hit} of {len(mine)} (goal: every seed; "
                  f"{'not reached' if hit < len(mine) else 'to be confirmed as 60-swing'})."]
    return lines + [""]


def markdown(result: dict) -> str:
    st, budgets, arm_names = result["stats"], result["budgets"], result["arms"]
    lines = ["", f"Written by `{result['command']}` ({result['date']}, commit {result['commit'][:7]});",
             "the harness, what it measures and why: the docstring of `studies/optimisers`.", ""]
    lines += ["| budget | population × generations | simulations per run | arms × seeds run |",
              "| --- | --- | --- | --- |"]
    for b in budgets:
        pop, gen = parse_budget(b)
        n = {a: st[b]["hv_fraction"]["medians"].get(a, {"n": 0})["n"] for a in arm_names}
        ran = ", ".join(f"{a} {n[a]}" for a in arm_names if n[a])
        evals = sorted({r["evaluations"] for r in result["runs"] if r["budget"] == b})
        lines.append(f"| {b} | {pop} × {gen} | {', '.join(f'{e:,}' for e in evals) or '–'} | {ran or 'none'} |")
    t = result["timing"]
    for preset_name, arm in result.get("aliases", {}).items():
        lines += ["", f"The `{preset_name}` preset is not run apart: it runs `{arm}` with the settings that "
                  f"algorithm reads, so its runs are the `{arm}` arm's."]
    how = ("this report was made from the cache alone (`--no-run`)" if t.get("no_run") else
           f"the last invocation computed {t['computed']} and read {t['cached']} from the cache in {t['wall_s']:.0f} s")
    lines += ["", f"Compute: {t['run_s']:.0f} s of wall time summed over the {t['runs']} runs (each run in a worker "
              f"process of one thread, {t['workers']} at a time, on a {t['cores']}-core machine shared with other "
              f"work; {how}). Not timed under controlled load: these times are not speed figures.", ""]
    lines += ["Every measure is of the run's archive (every genome it simulated): its non-dominated front, each "
              "member confirmed at dt/4 (a member that fails is dropped and the front taken again), against the "
              "reference front results/fronts/torque_max_1.parquet. Median [95 % bootstrap interval] over the seeds; "
              "HV / reference and the best η: larger is better; IGD+ and ε: smaller. 0 where a run has no such "
              "brachiator.", ""]
    for b in budgets:
        pop, gen = parse_budget(b)
        lines += [f"### Budget {b} ({pop} × {gen})", "",
                  "| arm | seeds | " + " | ".join(LABELS[m] for m in METRICS) + " | rejected at dt/4 |",
                  "| --- | ---: | " + " | ".join("---:" for _ in METRICS) + " | ---: |"]
        for a in arm_names:
            if a not in st[b]["hv_fraction"]["medians"]:
                continue
            n = st[b]["hv_fraction"]["medians"][a]["n"]
            rejected = sum(r["rejected_at_dt4"] for r in result["runs"] if r["budget"] == b and r["arm"] == a)
            lines.append(f"| {a} | {n} | " + " | ".join(_cell(m, st[b][m]["medians"][a]) for m in METRICS)
                         + f" | {rejected} |")
        lines += cost_lines(result["runs"], b, arm_names)
        rej = [r["rejected_at_dt4"] for r in result["runs"] if r["budget"] == b]
        lines += ["", f"Rejected at dt/4: archive-front members that do not hold at the finer step, summed over the "
                  f"arm's runs ({sum(rej)} in all, {max(rej) if rej else 0} at most in one run); the front is taken "
                  "again without them.", ""]
        lines += ["Pairwise, two-sided Mann–Whitney U with Holm's correction over the pairs of one measure: each "
                  "cell is A (the chance that the row's run beats the column's, in the measure's better direction) "
                  f"and, bold, where the Holm-adjusted p < {ALPHA}.", ""]
        lines += pairwise_tables(st[b], arm_names)
    lines += ["![median attainment surfaces of every arm against the reference front]"
              "(images/optimisers_attainment.png)", "",
              "The median attainment surface of an arm bounds what at least half of its runs attained (the "
              "level k of n in the legend, moocore's empirical attainment function); the axes are the normalised "
              "square of the indicators, labelled in metres and m/J.", ""]
    return "\n".join(lines)


PAIRWISE = ("hv_fraction", "igd_plus", "longest_complete", "best_efficiency_100")


def pairwise_tables(stats_of_budget: dict, names: list[str]) -> list[str]:
    """One Markdown table a measure of `PAIRWISE`: for each pair of the arms `names` that have that measure,
    A (the chance that the row's run beats the column's, in the measure's better direction), bold with the
    Holm-adjusted p where it is below `ALPHA` (`statistics`' pairs)."""
    lines = []
    for m in PAIRWISE:
        present = [a for a in names if a in stats_of_budget[m]["medians"]]
        if len(present) < 2:
            continue
        lines += [f"{LABELS[m]}:", "", "| | " + " | ".join(present) + " |",
                  "| --- | " + " | ".join("---:" for _ in present) + " |"]
        look = {(p["a"], p["b"]): p for p in stats_of_budget[m]["pairs"]}
        for a in present:
            cells = []
            for c in present:
                if a == c:
                    cells.append("")
                    continue
                p = look.get((a, c)) or look.get((c, a))
                a12 = p["a12"] if (a, c) in look else 1.0 - p["a12"]
                if not METRICS[m]:
                    a12 = 1.0 - a12
                cells.append(f"**{a12:.2f}** ({p['p_holm']:.2g})" if p["significant"] else f"{a12:.2f}")
            lines.append(f"| {a} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def readme_table(result: dict) -> str:
    st, budgets, arm_names = result["stats"], result["budgets"], result["arms"]
    lines = ["", "| budget | arm | seeds | HV / reference | IGD+ | longest 60-swing D [m] | "
             "best η at D ≥ 100 m [m/J] |", "|---|---|---:|---:|---:|---:|---:|"]
    for b in budgets:
        for a in arm_names:
            s = {m: st[b][m]["medians"].get(a) for m in METRICS}
            if s["hv_fraction"] is None:
                continue
            lines.append(f"| {b} | {a} | {s['hv_fraction']['n']} | " + " | ".join(
                _fmt(m, s[m]["median"]) for m in ("hv_fraction", "igd_plus", "longest_complete",
                                                  "best_efficiency_100")) + " |")
    lines += [""]
    return "\n".join(lines)


def report(*, tasks, cache: Path, front: Path, budgets, arm_names, docs: Path, results: Path,
           readme: Path | None, command: str,
           timing: dict) -> dict:
    """Read every cached run of `tasks`, and write the JSON, the figure and the sections of the documents."""
    from brachiate.analysis.fronts import load_front
    from brachiate.analysis.indicators import distance_ceiling

    sha = sha256(front)
    rows = [r for r in (measured(cache, *t, front, sha) for t in tasks) if r is not None]
    ref = load_front(front)
    ceiling = distance_ceiling(ref.body, ref.settings)
    budgets = [b for b in budgets if any(r["budget"] == b for r in rows)]
    timing = {**timing, "run_s": float(sum(_num(r["wall_s"]) for r in rows)), "runs": len(rows)}
    result = {"command": command, "date": time.strftime("%Y-%m-%d"), "commit": git_commit(),
              "machine": {"platform": platform.platform(), "python": platform.python_version()},
              "reference_front": str(front.relative_to(ROOT)) if front.is_relative_to(ROOT) else str(front),
              "reference_front_sha256": sha, "budgets": budgets, "arms": arm_names,
              "arm_settings": {a: {"preset": run_config(a, 0, 100, 53).preset,
                                   "algorithm": run_config(a, 0, 100, 53).algorithm} for a in arm_names},
              "metrics": {m: {"label": LABELS[m], "larger_is_better": METRICS[m]} for m in METRICS},
              "bootstrap": {"method": "percentile", "n_resamples": N_RESAMPLES, "confidence": CONFIDENCE,
                            "seed": BOOT_SEED},
              "timing": timing, "aliases": aliases(),
              "runs": [{**{k: v for k, v in r.items() if k not in ("front", "config")},
                        "front_best_efficiency_goal": front_best(r, GOAL_D)} for r in rows]}
    result["stats"] = statistics(rows, budgets, arm_names)
    result["attainment_levels"] = attainment_figure(rows, budgets, arm_names, ref, ceiling, docs / "images")
    from brachiate.runs import json_safe

    results.mkdir(parents=True, exist_ok=True)
    (results / "comparison.json").write_text(json.dumps(json_safe(result), indent=1) + "\n")
    write_section(docs / "optimisers.md", DOC_SECTION, markdown(result),
                  heading="## Comparisons against the reference front")
    if readme is not None:
        write_section(readme, README_SECTION, readme_table(result), missing="skip")
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.optimisers", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10, help="seeds S .. S+N-1 for every arm (default 10)")
    parser.add_argument("--first-seed", type=int, default=0, metavar="S", help="the first seed (default 0)")
    parser.add_argument("--budgets", default="paper,10x", help="comma-separated: paper, 10x or PxG (default both)")
    parser.add_argument("--algorithms", default=None,
                        help=f"comma-separated arms (default all: {', '.join(arms())})")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2; 1 runs in this process)")
    parser.add_argument("--cache", type=Path, default=RESULTS / "results", help="the runs' results")
    parser.add_argument("--docs", type=Path, default=DOCS, help="where the figure and optimisers.md go")
    parser.add_argument("--results", type=Path, default=RESULTS, help="where comparison.json goes")
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md", help="whose marked table is rewritten")
    parser.add_argument("--front", type=Path, default=FRONT, help="the reference front")
    parser.add_argument("--no-run", action="store_true", help="only report on the runs already in the cache")
    parser.add_argument("--from-sweep", action="append", default=[], metavar="ARM=DIR",
                        help="run nothing: measure the finished runs of ARM in the sweep folder DIR (its runs of "
                             "other algorithms left alone; refused where a run of ARM's algorithm is not ARM's), "
                             "beside the cached runs of the untuned arms (--algorithms, --seeds, --budgets), and "
                             "write the section on disjoint seeds (studies/optimisers/sweep.py); repeatable")
    parser.add_argument("--sweep-cache", type=Path, default=RESULTS / "sweeps", help="the sweep runs' measures")
    args = parser.parse_args(argv)
    if args.from_sweep:
        return main_from_sweep(args, argv)
    known = {**arms(), **PAST_ARMS}  # an arm of the past runs only when named
    names = list(arms()) if args.algorithms is None else [a.strip() for a in args.algorithms.split(",") if a.strip()]
    unknown = [a for a in names if a not in known]
    budgets = [b.strip() for b in args.budgets.split(",") if b.strip()]
    try:
        if unknown:
            raise ValueError(f"unknown arm(s) {', '.join(unknown)}; one of {', '.join(known)}")
        if args.seeds < 1 or args.first_seed < 0:
            raise ValueError(f"--seeds must be >= 1 and --first-seed >= 0, got {args.seeds} and {args.first_seed}")
        for b in budgets:
            run_config(names[0], 0, *parse_budget(b))  # a budget out of range is refused before anything runs
        from brachiate.analysis.fronts import load_front

        load_front(args.front)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    names = [a for a in known if a in names]  # the registry's order
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    tasks = [(a, b, s) for b in budgets for s in seeds for a in names]
    t0 = time.perf_counter()
    counts = {"runs": len(tasks), "cached": 0, "computed": 0}
    if not args.no_run:
        counts = run_all(tasks, args.cache, args.front, args.workers)
    timing = {"wall_s": time.perf_counter() - t0, "workers": args.workers, "cores": os.cpu_count(),
              "no_run": args.no_run, "computed": counts["computed"], "cached": counts["cached"]}
    command = "python -m studies.optimisers" + ("" if argv is None else " " + " ".join(argv))
    if argv is None:
        command = "python -m studies.optimisers " + " ".join(sys.argv[1:])
    report(tasks=tasks, cache=args.cache, front=args.front, budgets=budgets, arm_names=names, docs=args.docs,
           results=args.results,
           readme=args.readme, command=command.strip(), timing=timing)
    print(f"{counts['computed']} run(s) computed, {counts['cached']} read from {args.cache}; "
          f"wrote {args.results / 'comparison.json'}", file=sys.stderr)
    return 0


def main_from_sweep(args, argv) -> int:
    """``--from-sweep``: the sweeps' runs measured (or read from their cache) beside the cache's runs of the
    untuned arms, and the section on disjoint seeds written (`studies.optimisers.sweep.report`)."""
    from studies.optimisers import sweep

    known = {**arms(), **PAST_ARMS}
    untuned = [a for a in arms() if a not in sweep.TUNED]
    names = untuned if args.algorithms is None else [a.strip() for a in args.algorithms.split(",") if a.strip()]
    budgets = [b.strip() for b in args.budgets.split(",") if b.strip()]
    pairs = []
    try:
        for spec in args.from_sweep:
            arm, eq, folder = spec.partition("=")
            if not (eq and arm and folder):
                raise ValueError(f"--from-sweep {spec!r}: expected ARM=DIR")
            if arm not in known:
                raise ValueError(f"--from-sweep {spec}: unknown arm {arm}; one of {', '.join(known)}")
            pairs.append((arm, Path(folder)))
        unknown = [a for a in names if a not in arms()]
        if unknown:
            raise ValueError(f"unknown arm(s) {', '.join(unknown)}; one of {', '.join(arms())}")
        for b in budgets:
            parse_budget(b)
        t0 = time.perf_counter()
        rows, counts = sweep.measure_all(pairs, args.sweep_cache, args.front, args.workers)
    except (ValueError, OSError) as e:  # a folder of runs that is not the arm's (RunFolderError included)
        print(f"python -m studies.optimisers: error: {e}", file=sys.stderr)
        return 2
    sha = sha256(args.front)
    cache_rows = [r for r in (measured(args.cache, a, b, s, args.front, sha) for b in budgets
                              for s in range(args.seeds) for a in names) if r is not None]
    memory = {}  # the sweeps' runs made in memory too (--first-seed): their archives, and their cost
    for r in rows:
        m = measured(args.cache, r["arm"], r["budget"], r["seed"], args.front, sha)
        if m is not None:
            memory[(r["arm"], r["budget"], r["seed"])] = m
    budgets = list(dict.fromkeys(b for b in budgets + [r["budget"] for r in rows]  # the budgets the sweeps ran
                                 if any(r["budget"] == b for r in rows)))
    command = "python -m studies.optimisers " + " ".join(
        f"--from-sweep {arm}={sweep.shown(folder)}" for arm, folder in pairs)
    sweep.report(sweep_rows=rows, cache_rows=cache_rows, budgets=budgets, front=args.front, docs=args.docs,
                 results=args.results, command=command, counts=counts,
                 cache_seeds=[r["seed"] for r in cache_rows], memory=memory)
    print(f"{counts['computed']} sweep run(s) measured, {counts['cached']} read from {args.sweep_cache}, "
          f"{counts['unfinished']} not finished; {len(cache_rows)} cached run(s) of {', '.join(names)} in "
          f"{time.perf_counter() - t0:.0f} s; wrote {args.results / 'disjoint.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
