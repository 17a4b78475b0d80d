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
  SBX, polynomial mutation), ``population - 2`` offspring a generation;
  ``smsemoa``, ``agemoea2`` and ``moead`` (pymoo's MOEA/D, its batch form
  `ParallelMOEAD`, Tchebycheff decomposition) likewise, on the normalised objectives.
- ``epscma``: ε-constraint CMA-ES restarts (`cma`): one CMA-ES at a time, first
  maximising distance, then climbing a ladder of distance levels, maximising
  efficiency subject to D >= each level (docs/optimisers.md, Algorithms).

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
from .problem import MEASURES, BrachiationProblem, normalise, selected_efficiency
from .selection import breeding_pool, elites, front_ranks, tournament

N_ELITES = 2
#: The algorithms that pymoo runs (no elites of the paper's kind; every survivor may mate).
PYMOO = ("nsga2", "smsemoa", "agemoea2", "moead")
#: The algorithms whose population is what survives (no elites of the paper's kind, no breeding pool).
SURVIVING = PYMOO + ("epscma",)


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
    #: algorithm state that is not a column (JSON data, e.g. MOEA/D's ideal point); the checkpoint keeps it
    state: dict | None = None

    def __len__(self) -> int:
        return len(self.X)


def _select(pop: Population, config: EvolveConfig) -> Population:
    m = pop.measures
    complete = m["stop_reason"] == "complete"
    sel = config.selection
    e = selected_efficiency(m, sel.energy)
    pop.in_pool, pop.rank = breeding_pool(m["distance"], e, complete, fronts=sel.fronts, rule=sel.stable_rule)
    pop.elite = np.zeros(len(pop), dtype=bool)
    if config.algorithm in SURVIVING:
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

    def restore(self, pop: Population, generation: int, history: list[Population] | None = None) -> None:
        """Take up the run after `generation`, whose population is `pop` (on resume); `history` holds every
        generation's population 0..generation (their `state` included), for an algorithm that rebuilds its
        state from them."""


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
            state=self._state(),
        )
        pop.measures["stop_reason"] = pop.measures["stop_reason"].astype(object)
        return _select(pop, self.config)

    def _state(self) -> dict | None:
        """Algorithm state beyond the population's columns (JSON data), kept in the checkpoint."""
        return None

    def _set_state(self, state: dict | None) -> dict:
        """The attributes of the pymoo algorithm that `state` restores."""
        return {}

    def restore(self, pop: Population, generation: int, history: list[Population] | None = None) -> None:
        self.algo = self._algorithm(pop.X)
        attributes = {**{k: pop.measures[k] for k in MEASURES}, "born": pop.born}
        for attr in self.STATE:
            if f"{self.NAME}_{attr}" in pop.extra:
                attributes[attr] = pop.extra[f"{self.NAME}_{attr}"]
        pymoo_adapter.restore(self.algo, self.problem, X=pop.X, F=self.problem.objectives(pop.measures),
                              attributes=attributes, measures=MEASURES, generation=generation,
                              evaluations=self.problem.evaluations, algorithm_attributes=self._set_state(pop.state))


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
        from .pymoo_adapter import agemoea2

        return agemoea2()(pop_size=self.config.population, n_offsprings=self.config.population - N_ELITES,
                        sampling=X0, crossover=crossover, mutation=mutation, eliminate_duplicates=True)


class MOEADAlgorithm(PymooAlgorithm):
    """pymoo's MOEA/D (Zhang & Li 2007) in its batch form, `ParallelMOEAD`: one subproblem per member (uniform
    weights), Tchebycheff decomposition, mating within 20 neighbours, on the normalised objectives.

    ``population - 2`` subproblems, drawn at random, get one offspring a generation. Its ideal point (the
    best of each objective ever evaluated, survivor or not) is its one state beyond the population.
    """

    NAME = "moead"
    STATE = ()

    def _make(self, X0, crossover, mutation):
        from pymoo.algorithms.moo.moead import ParallelMOEAD
        from pymoo.util.ref_dirs import get_reference_directions

        n = self.config.population
        ref_dirs = get_reference_directions("uniform", 2, n_partitions=n - 1)
        return ParallelMOEAD(ref_dirs, n_neighbors=min(20, n), n_offsprings=n - N_ELITES, sampling=X0,
                             crossover=crossover, mutation=mutation)

    def _state(self) -> dict | None:
        return {"moead_ideal": [float(v) for v in self.algo.ideal]}

    def _set_state(self, state: dict | None) -> dict:
        if not state or "moead_ideal" not in state:
            raise ValueError("a moead checkpoint must hold its ideal point (moead_ideal)")
        return {"ideal": np.asarray(state["moead_ideal"], dtype=float)}


class _Normal:
    """cma's ``randn``: standard normal draws from the generator of the generation being run (set each
    generation), so that CMA-ES draws nothing from numpy's global generator."""

    rng: np.random.Generator | None = None

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


