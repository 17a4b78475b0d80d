"""Reference fronts of (distance, efficiency) inside the search bounds (writes results/fronts/).

    .venv/bin/python -m studies.fronts                      # the three fronts below, one after the other
    .venv/bin/python -m studies.fronts --torque-max 2 --seeds 2026,2027   # the paper body at ±2 N·m only
    .venv/bin/python -m studies.fronts --body gibbon --budget 150000
    .venv/bin/python -m studies.fronts --figure             # docs/images/front_periodicity.* from the stored fronts

Without --torque-max and --body it computes the paper body at ±1 and ±2 N·m
and the gibbon arm at ±1 N·m (results/fronts/README.md has the commands that
made the stored fronts). For each seed one search; its front is
results/fronts/seeds/<name>_seed<N>.parquet, and the reference front is the
non-dominated set of the seeds' union. One search, on one archive:

1. a random first population (brachiate.genome.random_population) starts
   the archive;
2. ε-constraint CMA-ES (`cma`), in the unit cube mapped onto the search
   bounds: for a level D_k (a fraction of the distance ceiling C = 2 L × 60),
   maximise the efficiency subject to D >= D_k; an infeasible genome ranks
   below every feasible one by its shortfall; +inf efficiency is the top of
   the map η/(η+1) (brachiate.analysis.indicators); beside the levels, a run
   maximising distance alone (efficiency breaks ties);
3. three waves (WAVES): explore (long runs from the random start at a large
   step, a few levels), climb (chains of small rises of the level at a small
   step, each run starting from the archive's best for the level below, so an
   efficient gait is carried up the front), refine (every level of LEVELS from
   its own best); all runs of a wave go in lockstep, their genomes simulated
   in one batch, and a run that converges early restarts from its level's best;
4. at the end of each wave, the archive's non-dominated members are
   re-simulated at dt/4 (brachiate.analysis.fronts.confirm); a member whose
   swings, stop reason or distance (1e-6 relative) change is removed and
   counted, and the next ones are confirmed in turn, until the whole front is
   confirmed. Searches thus never restart from a genome that exploits the step.

Every member of the front is kept, 60-swing or not, and marked `complete`:
the reference front is the front of (D, η) inside the bounds. Deterministic
given its seeds: CMA-ES draws from its own generator, and a simulation's
result does not depend on threads. Writes results/fronts/<name>.parquet (the
genes, every measure, torque_max, complete, the confirm columns and the
objective, wave and seed that found it), results/fronts/<name>.json (the
provenance, wall time, rejects and a summary) and results/fronts/README.md from
every .json there. --reuse reads a seed's part instead of searching again
(when made with the same budget and schedule). The budget is per seed and
approximate (a run stops at the end of the generation that spends its share).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import cma
import moocore
import numba
import numpy as np

import brachiate
from brachiate.analysis import indicators
from brachiate.analysis.archive import Archive, Recorder
from brachiate.analysis.fronts import load_front, nondominated, write_front
from brachiate.body import get_body
from brachiate.docsection import write_section
from brachiate.evolve.algorithms import eps_constraint_fitness
from brachiate.evolve.problem import MEASURES, normalise
from brachiate.evolve.tables import CONFIRM_SCHEMA
from brachiate.genome import GenomeBounds, random_population
from brachiate.simulate import Settings
from studies import git_commit

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "fronts"
DOCS = ROOT / "docs"
IMAGES = DOCS / "images"

#: The ε ladder of the refinement, as fractions of the distance ceiling C (164.4 m for the paper body):
#: dense near the top, where the goals lie (163-164 m is 0.991-0.998 C), spread below for the breadth.
LEVELS = (0.15, 0.3, 0.45, 0.6, 0.75, 0.85, 0.9, 0.95, 0.975, 0.99, 0.995, 0.9975)


def _climb(first: float, last: float, steps: int) -> tuple[float, ...]:
    return tuple(round(first + (last - first) * i / steps, 6) for i in range(steps + 1))


#: The waves, each a step size (in the unit cube) and its chains: a chain is a sequence of ε levels
#: (None: distance alone) run one after the other, each CMA-ES run starting from the archive's best for
#: the level before it (the first from its own level's best), with a share of the budget split evenly
#: over its levels. Measured on ±2 N·m (results/fronts/README.md): one run needs 10-20 thousand simulations
#: to converge from the large step, and the efficient gaits are narrow optima, so that a step of 0.05
#: around one loses it at once while 0.005 carries it a little further each time.
#: - wave 0 explores: long runs from the random start at a large step, a few rungs;
#: - wave 1 climbs: from an efficient gait at one rung, small rises of the level at a small step, so the
#:   gait is carried up the front (in four chains that together span 0.3 C … 0.9985 C);
#: - wave 2 refines every rung of LEVELS from its own best.
WAVES = (
    (0.3, {(None,): 0.04, (0.3,): 0.05, (0.6,): 0.05, (0.85,): 0.05, (0.95,): 0.06, (0.97,): 0.06,
           (0.98,): 0.06, (0.99,): 0.06}),
    (0.005, {_climb(0.3, 0.6, 10): 0.08, _climb(0.6, 0.85, 10): 0.08, _climb(0.85, 0.95, 10): 0.08,
             _climb(0.95, 0.9985, 20): 0.17}),
    (0.005, {(k,): 0.16 / (len(LEVELS) + 1) for k in (None,) + LEVELS}),
)
#: The polish of a front already found (`polish_part`): from the merged parts' members, carry the
#: efficient gaits up the last percent below the ceiling, and refine the upper rungs, at the small step.
POLISH_WAVES = (
    (0.005, {_climb(0.95, 0.9999, 25): 0.4, **{(k,): 0.6 / 6 for k in (0.9, 0.95, 0.98, 0.99, 0.995, 0.9985)}}),
)
POPSIZE = 24
RANDOM_START = 2000  # genomes of the random first population
DEFAULT_BUDGET = 250_000
FRONTS = (("paper", 1.0), ("paper", 2.0), ("gibbon", 1.0))
#: Efficiency of the paper's showcase brachiator (figure 2: 160 m at 0.26 m/J), to compare the fronts with.
SHOWCASE = (160.0, 0.26)


def name_of(body: str, torque_max: float) -> str:
    t = f"{torque_max:g}"
    return f"torque_max_{t}" if body == "paper" else f"{body}_torque_max_{t}"


@dataclass(frozen=True)
class Objective:
    """Minimised by CMA-ES: ``distance`` (−D/ceiling, efficiency breaking ties) or ε-constraint at `level`
    (`brachiate.evolve.algorithms.eps_constraint_fitness`, the objective of the `epscma` algorithm)."""

    level: float | None  # fraction of the ceiling; None: distance alone

    @property
    def tag(self) -> str:
        return "distance" if self.level is None else f"eps>={self.level:g}"

    def __call__(self, d: np.ndarray, e: np.ndarray, ceiling: float) -> np.ndarray:
        kind = ("distance", None) if self.level is None else ("level", self.level)
        return eps_constraint_fitness(kind, d, e, ceiling)


def _cma(x0, sigma0, seed: int) -> cma.CMAEvolutionStrategy:
    rng = np.random.default_rng(seed)
    opts = {
        "bounds": [0.0, 1.0],
        "popsize": POPSIZE,
        "seed": np.nan,  # the draws come from `randn` below, this run's own generator
        "randn": lambda n, d: rng.standard_normal((n, d)),
        "verbose": -9,
        "tolfun": 1e-11,
        "tolx": 1e-9,
        "tolflatfitness": 20,
    }
    return cma.CMAEvolutionStrategy(np.clip(x0, 0.0, 1.0), sigma0, opts)


@dataclass
class _Search:
    """One search's state: its body, bounds and archive, and what it has spent."""

    body: object
    settings: Settings
    bounds: GenomeBounds
    seed: int
    log: object
    archive: Archive = field(default_factory=Archive)
    evaluations: int = 0
    rejected: int = 0
    t0: float = field(default_factory=time.perf_counter)

    @property
    def ceiling(self) -> float:
        return indicators.distance_ceiling(self.body, self.settings)

    def evaluate(self, X: np.ndarray) -> dict:
        self.evaluations += len(X)
        return brachiate.evaluate(X, body=self.body, settings=self.settings)

    def to_genome(self, U) -> np.ndarray:
        lo, hi = self.bounds.lower, self.bounds.upper
        return np.clip(lo + np.asarray(U, float) * (hi - lo), lo, hi)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        lo, hi = self.bounds.lower, self.bounds.upper
        return (x - lo) / np.where(hi > lo, hi - lo, 1.0)


