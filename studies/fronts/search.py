"""One search of a reference front: ε-constraint CMA-ES restarts in waves on one archive (the package's
docstring says how)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cma
import numpy as np

import brachiate
from brachiate.analysis import indicators
from brachiate.analysis.archive import Archive
from brachiate.body import get_body
from brachiate.evolution.algorithms import eps_constraint_fitness
from brachiate.genome import GenomeBounds, random_population
from brachiate.simulation import Settings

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
#: The search of the short gaits (`short_part`): the ε ladder below the first rung of LEVELS, where the other
#: searches only passed on their way up. Each rung maximises η at D >= the rung; a rung's optimum is a front
#: member only where it beats the efficiency of every longer gait (about 9 m/J up to the ceiling).
SHORT_LEVELS = (0.02, 0.035, 0.05, 0.065, 0.08, 0.1, 0.12, 0.14)
#: wave 0 explores each rung from the random start at the large step; wave 1 refines it at the small one.
SHORT_WAVES = (
    (0.3, {(k,): 0.5 / len(SHORT_LEVELS) for k in SHORT_LEVELS}),
    (0.005, {(k,): 0.5 / len(SHORT_LEVELS) for k in SHORT_LEVELS}),
)
POPSIZE = 24
RANDOM_START = 2000  # genomes of the random first population
DEFAULT_BUDGET = 250_000
@dataclass(frozen=True)
class Objective:
    """Minimised by CMA-ES: ``distance`` (−D/ceiling, efficiency breaking ties) or ε-constraint at `level`
    (`brachiate.evolution.algorithms.eps_constraint_fitness`, the objective of the `epscma` algorithm)."""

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

def _schedule(waves=WAVES) -> dict:
    """What, besides the seed and budget, decides a search's result: stored with every part to check reuse."""
    return {
        "levels": list(LEVELS),
        "waves": [{"sigma0": sg, "chains": [{"levels": ["distance" if x is None else x for x in lv], "share": v}
                                            for lv, v in ch.items()]} for sg, ch in waves],
        "popsize": POPSIZE,
        "random_start": RANDOM_START,
    }