def eps_constraint_fitness(objective: tuple[str, float | None], distance, efficiency, ceiling: float, *,
                           penalty: np.ndarray | None = None) -> np.ndarray:
    """The ε-constraint objective CMA-ES minimises, for `objective` = (kind, level); u = the normalised
    efficiency η/(η+1) of `normalise`:

    - ``("distance", _)``: −D/ceiling − 10⁻³ u (efficiency breaks ties);
    - ``("product", _)``: −max(D, 0)/ceiling × u;
    - ``("level", q)``: maximise u subject to D >= q × ceiling: −u where it holds, else
      1 + (q × ceiling − D)/ceiling, below every feasible genome by its shortfall.

    `penalty` (per genome, >= 0) is added to every kind, and a penalised genome is never feasible (the
    60-swing constraint of ``epscma.constraint = "complete"``). `EpsCMAAlgorithm.fitness` and the searches of
    the reference fronts (studies/fronts) both call this function.
    """
    kind, level = objective
    c = ceiling
    d = np.nan_to_num(np.asarray(distance, float))
    u = np.nan_to_num(normalise(d, efficiency, c)[:, 1])
    penalty = np.zeros(len(d)) if penalty is None else np.asarray(penalty, float)
    if kind == "distance":
        return -d / c - 1e-3 * u + penalty
    if kind == "product":
        return -np.maximum(d, 0.0) / c * u + penalty
    short = np.maximum(0.0, level * c - d) / c
    feasible = (short == 0.0) & (penalty == 0.0)
    return np.where(feasible, -u, 1.0 + short + penalty)