def _first_archive(s: _Search, start) -> None:
    """The archive's first members: a random population, or the `start` genomes of a polish; confirmed."""
    if start is None:
        root = np.random.SeedSequence(s.seed)
        X = random_population(np.random.default_rng(root.spawn(1)[0]), RANDOM_START, s.bounds)
        s.archive.add(X, s.evaluate(X), "random")
    else:
        X, m, method = start
        if not ((X >= s.bounds.lower) & (X <= s.bounds.upper)).all():
            raise ValueError("a start genome lies outside the search bounds")
        s.archive.add(X, m, "start")
        s.archive.method[-len(s.archive.method):] = np.asarray(method, dtype=object)[np.asarray(m["distance"]) > 0]
    s.rejected += s.archive.confirm_front(s.body, s.settings)
    s.log(f"  {'random start' if start is None else 'start'}: {len(X)} genomes, front {s.archive.front().size}")


def _chains(chains: dict, left: int) -> list[dict]:
    """A wave's chains as runs: each its levels, the one it is at, and its share of the budget a level."""
    return [{"levels": levels, "at": 0, "k": k, "per": int(left * share) // len(levels), "spent": 0,
             "restarts": 0, "es": None} for k, (levels, share) in enumerate(chains.items())]


def _restart(s: _Search, r: dict, w: int, sigma0: float) -> None:
    """A new CMA-ES for the run `r`: a chain's next level starts from the archive's best for the level
    before it; a restart, and the chain's first level, from this level's own best."""
    a, f = s.archive, s.archive.front()
    first = r["es"] is None and r["at"] > 0
    goal = Objective(r["levels"][r["at"] - 1]) if first else r["obj"]
    score = goal(a.m["distance"][f], a.m["efficiency"][f], s.ceiling)
    i = f[np.lexsort((f, score))[0]]
    key = (w, r["k"], r["at"], r["restarts"])
    r["es"] = _cma(s.to_unit(a.X[i]), sigma0, int(np.random.SeedSequence(s.seed, spawn_key=key).generate_state(1)[0]))
    r["restarts"] += 1


def _generation(s: _Search, active: list[dict], w: int, sigma0: float) -> None:
    """One generation of every active run, in lockstep: each asks, all are simulated in one batch, each is
    told its objective, and everything simulated goes in the archive."""
    batch = []
    for r in active:
        r["obj"] = Objective(r["levels"][r["at"]])
        if r["es"] is None or r["es"].stop():
            _restart(s, r, w, sigma0)
        r["U"] = np.asarray(r["es"].ask())
        batch.append(s.to_genome(r["U"]))
    mb = s.evaluate(np.vstack(batch))
    at = 0
    for r, Xr in zip(active, batch, strict=True):
        n = len(Xr)
        f = r["obj"](mb["distance"][at:at + n], mb["efficiency"][at:at + n], s.ceiling)
        r["es"].tell(list(r["U"]), list(f))
        s.archive.add(Xr, {k: v[at:at + n] for k, v in mb.items()}, f"{r['obj'].tag} w{w}")
        r["spent"] += n
        at += n
    s.archive.prune()


