"""What every algorithm shares: the `Algorithm` interface the run loop drives, a generation (`Population`),
its generator, and the selection and survival that several algorithms use.

Randomness: generation g draws from its own generator,
``SeedSequence(seed, spawn_key=(g,))``, so a generation can be redone from
the state of the one before it, and the generator state saved in a
checkpoint is plain data.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ...genome import random_population
from .. import registry
from ..problem import CARRIED, BrachiationProblem, selected_efficiency
from ..selection import breeding_pool, elites, front_ranks

if TYPE_CHECKING:  # config asks the registry for the algorithms' options when it is imported
    from ..config import EvolveConfig

N_ELITES = 2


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


def _select(pop: Population, config: EvolveConfig, keeps_elites: bool = True) -> Population:
    """`pop` with its Pareto ranks and breeding pool, and its two elites where the algorithm keeps them; an
    algorithm that keeps none (its population is what survives) lets every member mate."""
    m = pop.measures
    complete = m["stop_reason"] == "complete"
    sel = config.selection
    e = selected_efficiency(m, sel.energy)
    pop.in_pool, pop.rank = breeding_pool(m["distance"], e, complete, fronts=sel.fronts, rule=sel.stable_rule)
    pop.elite = np.zeros(len(pop), dtype=bool)
    if not keeps_elites:
        pop.in_pool = np.ones(len(pop), dtype=bool)  # every survivor may win a tournament
    else:
        pop.elite[list(elites(m["distance"], e))] = True
    return pop


def _take(measures: dict[str, np.ndarray], idx) -> dict[str, np.ndarray]:
    return {k: v[idx] for k, v in measures.items()}


def _concat(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.concatenate([p[k] for p in parts]) for k in CARRIED}


class Algorithm:
    """The interface the run loop drives: a first generation, then one generation from the last.

    A concrete algorithm declares, as class attributes, what the registry (`evolution.registry`) builds every
    list of the algorithms from: ``name``, ``order`` and ``settings`` (the sections of the config it reads
    beyond the shared ones), with ``options`` (the sections it brings, each a frozen dataclass) and ``needs``
    (the optional packages it imports); and how the run treats it: ``keeps_elites`` (the paper's two elites, copied
    unchanged, and a breeding pool; False where the population is what survives) and ``normalised``
    (whether it sees the normalised objectives, `BrachiationProblem.normalised`).
    """

    name: str = ""
    order: int = 0
    settings: tuple[str, ...] = ()
    options: dict[str, type] = {}
    needs: dict[str, str] = {}
    keeps_elites: bool = True
    #: sees the normalised objectives (distance / ceiling, η / (η + 1 m/J)): its hypervolume contributions,
    #: normalisation or decomposition must not see the 1e6 m/J that stands in for +inf
    normalised: bool = False

    def __init__(self, config: EvolveConfig, problem: BrachiationProblem) -> None:
        self.config = config
        self.problem = problem

    @classmethod
    def state_columns(cls) -> dict[str, type]:
        """The columns of its population (`Population.extra`, by name, each its numpy type) that hold the state
        it needs to resume, which the checkpoint keeps (`tables.EXTRA_SCHEMA`); none by default."""
        return {}

    def _select(self, pop: Population) -> Population:
        return _select(pop, self.config, self.keeps_elites)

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
        return self._select(pop)

    def next(self, prev: Population, generation: int, rng: np.random.Generator) -> Population:
        raise NotImplementedError

    def restore(self, pop: Population, generation: int, history: list[Population] | None = None) -> None:
        """Take up the run after `generation`, whose population is `pop` (on resume); `history` holds every
        generation's population 0..generation (their `state` included), for an algorithm that rebuilds its
        state from them."""


def _trim(m: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: m[k] for k in CARRIED}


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
    """The algorithm that `config.algorithm` names, on `problem`."""
    return registry.classes()[config.algorithm](config, problem)