class EpsCMAAlgorithm(Algorithm):
    """ε-constraint CMA-ES restarts (`cma`, Hansen's CMA-ES), on the unit cube mapped onto the genome bounds.

    One CMA-ES at a time, started from the best member of the population for its objective; of the
    generations after the first:

    1. the first ``distance_share`` maximise the distance D (efficiency η breaks near-ties, as 1e-3 of
       u = η/(η + 1 m/J));
    2. the next ``product_share`` maximise (D / C) × u, C = 2 L × max_swings: the hypervolume of the one
       point, which the knee of the front maximises;
    3. the rest climb a ladder of ``levels`` distance levels ε_k from ``bottom`` to ``top`` (fractions of
       C), an equal share each: maximise u subject to D >= ε_k C; an infeasible genome ranks below every
       feasible one, by its shortfall (1 + (ε_k C - D) / C).

    With ``constraint = "complete"``, a genome that does not complete its swings ranks below every one
    that does (+1), in each objective. Each new objective restarts from the population's best for it at
    step ``sigma_restart`` (the first at ``sigma0``); a CMA-ES that stops (cma's own criteria) restarts
    the same way.

    A generation runs ``population - 2`` simulations in rounds of about ``popsize`` (one CMA-ES iteration
    each); the population is then the best ``population`` of the last one and the new genomes (Pareto
    rank in (D, η), the split front thinned evenly along D), so it holds the front of everything found.

    State: CMA-ES's own (mean, step, covariance, paths) is rebuilt on resume by replaying every generation's
    asks, drawn from the same generators, and tells, with the fitness each generation's checkpoint holds
    (`Population.state`, ``epscma_fitness``); the replay is checked against the genomes the checkpoint holds.
    """

    def __init__(self, config: EvolveConfig, problem: BrachiationProblem) -> None:
        super().__init__(config, problem)
        self.lower, self.upper = config.genome.lower, config.genome.upper
        self.es = None
        self.objective: tuple[str, float] | None = None
        self.normal = _Normal()

    # --- the schedule: which objective a generation works on -----------------------------------------------

    def objective_of(self, generation: int) -> tuple[str, float]:
        """What `generation` works on: ("distance", 0), ("product", 0) or ("level", ε), ε a fraction of C."""
        s = self.config.epscma
        rest = self.config.generations - 1
        n_dist = int(round(s.distance_share * rest))
        n_prod = min(rest - n_dist, int(round(s.product_share * rest)))
        k = generation - 1
        if k < n_dist:
            return ("distance", 0.0)
        if k < n_dist + n_prod or rest - n_dist - n_prod <= 0:
            return ("product", 0.0)
        k -= n_dist + n_prod
        i = min(s.levels - 1, k * s.levels // (rest - n_dist - n_prod))
        return ("level", float(np.linspace(s.bottom, s.top, s.levels)[i]) if s.levels > 1 else float(s.top))

    def fitness(self, objective: tuple[str, float], m: dict[str, np.ndarray]) -> np.ndarray:
        """What CMA-ES minimises for `objective` (docstring of the class)."""
        c = self.config.distance_ceiling
        e = selected_efficiency(m, self.config.selection.energy)
        incomplete = (np.asarray(m["stop_reason"], dtype=object) != "complete").astype(float)
        penalty = incomplete if self.config.epscma.constraint == "complete" else None
        return eps_constraint_fitness(objective, m["distance"], e, c, penalty=penalty)

    # --- generations ---------------------------------------------------------------------------------------

    def _start(self, prev: Population, objective: tuple[str, float], sigma: float) -> None:
        import cma

        s = self.config.epscma
        best = int(np.argmin(self.fitness(objective, prev.measures)))
        x0 = (prev.X[best] - self.lower) / (self.upper - self.lower)
        opts = {"seed": np.nan, "randn": self.normal, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "bounds": [0.0, 1.0], "popsize": min(s.popsize, self.config.population - N_ELITES)}
        self.es = cma.CMAEvolutionStrategy(np.clip(x0, 0.0, 1.0), sigma, opts)
        self.objective = objective

    def _rounds(self) -> list[int]:
        n = self.config.population - N_ELITES
        r = max(1, n // self.config.epscma.popsize)
        return [n // r + (1 if i < n % r else 0) for i in range(r)]

    def _generation(self, prev: Population, generation: int, rng: np.random.Generator, told=None):
        """One generation's rounds of ask and tell; with `told` (a replay), its fitness instead of simulating."""
        s = self.config.epscma
        objective = self.objective_of(generation)
        if self.es is None:
            self._start(prev, objective, s.sigma0)
        elif objective != self.objective or self.es.stop():
            self._start(prev, objective, s.sigma_restart)
        self.normal.rng = rng
        X_all, m_all, f_all, at = [], [], [], 0
        for n in self._rounds():
            U = np.asarray(self.es.ask(n), dtype=float)
            X = self.lower + U * (self.upper - self.lower)
            if told is None:
                m = _trim(self.problem.measure(X))
                f = self.fitness(objective, m)
                m_all.append(m)
            else:
                f = np.asarray(told[at: at + n], dtype=float)
                if len(f) != n:
                    raise ValueError(f"epscma checkpoint of generation {generation} holds too few fitness values")
            at += n
            self.es.tell(list(U), [float(v) for v in f])
            X_all.append(X)
            f_all.append(f)
        self.normal.rng = None
        return np.vstack(X_all), (_concat(m_all) if m_all else None), np.concatenate(f_all)

    def next(self, prev: Population, generation: int, rng: np.random.Generator) -> Population:
        X_new, m_new, f = self._generation(prev, generation, rng)
        X = np.vstack([prev.X, X_new])
        m = _concat([prev.measures, m_new])
        born = np.concatenate([prev.born, np.full(len(X_new), generation)])
        keep = survivors(m["distance"], selected_efficiency(m, self.config.selection.energy), self.config.population)
        n = keep.size
        pop = Population(
            X=X[keep],
            measures=_take(m, keep),
            origin=np.where(born[keep] == generation, "offspring", "survivor").astype(object),
            parent_a=np.full(n, -1),
            parent_b=np.full(n, -1),
            born=born[keep],
            state={"epscma_objective": list(self.objective), "epscma_fitness": [float(v) for v in f]},
        )
        return _select(pop, self.config)

    def restore(self, pop: Population, generation: int, history: list[Population] | None = None) -> None:
        """Replay generations 1..`generation`: the same asks from the same generators, the fitness told then."""
        if history is None or len(history) != generation + 1:
            raise ValueError("epscma resumes from every generation's population (history)")
        self.es, self.objective = None, None
        for g in range(1, generation + 1):
            state = history[g].state or {}
            if "epscma_fitness" not in state:
                raise ValueError(f"the epscma checkpoint of generation {g} holds no fitness (epscma_fitness)")
            X_new, _, _ = self._generation(history[g - 1], g, generation_rng(self.config.seed, g),
                                           told=state["epscma_fitness"])
            mine = history[g].X[history[g].born == g]
            if not all((X_new == x).all(axis=1).any() for x in mine):
                raise ValueError(f"the epscma replay of generation {g} does not give the genomes its checkpoint holds")


def survivors(distance: np.ndarray, efficiency: np.ndarray, n: int) -> np.ndarray:
    """The indices (ascending) of the `n` best by Pareto rank in (D, η); the front that does not fit whole is
    thinned evenly along D, its two ends kept."""
    rank = front_ranks(distance, efficiency)
    keep: list[int] = []
    for r in range(1, int(rank.max()) + 1):
        front = np.flatnonzero(rank == r)
        room = n - len(keep)
        if front.size <= room:
            keep.extend(front.tolist())
        else:
            by_d = front[np.lexsort((front, np.asarray(distance)[front]))]
            keep.extend(by_d[np.unique(np.round(np.linspace(0, front.size - 1, room)).astype(int))].tolist())
        if len(keep) >= n:
            break
    return np.sort(np.asarray(keep[:n], dtype=np.int64))


def make_algorithm(config: EvolveConfig, problem: BrachiationProblem) -> Algorithm:
    return ALGORITHM_CLASSES[config.algorithm](config, problem)


#: Every algorithm by its config name: the registry (config.ALGORITHMS lists the same names, in its order).
ALGORITHM_CLASSES = {"paper": PaperAlgorithm, "random": RandomSearch, "nsga2": NSGA2Algorithm,
                     "smsemoa": SMSEMOAAlgorithm, "agemoea2": AGEMOEA2Algorithm, "moead": MOEADAlgorithm,
                     "epscma": EpsCMAAlgorithm}
#: The algorithms that see the normalised objectives (distance / ceiling, η / (η + 1 m/J)): their
#: hypervolume contributions, normalisation or decomposition must not see the 1e6 m/J that stands in for +inf.
NORMALISED = ("smsemoa", "agemoea2", "moead")