def _wave(s: _Search, w: int, sigma0: float, chains: dict, left: int) -> None:
    """Wave `w`: its chains until each has spent its share, then the archive's front confirmed."""
    runs = _chains(chains, left)
    while True:
        for r in runs:  # a chain whose level is spent moves on to its next level
            if r["spent"] >= r["per"] and r["at"] + 1 < len(r["levels"]):
                r.update(at=r["at"] + 1, spent=0, es=None)
        active = [r for r in runs if r["spent"] < r["per"]]
        if not active:
            break
        _generation(s, active, w, sigma0)
    s.rejected += s.archive.confirm_front(s.body, s.settings)
    s.archive.prune()
    f = s.archive.front()
    fd, fe = s.archive.m["distance"][f], s.archive.m["efficiency"][f]
    best = ", ".join(f"η {fe[fd >= q * s.ceiling].max():.3f} at D >= {q:g} C" for q in (0.6, 0.95, 0.99, 0.9975)
                     if (fd >= q * s.ceiling).any())
    s.log(f"  wave {w}: {s.evaluations} simulated, {time.perf_counter() - s.t0:.0f} s, front {f.size}, "
          f"longest {fd.max():.3f} m, {best}, rejected so far {s.rejected}; "
          + ", ".join(f"{r['obj'].tag} x{r['restarts']}" for r in runs))  # the restarts of each chain


def search(body_name: str, torque_max: float, budget: int, seed: int, log=print, *, start=None,
           waves=WAVES) -> dict:
    """One front: the search above; returns what write_front and the summary need.

    With `start` (genomes, their measures and methods: members of other parts, inside these bounds) the
    archive starts from them instead of a random population: a polish (`polish_part`, POLISH_WAVES)."""
    s = _Search(body=get_body(body_name), settings=Settings(), bounds=GenomeBounds(torque_max=torque_max),
                seed=seed, log=log)
    np.random.seed(seed % 2**32)  # anything in cma still drawing from numpy's global generator
    _first_archive(s, start)
    left = budget - s.evaluations
    for w, (sigma0, chains) in enumerate(waves):
        _wave(s, w, sigma0, chains, left)
    return {
        **s.archive.confirmed_front(),
        "evaluations": s.evaluations,
        "rejected": s.rejected,
        "wall_s": time.perf_counter() - s.t0,
        "body": s.body,
        "settings": s.settings,
        "bounds": s.bounds,
        "ceiling": s.ceiling,
    }


def summary(d, e, complete, ceiling) -> dict:
    d, e, complete = np.asarray(d, float), np.asarray(e, float), np.asarray(complete, bool)

    def best_eff(at_least):
        s = d >= at_least
        return float(e[s].max()) if s.any() else None

    def longest(min_eff):
        s = complete & (e >= min_eff)
        return float(d[s].max()) if s.any() else None

    showcase = bool(np.any((d >= SHOWCASE[0]) & (e >= SHOWCASE[1]) & ((d > SHOWCASE[0]) | (e > SHOWCASE[1]))))
    return {
        "size": int(d.size),
        "complete": int(complete.sum()),
        "longest_complete": longest(0.0),
        "longest_complete_eff_0.5": longest(0.5),
        "efficiency_of_longest_complete": float(e[complete][np.argmax(d[complete])]) if complete.any() else None,
        "best_efficiency_d100": best_eff(100.0),
        "best_efficiency_d160": best_eff(160.0),
        "best_efficiency_d163": best_eff(163.0),
        "best_efficiency_d164": best_eff(164.0),
        "best_efficiency_d_0.99_ceiling": best_eff(0.99 * ceiling),
        "dominates_showcase": showcase,
        "hypervolume": indicators.hypervolume(d, e, ceiling),
    }


def _schedule(waves=WAVES) -> dict:
    """What, besides the seed and budget, decides a search's result: stored with every part to check reuse."""
    return {
        "levels": list(LEVELS),
        "waves": [{"sigma0": sg, "chains": [{"levels": ["distance" if x is None else x for x in lv], "share": v}
                                            for lv, v in ch.items()]} for sg, ch in waves],
        "popsize": POPSIZE,
        "random_start": RANDOM_START,
    }


def _versions() -> dict:
    return {"brachiate": brachiate.__version__, "cma": cma.__version__, "moocore": moocore.__version__,
            "numpy": np.__version__}


def search_part(body: str, torque_max: float, budget: int, seed: int, out: Path, reuse: bool) -> dict:
    """One seed's confirmed front, as results/fronts/seeds/<name>_seed<seed>.parquet (+ .json: wall time, rejects).

    With `reuse`, a part already there is read instead of searched again, if it was made with this budget
    and schedule (else it is an error: remove it or leave out --reuse).
    """
    name = name_of(body, torque_max)
    path = out / "seeds" / f"{name}_seed{seed}.parquet"
    side = path.with_suffix(".json")
    want = {"seed": seed, "budget": budget, **_schedule()}
    if reuse and path.exists():
        f = load_front(path)
        got = {k: f.metadata.get(k) for k in want}
        if json.loads(json.dumps(got)) != json.loads(json.dumps(want)):
            raise SystemExit(f"{path}: made with another budget or schedule; remove it or leave out --reuse")
        print(f"  seed {seed}: reused {path.name} ({len(f)} members)", flush=True)
        return _part_of(path, json.loads(side.read_text()))
    print(f"  seed {seed}:", flush=True)
    r = search(body, torque_max, budget, seed, log=lambda s: print(s, flush=True))
    r["method"] = np.array([f"{m} s{seed}" for m in r["method"]], dtype=object)
    provenance = {**want, "evaluations": r["evaluations"], "rejected_at_dt_over_4": r["rejected"],
                  "versions": _versions()}
    write_front(path, r["X"], r["measures"], r["confirmed"], r["method"], torque_max=torque_max, body=r["body"],
                settings=r["settings"], bounds=r["bounds"], provenance=provenance)
    side.write_text(json.dumps({"evaluations": r["evaluations"], "rejected_at_dt_over_4": r["rejected"],
                                "wall_s": round(r["wall_s"], 1), "date": time.strftime("%Y-%m-%d"),
                                "commit": git_commit()}, indent=1) + "\n")
    return r


