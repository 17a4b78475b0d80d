"""One generation after another: the paper's algorithm, random search and pymoo's NSGA-II.

All three work on the same `BrachiationProblem`, start from the same first
population for a given seed (the paper's smooth random walks, docs/model.md, Evolution) and
spend the same budget: the first population, then ``population - 2``
evaluations a generation.

- ``paper`` (Timm & Lipson): the breeding pool of fronts 1 and 2 plus the
  stable-brachiator rule; the two elites copied unchanged (not evaluated
  again); ``population - 2`` children by crossover (and mutation, if set) of
  two distinct parents drawn uniformly from the pool.
- ``random``: the same two elites, and ``population - 2`` fresh draws from
  the first-population distribution: what selection and crossover buy over
  sampling.
- ``nsga2``: pymoo's NSGA-II (rank and crowding survival, binary tournament,
  SBX, polynomial mutation), ``population - 2`` offspring a generation.

Randomness: generation g draws from its own generator,
``SeedSequence(seed, spawn_key=(g,))``, so a generation can be redone from
the state of the one before it, and the generator state saved in a
checkpoint is plain data.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..genome import GenomeBounds, random_population
from . import pymoo_adapter
from .config import EvolveConfig
from .operators import crossover, mutate
from .problem import MEASURES, BrachiationProblem, selected_efficiency
from .selection import breeding_pool, elites, tournament

N_ELITES = 2
#: The algorithms that pymoo runs (no elites of the paper's kind; every survivor may mate).
PYMOO = ("nsga2", "smsemoa", "agemoea2")


def generation_rng(seed: int, generation: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(generation,))))


def rng_state(seed: int, generation: int) -> dict:
    """The JSON form of generation `generation`'s generator, as a checkpoint stores it."""
    return {
        "seed_sequence": {"entropy": seed, "spawn_key": [generation]},
        "bit_generator": generation_rng(seed, generation).bit_generator.state,
    }


@dataclass
class Population:
    """One generation: genes, measures, and how it was made and selected (column arrays)."""

    X: np.ndarray
    measures: dict[str, np.ndarray]
    origin: np.ndarray  # "random" | "elite" | "child" | "offspring" | "survivor"
    parent_a: np.ndarray
    parent_b: np.ndarray
    born: np.ndarray  # the generation in which this genome was evaluated
    rank: np.ndarray = field(default=None)
    in_pool: np.ndarray = field(default=None)
    elite: np.ndarray = field(default=None)
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # algorithm state, e.g. NSGA-II crowding

    def __len__(self) -> int:
        return len(self.X)


def _select(pop: Population, config: EvolveConfig) -> Population:
    m = pop.measures
    complete = m["stop_reason"] == "complete"
    sel = config.selection
    e = selected_efficiency(m, sel.energy)
    pop.in_pool, pop.rank = breeding_pool(m["distance"], e, complete, fronts=sel.fronts, rule=sel.stable_rule)
    pop.elite = np.zeros(len(pop), dtype=bool)
    if config.algorithm in PYMOO:
        pop.in_pool = np.ones(len(pop), dtype=bool)  # every survivor may win a tournament
    else:
        pop.elite[list(elites(m["distance"], e))] = True
    return pop


def _take(measures: dict[str, np.ndarray], idx) -> dict[str, np.ndarray]:
    return {k: v[idx] for k, v in measures.items()}


def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([p[k] for p in parts]) for k in MEASURES}


class Algorithm:
    """The interface the run loop drives: a first generation, then one generation from the last."""

    def __init__(self, config: EvolveConfig, problem: BrachiationProblem) -> None:
        self.config = config
        self.problem = problem

    def first(self, rng: np.random.Generator) -> Population:
        n = self.config.population
        X = random_population(rng, n, self.config.genome)
        m = _trim(self.problem.measure(X))
        pop = Population(
            X=X,
            measures=m,
            origin=np.array(["random"] * n, dtype=object),
            parent_a=np.full(n, -1),
            parent_b=np.full(n, -1),
            born=np.zeros(n, dtype=np.int64),
        )
        return _select(pop, self.config)

    def next(self, prev: Population, generation: int, rng: np.random.Generator) -> Population:
        raise NotImplementedError

    def restore(self, pop: Population, generation: int) -> None:
        """Take up the run after `generation`, whose population is `pop` (on resume)."""