def _write_part(path: Path, r: dict, torque_max: float, provenance: dict, note: str) -> dict:
    provenance = {**provenance, "evaluations": int(r["evaluations"]), "rejected_at_dt_over_4": int(r["rejected"])}
    write_front(path, r["X"], r["measures"], r["confirmed"], r["method"], torque_max=torque_max, body=r["body"],
                settings=r["settings"], bounds=r["bounds"], provenance=provenance)
    path.with_suffix(".json").write_text(json.dumps(
        {"evaluations": r["evaluations"], "rejected_at_dt_over_4": r["rejected"], "wall_s": round(r["wall_s"], 1),
         "date": time.strftime("%Y-%m-%d"), "commit": git_commit(), "command": provenance["command"], "note": note},
        indent=1) + "\n")
    r["part"] = path.name
    return r


def optimiser_part(arm: str, budget: str, seed: int, out: Path) -> dict:
    """The confirmed archive front of one run of studies.optimisers (`--from-run ARM:BUDGET:SEED`), as the
    part seeds/<name>_<arm>_<budget>_seed<seed>.parquet: a run that found what the searches missed (NSGA-II at
    10x, seed 1, beat the first reference front) is part of the reference from then on."""
    from studies import optimisers

    population, generations = optimisers.parse_budget(budget)
    config = optimisers.run_config(arm, seed, population, generations)
    from brachiate.body import PRESETS

    body = next(k for k, b in PRESETS.items() if b == config.body)
    name = name_of(body, config.genome.torque_max)
    path = out / "seeds" / f"{name}_{arm}_{budget}_seed{seed}.parquet"
    print(f"{path.name}: {arm} at {budget} ({population} x {generations}), seed {seed}", flush=True)
    rec = Recorder()
    t0 = time.perf_counter()
    brachiate.evolve(config, evaluator=rec)
    X, m = rec.archive()
    archive = Archive()
    archive.add(X, {k: m[k] for k in MEASURES}, f"{arm} {budget} s{seed}")
    # not pruned to a few layers first: where more layers than that fail at dt/4 (a run's archive can hold
    # hundreds of step artefacts), a member the run's own front holds would be lost (studies.optimisers
    # confirms the whole archive the same way)
    rejected = archive.confirm_front(config.body, config.simulation)
    r = {**archive.confirmed_front(),
         "evaluations": int(sum(len(x) for x in rec.X)), "rejected": rejected, "wall_s": time.perf_counter() - t0,
         "body": config.body, "settings": config.simulation, "bounds": config.genome}
    command = f"python -m studies.fronts --from-run {arm}:{budget}:{seed}"
    note = (f"the confirmed front of every genome one studies.optimisers run simulated ({arm}, {budget}, "
            f"seed {seed}), made by `{command}`")
    _write_part(path, r, config.genome.torque_max, {"command": command, "arm": arm, "budget_name": budget,
                                                    "seed": seed, "versions": _versions()}, note)
    print(f"  {len(r['X'])} members, {rejected} rejected at dt/4, {r['wall_s']:.0f} s", flush=True)
    return r


def polish_part(body: str, torque_max: float, budget: int, seed: int, out: Path, front_args: str = "") -> dict:
    """A polish (`--polish SEED`): POLISH_WAVES from the non-dominated members of every stored part of this
    front (searches, optimiser runs, parts of a smaller bound), as seeds/<name>_polish_seed<seed>.parquet."""
    name = name_of(body, torque_max)
    path = out / "seeds" / f"{name}_polish_seed{seed}.parquet"
    parts = other_parts(body, torque_max, out, [path.name])
    if not parts:
        raise SystemExit(f"{name}: no stored part to polish (compute the front first)")
    X = np.vstack([p["X"] for p in parts])
    m = {k: np.concatenate([np.asarray(p["measures"][k]) for p in parts]) for k in MEASURES}
    method = np.concatenate([np.asarray(p["method"], dtype=object) for p in parts])
    keep = nondominated(m["distance"], m["efficiency"])
    print(f"{path.name}: from {int(keep.sum())} members of {len(parts)} parts, budget {budget}", flush=True)
    r = search(body, torque_max, budget, seed, log=lambda t: print(t, flush=True),
               start=(X[keep], {k: v[keep] for k, v in m.items()}, method[keep]), waves=POLISH_WAVES)
    r["method"] = np.array([x if x.startswith(("random", "start")) or " s" in x else f"{x} polish s{seed}"
                            for x in r["method"]], dtype=object)
    command = (f"python -m studies.fronts --body {body} --torque-max {torque_max:g}{front_args} --reuse "
               f"--polish {seed} --polish-budget {budget}")
    note = (f"a polish (POLISH_WAVES) from the {int(keep.sum())} non-dominated members of the parts "
            f"{', '.join(p['part'] for p in parts)}, made by `{command}`")
    return _write_part(path, r, torque_max, {"command": command, "seed": seed, "budget": budget,
                                             "from_parts": [p["part"] for p in parts],
                                             "polish_waves": _schedule(POLISH_WAVES)["waves"],
                                             "versions": _versions()}, note)


def _part_of(path: Path, info: dict) -> dict:
    """A stored part (another search's confirmed front) as `run_front` merges it."""
    f = load_front(path)
    conf = {k: f.columns[k] for k in CONFIRM_SCHEMA.names}
    return {"X": f.X, "measures": f.measures, "confirmed": conf, "method": f.columns["method"],
            "evaluations": info["evaluations"], "rejected": info["rejected_at_dt_over_4"], "wall_s": info["wall_s"],
            "body": f.body, "settings": f.settings, "bounds": f.bounds, "part": path.name,
            "ceiling": indicators.distance_ceiling(f.body, f.settings)}


def other_parts(body: str, torque_max: float, out: Path, searched: list[str]) -> list[dict]:
    """Every stored part of `body` inside these bounds that is not one of the seeds' searches (`searched`):
    an optimiser run's front (`optimiser_part`), a polish (`polish_part`), and the parts of a smaller torque
    bound (a genome within ±1 N·m lies within ±2 N·m: it is a member of that front's search space too)."""
    parts = []
    for t in sorted({1.0, 2.0, torque_max}):
        if t > torque_max:
            continue
        for path in sorted((out / "seeds").glob(f"{name_of(body, t)}_*.parquet")):
            if path.name in searched:
                continue
            f = load_front(path)
            if f.body != get_body(body) or f.settings != Settings():
                raise SystemExit(f"{path}: another body or settings than the front {name_of(body, torque_max)}")
            parts.append(_part_of(path, json.loads(path.with_suffix(".json").read_text())))
    return parts


def run_front(body: str, torque_max: float, budget: int, seeds: list[int], out: Path, reuse: bool = False) -> dict:
    """The front of every part merged: the non-dominated members of their union (all confirmed).

    The parts: each seed's search (`search_part`), and every other part stored for this body inside these
    bounds (`other_parts`)."""
    name = name_of(body, torque_max)
    print(f"{name}: body {body}, torques within ±{torque_max:g} N m, budget {budget} a seed, seeds {seeds}",
          flush=True)
    parts = [search_part(body, torque_max, budget, seed, out, reuse) for seed in seeds]
    searched = [f"{name}_seed{seed}.parquet" for seed in seeds]
    for p, part in zip(parts, searched, strict=True):  # a reused part is named already
        p.setdefault("part", part)
    extra = other_parts(body, torque_max, out, searched)
    for p in extra:
        print(f"  part {p['part']}: {len(p['X'])} members", flush=True)
    parts += extra
    X = np.vstack([p["X"] for p in parts])
    measures = {k: np.concatenate([np.asarray(p["measures"][k]) for p in parts]) for k in MEASURES}
    conf = {k: np.concatenate([np.asarray(p["confirmed"][k]) for p in parts]) for k in parts[0]["confirmed"]}
    method = np.concatenate([np.asarray(p["method"], dtype=object) for p in parts])
    keep = nondominated(measures["distance"], measures["efficiency"])
    seeds_arg = ",".join(str(s) for s in seeds)
    command = (f"python -m studies.fronts --body {body} --torque-max {torque_max:g} --budget {budget} "
               f"--seeds {seeds_arg}")
    provenance = {
        "command": command,
        "seeds": list(seeds),
        "parts": [p["part"] for p in parts],
        "budget": budget,
        "evaluations": int(sum(p["evaluations"] for p in parts)),
        "rejected_at_dt_over_4": int(sum(p["rejected"] for p in parts)),
        **_schedule(),
        "versions": _versions(),
    }
    r = parts[0]
    path = write_front(out / f"{name}.parquet", X[keep], {k: v[keep] for k, v in measures.items()},
                       {k: v[keep] for k, v in conf.items()}, method[keep], torque_max=torque_max, body=r["body"],
                       settings=r["settings"], bounds=r["bounds"], provenance=provenance)
    front = load_front(path)  # what was written reads back and validates
    c = front.columns
    info = {
        **provenance,
        "name": name,
        "body": body,
        "torque_max": torque_max,
        "ceiling": r["ceiling"],
        "wall_s": round(sum(p["wall_s"] for p in parts), 1),
        "wall_s_by_part": {p["part"]: round(p["wall_s"], 1) for p in parts},
        "evaluations_by_part": {p["part"]: int(p["evaluations"]) for p in parts},
        "machine": f"{platform.machine()}, {platform.system()}, Python {platform.python_version()}, "
                   f"{numba.get_num_threads()} threads",
        "commit": git_commit(),
        "date": time.strftime("%Y-%m-%d"),
        "summary": summary(c["distance"], c["efficiency"], c["complete"], r["ceiling"]),
        "summary_by_part": {p["part"]: summary(p["measures"]["distance"], p["measures"]["efficiency"],
                                               np.asarray(p["measures"]["stop_reason"]) == "complete", r["ceiling"])
                            for p in parts},
    }
    (out / f"{name}.json").write_text(json.dumps(info, indent=1) + "\n")
    print(json.dumps(info["summary"], indent=1), flush=True)
    write_readme(out)
    return info


def _fmt(v, digits=3):
    return "–" if v is None else f"{v:.{digits}f}"