def _trim(m: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: m[k] for k in MEASURES}


class PaperAlgorithm(Algorithm):
    """Timm & Lipson's selection with crossover (and, optionally, mutation)."""

    def children(self, prev: Population, n: int, rng: np.random.Generator):
        a, b = self.parents(prev, n, rng)
        X = crossover(self.config.crossover.kind, prev.X[a], prev.X[b], rng)
        mut = self.config.mutation
        bounds: GenomeBounds = self.config.genome
        X = mutate(mut.kind, X, bounds.lower, bounds.upper, rng, rate=mut.rate, scale=mut.scale)
        return X, a, b, "child"

    def next(self, prev: Population, generation: int, rng: np.random.Generator) -> Population:
        keep = np.array(elites(prev.measures["distance"], prev.measures["efficiency"]))
        n_new = self.config.population - keep.size
        X_new, a, b, origin = self.children(prev, n_new, rng)
        m_new = _trim(self.problem.measure(X_new))
        pop = Population(
            X=np.vstack([prev.X[keep], X_new]),
            measures=_concat([_take(prev.measures, keep), m_new]),
            origin=np.array(["elite"] * keep.size + [origin] * n_new, dtype=object),
            parent_a=np.concatenate([keep, a]),
            parent_b=np.concatenate([np.full(keep.size, -1), b]),
            born=np.concatenate([prev.born[keep], np.full(n_new, generation)]),
        )
        return _select(pop, self.config)


    def parents(self, prev: Population, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Two distinct parents per child from the pool (one twice only if the pool has one member).

        ``uniform`` draws each uniformly; ``tournament`` takes the best front
        of `tournament_size` uniform draws. With ``stable_rule = reserve``,
        the first round(reserve_share × n) children take their first parent
        from the 60-swing brachiators, whenever there is one.
        """
        sel = self.config.selection
        pool = np.flatnonzero(prev.in_pool)
        if sel.parents == "tournament":
            a = tournament(pool, prev.rank, sel.tournament_size, n, rng)
        else:
            a = pool[rng.integers(0, pool.size, size=n)]
        stable = np.flatnonzero(prev.measures["stop_reason"] == "complete")
        if sel.stable_rule == "reserve" and stable.size:
            m = int(round(sel.reserve_share * n))
            a[:m] = stable[rng.integers(0, stable.size, size=m)]
        if pool.size < 2:
            return a, a.copy()
        if sel.parents == "tournament":
            return a, tournament(pool, prev.rank, sel.tournament_size, n, rng, exclude=a)
        # the second parent: uniform over the pool without the first (a reserved first parent is in the pool:
        # every 60-swing brachiator is, under the reserve rule)
        j = rng.integers(0, pool.size - 1, size=n)
        pos_a = np.searchsorted(pool, a)
        return a, pool[np.where(j >= pos_a, j + 1, j)]


class RandomSearch(PaperAlgorithm):
    """The paper's two elites, and fresh random brachiators for the rest."""

    def children(self, prev: Population, n: int, rng: np.random.Generator):
        X = random_population(rng, n, self.config.genome)
        return X, np.full(n, -1), np.full(n, -1), "random"


class PymooAlgorithm(Algorithm):
    """A pymoo algorithm driven one generation at a time (ask and tell, through `pymoo_adapter`).

    Subclasses name the algorithm (`NAME`, the prefix of its checkpoint
    columns), build it (`_make`), and list the individual attributes its
    mating or survival reads (`STATE`), which the checkpoint keeps.
    """

    NAME = ""
    STATE: tuple[str, ...] = ("rank", "crowding")

    def _make(self, X0: np.ndarray, crossover, mutation):
        raise NotImplementedError

    def _algorithm(self, X0: np.ndarray):
        from pymoo.operators.crossover.sbx import SBX
        from pymoo.operators.mutation.pm import PM

        s = self.config.nsga2
        algo = self._make(X0, SBX(prob=s.crossover_prob, eta=s.crossover_eta), PM(eta=s.mutation_eta))
        return pymoo_adapter.setup(algo, self.problem)

    def first(self, rng: np.random.Generator) -> Population:
        self.algo = self._algorithm(random_population(rng, self.config.population, self.config.genome))
        pymoo_adapter.step(self.algo, self.problem, rng, 0)
        return self._population(0)

    def next(self, prev: Population, generation: int, rng: np.random.Generator) -> Population:
        pymoo_adapter.step(self.algo, self.problem, rng, generation)
        return self._population(generation)

    def _population(self, generation: int) -> Population:
        p = self.algo.pop
        born = np.asarray(p.get("born"), dtype=np.int64)
        n = len(p)
        extra = {}
        for attr in self.STATE:
            v = p.get(attr)
            if v is not None and all(x is not None for x in v):
                extra[f"{self.NAME}_{attr}"] = np.asarray(v, dtype=np.int64 if attr == "rank" else float)
        pop = Population(
            X=np.asarray(p.get("X"), dtype=float),
            measures={k: np.asarray(p.get(k)) for k in MEASURES},
            origin=np.where(born == generation, "offspring", "survivor").astype(object),
            parent_a=np.full(n, -1),
            parent_b=np.full(n, -1),
            born=born,
            extra=extra,
        )
        pop.measures["stop_reason"] = pop.measures["stop_reason"].astype(object)
        return _select(pop, self.config)

    def restore(self, pop: Population, generation: int) -> None:
        self.algo = self._algorithm(pop.X)
        attributes = {**{k: pop.measures[k] for k in MEASURES}, "born": pop.born}
        for attr in self.STATE:
            if f"{self.NAME}_{attr}" in pop.extra:
                attributes[attr] = pop.extra[f"{self.NAME}_{attr}"]
        pymoo_adapter.restore(self.algo, self.problem, X=pop.X, F=self.problem.objectives(pop.measures),
                              attributes=attributes, measures=MEASURES, generation=generation,
                              evaluations=self.problem.evaluations)


class NSGA2Algorithm(PymooAlgorithm):
    """pymoo's NSGA-II: rank and crowding survival, binary tournaments, SBX, polynomial mutation."""

    NAME = "nsga2"

    def _make(self, X0, crossover, mutation):
        from pymoo.algorithms.moo.nsga2 import NSGA2

        return NSGA2(pop_size=self.config.population, n_offsprings=self.config.population - N_ELITES,
                     sampling=X0, crossover=crossover, mutation=mutation, eliminate_duplicates=True)


class SMSEMOAAlgorithm(PymooAlgorithm):
    """pymoo's SMS-EMOA: survival by least hypervolume contribution, on the normalised objectives."""

    NAME = "smsemoa"
    STATE = ("rank",)

    def _make(self, X0, crossover, mutation):
        from pymoo.algorithms.moo.sms import SMSEMOA

        return SMSEMOA(pop_size=self.config.population, n_offsprings=self.config.population - N_ELITES,
                       sampling=X0, crossover=crossover, mutation=mutation, eliminate_duplicates=True)


class AGEMOEA2Algorithm(PymooAlgorithm):
    """pymoo's AGE-MOEA-II: survival by the front's estimated geometry, on the normalised objectives."""

    NAME = "agemoea2"

    def _make(self, X0, crossover, mutation):
        from pymoo.algorithms.moo.age2 import AGEMOEA2

        return AGEMOEA2(pop_size=self.config.population, n_offsprings=self.config.population - N_ELITES,
                        sampling=X0, crossover=crossover, mutation=mutation, eliminate_duplicates=True)


def make_algorithm(config: EvolveConfig, problem: BrachiationProblem) -> Algorithm:
    return ALGORITHM_CLASSES[config.algorithm](config, problem)


#: Every algorithm by its config name.
ALGORITHM_CLASSES = {"paper": PaperAlgorithm, "random": RandomSearch, "nsga2": NSGA2Algorithm,
                     "smsemoa": SMSEMOAAlgorithm, "agemoea2": AGEMOEA2Algorithm}
#: The algorithms that see the normalised objectives (distance / ceiling, η / (η + 1 m/J)): their
#: hypervolume contributions or normalisation must not see the 1e6 m/J that stands in for +inf.
NORMALISED = ("smsemoa", "agemoea2")