def write_readme(out: Path) -> None:
    infos = [json.loads(p.read_text()) for p in sorted(out.glob("*.json")) if p.with_suffix(".parquet").exists()]
    lines = [
        "# Reference fronts",
        "",
        "Written by `studies/fronts` (what it does: its docstring and",
        "[docs/optimisers.md](../../docs/optimisers.md#reference-fronts)); read them with",
        "`brachiate.analysis.fronts.load_front`. Each `<name>.parquet` holds the confirmed non-dominated",
        "(distance, efficiency) members of one search: the 25 genes, every measure as in",
        "individuals.parquet, `torque_max`, `complete`, the dt/4 re-simulation (`confirm_*`, `confirmed`)",
        "and `method`, the objective and wave that found it; its metadata (`brachiate.front`) holds the",
        "body, settings, bounds and provenance. `<name>.json` holds the same provenance with the wall",
        "time and a summary. This page is rewritten from the .json files by every run.",
        "",
        "| front | command | budget | simulated | wall time | rejected at dt/4 | members (60-swing) |"
        " longest 60-swing [m] | its η [m/J] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for i in infos:
        s = i["summary"]
        lines.append(
            f"| `{i['name']}.parquet` | `{i['command']}` | {i['budget']} | {i['evaluations']} | {i['wall_s']:.0f} s |"
            f" {i['rejected_at_dt_over_4']} | {s['size']} ({s['complete']}) | {_fmt(s['longest_complete'])} |"
            f" {_fmt(s['efficiency_of_longest_complete'])} |"
        )
    lines += [
        "",
        "The budget is per seed; each seed is one search (studies/fronts, `search`), whose confirmed",
        "front is `seeds/<name>_seed<N>.parquet` (+ `.json`: its simulations, rejects and wall time); the",
        "reference front is the non-dominated set of the seeds' union. `--reuse` reads a seed's part",
        "instead of searching again when it was made with the same budget and schedule.",
        "",
        "Provenance:",
        "",
    ]
    for i in infos:
        lines.append(f"- `{i['name']}`: commit {i['commit']}, {i['date']}, {i['machine']}; "
                     f"{json.dumps(i['versions'])}; wall time by part {i.get('wall_s_by_part')} s, "
                     f"simulations by part {i.get('evaluations_by_part')}")
    lines += [
        "",
        "The parts, in the order to make them (the fronts above are then each one's last command with",
        "`--reuse`; every part is read back and merged, none searched again):",
        "",
        "| part | made by | simulations | wall time | members |",
        "| --- | --- | --- | --- | --- |",
    ]
    seed_cmd = {}
    for i in infos:
        for part in i.get("parts", []):
            seed_cmd.setdefault(part, i["command"])
    def order(q: Path):  # the searches, then the optimiser runs, then the polishes round by round
        command = json.loads(q.read_text()).get("command") or ""
        kind = 2 if "--polish" in command else 1 if "--from-run" in command else 0
        return kind, int(q.stem.rsplit("seed", 1)[1]) if kind == 2 else 0, q.stem

    parts = sorted((out / "seeds").glob("*.json"), key=order)
    for part in parts:
        info = json.loads(part.read_text())
        if not part.with_suffix(".parquet").exists():
            continue
        n = len(load_front(part.with_suffix(".parquet")))
        lines.append(f"| `{part.stem}` | `{info.get('command') or seed_cmd.get(part.stem + '.parquet', '–')}` |"
                     f" {info['evaluations']} | {info['wall_s']:.0f} s | {n} |")
    notes = []
    for part in sorted((out / "seeds").glob("*.json")):
        note = json.loads(part.read_text()).get("note")
        if note:
            notes.append(f"- `seeds/{part.stem}`: {note}")
    if notes:
        lines += ["", "Notes on the parts:", ""] + notes
    lines += [
        "",
        "The wall times are of a 2-core machine shared with other work; the fronts themselves do not",
        "depend on it (the same seed gives the same file).",
        "",
    ]
    (out / "README.md").write_text("\n".join(lines))


RANDOM_SEED = 2026  # the random first-generation population of the periodicity study
RANDOM_SIZE = 1000


def _corr(x, y) -> dict:
    from brachiate.analysis.stats import correlate

    c = correlate(x, y)
    return {"n": c.n, "excluded": c.excluded, "spearman": c.spearman, "spearman_p": c.spearman_p}


def _periodicity(p) -> dict:
    p = np.asarray(p, float)
    f = p[np.isfinite(p)]
    return {
        "n": int(p.size),
        "inf": int(np.isposinf(p).sum()),
        "median": float(np.median(f)) if f.size else None,
        "quartiles": [float(q) for q in np.percentile(f, [25, 75])] if f.size else None,
        "max": float(f.max()) if f.size else None,
    }


def _front_rows(c: dict, ceiling: float, random_p: np.ndarray) -> dict:
    """Periodicity along one front: overall, of its 60-swing members, at its three ends, and against D and η."""
    d, e, p, comp = c["distance"], c["efficiency"], c["periodicity"], c["complete"]
    knee_score = np.prod(normalise(d, e, ceiling), axis=1)  # the member dominating the largest rectangle from (0, 0)
    points = {}
    for label, i in (
        ("longest", int(np.lexsort((-e, -d))[0])),
        ("most_efficient_complete", int(np.flatnonzero(comp)[np.argmax(e[comp])]) if comp.any() else None),
        ("knee", int(np.argmax(knee_score))),
    ):
        if i is not None:
            points[label] = {"distance": float(d[i]), "efficiency": float(e[i]), "periodicity": float(p[i]),
                             "complete": bool(comp[i]),
                             "periodicity_rank": int((p > p[i]).sum()) + 1}
    med = _periodicity(p[comp])["median"]
    return {
        "members": int(d.size),
        "complete": int(comp.sum()),
        "periodicity_all": _periodicity(p),
        "periodicity_complete": _periodicity(p[comp]),
        "periodicity_not_complete": _periodicity(p[~comp]),
        "points": points,
        # along a front D and η are in opposite order, so these two are each other's negatives
        "spearman_complete_periodicity_distance": _corr(p[comp], d[comp]),
        "spearman_complete_periodicity_efficiency": _corr(p[comp], e[comp]),
        "spearman_complete_periodicity_knee_score": _corr(p[comp], knee_score[comp]),
        "random_movers_above_complete_median": float(np.mean(random_p > med)) if med is not None else None,
    }


def periodicity_study(out: Path, images: Path, doc: Path) -> dict:
    """The paper's claim at the front: periodicity of the stored fronts' members against a random population.

    Writes docs/images/front_periodicity.png (200 dpi) and .svg, and
    results/fronts/periodicity.json with the numbers quoted in docs/optimisers.md.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    bounds = GenomeBounds()
    Xr = random_population(np.random.default_rng(RANDOM_SEED), RANDOM_SIZE, bounds)
    mr = brachiate.evaluate(Xr)
    paper_ceiling = indicators.distance_ceiling("paper")
    pos = mr["distance"] > 0
    comp_r = mr["stop_reason"] == "complete"
    rows: dict = {
        "random": {
            "population": f"random_population(default_rng({RANDOM_SEED}), {RANDOM_SIZE}, GenomeBounds()), paper body",
            "movers": int(pos.sum()),
            "complete": int(comp_r.sum()),
            "periodicity_movers": _periodicity(mr["periodicity"][pos]),
            "periodicity_complete": _periodicity(mr["periodicity"][comp_r]),
            "spearman_movers_periodicity_distance": _corr(mr["periodicity"][pos], mr["distance"][pos]),
            "spearman_movers_periodicity_efficiency": _corr(mr["periodicity"][pos], mr["efficiency"][pos]),
            "longest": float(mr["distance"].max()),
            "most_efficient": float(mr["efficiency"][pos].max()),
        }
    }
    fronts = []
    for body, t in FRONTS:
        name = name_of(body, t)
        f = load_front(out / f"{name}.parquet")
        ceiling = indicators.distance_ceiling(f.body, f.settings)
        fronts.append((name, body, t, f.columns, ceiling))
        rows[name] = _front_rows(f.columns, ceiling, mr["periodicity"][pos])

    fig = Figure(figsize=(11, 4.8), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    style = {"torque_max_1": ("C0", "o"), "torque_max_2": ("C1", "s"), "gibbon_torque_max_1": ("C2", "^")}
    finite_p = np.concatenate([c["periodicity"] for *_, c, _ in fronts] + [mr["periodicity"][pos]])
    finite_p = finite_p[np.isfinite(finite_p)]
    ptop = finite_p.max() * 2.0
    finite_e = np.concatenate([c["efficiency"] for *_, c, _ in fronts] + [mr["efficiency"][pos]])
    etop = finite_e[np.isfinite(finite_e)].max() * 2.0

    def edge(v, top):
        v = np.asarray(v, float)
        return np.where(np.isposinf(v), top, v)

    label_r = f"random first generation (paper body, ±1 N·m): the {int(pos.sum())} of {RANDOM_SIZE} with D > 0"
    kw_r = {"s": 6, "color": "0.6", "zorder": 1}
    axes[0].scatter(mr["distance"][pos] / paper_ceiling, edge(mr["periodicity"][pos], ptop), label=label_r, **kw_r)
    axes[1].scatter(edge(mr["efficiency"][pos], etop), edge(mr["periodicity"][pos], ptop), **kw_r)
    for name, body, t, c, ceiling in fronts:
        color, marker = style[name]
        comp = c["complete"]
        label = f"front, {body} body, ±{t:g} N·m: {len(comp)} members, {int(comp.sum())} of 60 swings (filled)"
        for sel, fc in ((comp, color), (~comp, "none")):
            kw = {"s": 16, "marker": marker, "edgecolors": color, "facecolors": fc, "linewidths": 0.8, "zorder": 3}
            axes[0].scatter(c["distance"][sel] / ceiling, edge(c["periodicity"][sel], ptop),
                            label=label if fc != "none" else None, **kw)
            axes[1].scatter(edge(c["efficiency"][sel], etop), edge(c["periodicity"][sel], ptop), **kw)
    axes[0].set_xlabel("distance D / ceiling 2 L × 60 (164.4 m paper body, 110.4 m gibbon)")
    axes[1].set_xlabel("efficiency η [m/J] (log)")
    axes[1].set_xscale("log")
    axes[0].set_ylabel("periodicity P (log)")
    for ax in axes:
        ax.set_yscale("log")
        ax.grid(True, which="major", alpha=0.3)
    n_inf = int(sum(np.isposinf(c["periodicity"]).sum() for *_, c, _ in fronts) + np.isposinf(mr["periodicity"]).sum())
    e_inf = int(sum(np.isposinf(c["efficiency"]).sum() for *_, c, _ in fronts)
                + np.isposinf(mr["efficiency"][pos]).sum())
    axes[1].set_title(f"+∞ drawn at the edge: {n_inf} periodicities, {e_inf} efficiencies", fontsize=8)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Periodicity at the reference fronts and in a random first generation", fontsize=11)
    images.mkdir(parents=True, exist_ok=True)
    fig.savefig(images / "front_periodicity.png", dpi=200)
    fig.savefig(images / "front_periodicity.svg", metadata={"Date": None})
    (out / "periodicity.json").write_text(json.dumps(rows, indent=1) + "\n")
    print(json.dumps(rows, indent=1))
    write_section(doc, "front-periodicity", "\n" + periodicity_table(rows), missing="skip")
    return rows


def _p(s: dict | None) -> str:
    """A periodicity summary: median (quartiles), min–max."""
    if not s or not s.get("n"):
        return "–"
    q = s["quartiles"]
    return f"{s['median']:.3g} ({q[0]:.3g}–{q[1]:.3g}), max {s['max']:.4g}"


def _rho(c: dict) -> str:
    return "–" if c.get("spearman") is None else f"{c['spearman']:+.2f} (p = {c['spearman_p']:.1g}, n = {c['n']})"


def periodicity_table(rows: dict) -> str:
    """The table of docs/optimisers.md's "Periodicity at the front", from periodicity.json's rows."""
    names = [n for n in ("torque_max_1", "torque_max_2", "gibbon_torque_max_1") if n in rows]
    r = rows["random"]
    head = ["", "random first generation"] + [{"torque_max_1": "front ±1 N·m", "torque_max_2": "front ±2 N·m",
                                                "gibbon_torque_max_1": "gibbon front ±1 N·m"}[n] for n in names]

    def point(n, key):
        pt = rows[n]["points"].get(key)
        if pt is None:
            return "–"
        return (f"{pt['periodicity']:.3g} at {pt['distance']:.1f} m, {pt['efficiency']:.2f} m/J "
                f"({pt['periodicity_rank']} of {rows[n]['members']})")

    body = [
        ["brachiators (60-swing)", f"{r['movers']} with D > 0 ({r['complete']})"]
        + [f"{rows[n]['members']} ({rows[n]['complete']})" for n in names],
        ["P of the 60-swing ones: median (quartiles), max", _p(r["periodicity_complete"])]
        + [_p(rows[n]["periodicity_complete"]) for n in names],
        ["P of the others", _p(r["periodicity_movers"]) + " (all movers)"]
        + [_p(rows[n]["periodicity_not_complete"]) for n in names],
        ["Spearman ρ of P with D, 60-swing ones", _rho(r["spearman_movers_periodicity_distance"]) + " (all movers)"]
        + [_rho(rows[n]["spearman_complete_periodicity_distance"]) for n in names],
        ["P of the longest member (its rank)", f"longest {r['longest']:.1f} m"]
        + [point(n, "longest") for n in names],
        ["P of the most efficient 60-swing member (its rank)", f"most efficient {r['most_efficient']:.2f} m/J"]
        + [point(n, "most_efficient_complete") for n in names],
        ["random movers above the 60-swing members' median P", ""]
        + [f"{rows[n]['random_movers_above_complete_median']:.1%}" for n in names],
    ]
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return ("Written by `python -m studies.fronts --figure` from results/fronts/periodicity.json. Along a front "
            "D and η are in opposite order, so the ρ of P with η is the negative of the ρ with D.\n\n"
            + "\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m studies.fronts",
        description="Compute reference fronts of (distance, efficiency) inside the search bounds "
                    "(ε-constraint CMA-ES restarts, every member confirmed at dt/4) into results/fronts/, "
                    "or with --figure draw docs/images/front_periodicity.* from the stored fronts.",
    )
    p.add_argument("--torque-max", type=float, choices=(1.0, 2.0), help="torque bound [N m] (default: all fronts)")
    p.add_argument("--body", choices=("paper", "gibbon"), help="body preset (default: all fronts)")
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET,
                   help=f"simulations per seed (default {DEFAULT_BUDGET})")
    p.add_argument("--seeds", default="2026",
                   help="comma-separated seeds, one search each, their fronts merged (default 2026)")
    p.add_argument("--reuse", action="store_true",
                   help="read a seed's front from results/fronts/seeds/ when it is there (same budget and schedule)")
    p.add_argument("--out", type=Path, default=OUT, help="folder of the fronts (default results/fronts)")
    p.add_argument("--figure", action="store_true", help="draw the periodicity figure from the stored fronts and stop")
    p.add_argument("--from-run", action="append", default=[], metavar="ARM:BUDGET:SEED",
                   help="first store the confirmed front of this studies.optimisers run as a part (repeatable)")
    p.add_argument("--polish", type=int, metavar="SEED",
                   help="before merging, polish each front from its stored parts (POLISH_WAVES) with this seed")
    p.add_argument("--polish-budget", type=int, default=60_000, help="simulations of a polish (default 60000)")
    a = p.parse_args(argv)
    if a.figure:
        periodicity_study(a.out, IMAGES, DOCS / "optimisers.md")
        return 0
    least = RANDOM_START + 40 * POPSIZE * sum(len(lv) for _, ch in WAVES for lv in ch)
    if a.budget < least:
        p.error(f"--budget must be at least {least}")
    todo = [(b, t) for b, t in FRONTS if (a.body in (None, b)) and (a.torque_max in (None, t))]
    if not todo:
        todo = [(a.body or "paper", a.torque_max or 1.0)]
    try:
        seeds = [int(x) for x in a.seeds.split(",")]
    except ValueError:
        p.error(f"--seeds must be comma-separated integers, got {a.seeds!r}")
    if len(set(seeds)) != len(seeds) or any(x < 0 for x in seeds):
        p.error("--seeds must be distinct integers >= 0")
    runs_ = []
    for spec in a.from_run:
        arm, _, rest = spec.partition(":")
        budget, _, seed = rest.partition(":")
        if not (arm and budget and seed.isdigit()):
            p.error(f"--from-run must be ARM:BUDGET:SEED (nsga2:10x:1, say), got {spec!r}")
        runs_.append((arm, budget, int(seed)))
    if a.polish is not None and a.polish_budget < 2000:
        p.error("--polish-budget must be at least 2000")
    for arm, budget, seed in runs_:
        optimiser_part(arm, budget, seed, a.out)
    for body, t in todo:
        if a.polish is not None:
            front_args = (f" --budget {a.budget}" if a.budget != DEFAULT_BUDGET else "") + f" --seeds {a.seeds}"
            polish_part(body, t, a.polish_budget, a.polish, a.out, front_args)
        run_front(body, t, a.budget, seeds, a.out, a.reuse)
    return 0


if __name__ == "__main__":
    sys.exit(main())
