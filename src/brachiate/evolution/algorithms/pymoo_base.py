"""What the pymoo algorithms share: one generation at a time through `pymoo_adapter`, with the operators of
the ``[nsga2]`` section (SBX crossover, polynomial mutation), ``population - 2`` offspring a generation.
Not an algorithm itself: each pymoo algorithm is a module beside this one."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...genome import random_population
from .. import pymoo_adapter
from ..problem import CARRIED
from .base import Algorithm, Population


@dataclass(frozen=True)
class NSGA2:
    """The ``[nsga2]`` section: the operators of the pymoo algorithms (pymoo's defaults), SBX crossover and
    polynomial mutation. It configures nsga2, smsemoa, agemoea2 and moead: every algorithm whose class
    declares it in its ``settings`` (`config.algorithm_settings`). It is named for the first of them, and keeps
    that name because every run's config.toml holds it."""

    crossover_prob: float = field(default=0.9, metadata={"unit": "1", "doc": "SBX probability per pair"})
    crossover_eta: float = field(default=15.0, metadata={"unit": "1", "doc": "SBX distribution index"})
    mutation_eta: float = field(default=20.0, metadata={"unit": "1", "doc": "polynomial mutation index"})

    def check_options(self) -> None:
        """ValueError naming the option out of its range (`config.validate` adds the section's name)."""
        if not 0.0 <= self.crossover_prob <= 1.0:
            raise ValueError(f"crossover_prob must be within [0, 1], got {self.crossover_prob}")
        if self.crossover_eta <= 0 or self.mutation_eta <= 0:
            raise ValueError("crossover_eta and mutation_eta must be > 0")


#: The types of the individual attributes a pymoo algorithm's checkpoint may keep (`PymooAlgorithm.STATE`).
STATE_TYPES = {"rank": np.int64, "crowding": np.float64}


class PymooAlgorithm(Algorithm):
    """A pymoo algorithm driven one generation at a time (ask and tell, through `pymoo_adapter`).

    Subclasses declare the algorithm (`name`, also the prefix of its checkpoint
    columns), build it (`_make`), and list the individual attributes its
    mating or survival reads (`STATE`), which the checkpoint keeps.
    """

    settings = ("nsga2",)
    options = {"nsga2": NSGA2}
    keeps_elites = False
    STATE: tuple[str, ...] = ("rank", "crowding")

    @classmethod
    def state_columns(cls) -> dict[str, type]:
        """The checkpoint's columns of this algorithm's state, ``{name}_{attribute}`` for each of `STATE`."""
        return {f"{cls.name}_{attr}": STATE_TYPES[attr] for attr in cls.STATE}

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
                extra[f"{self.name}_{attr}"] = np.asarray(v, dtype=STATE_TYPES[attr])
        pop = Population(
            X=np.asarray(p.get("X"), dtype=float),
            measures={k: np.asarray(p.get(k)) for k in CARRIED},
            origin=np.where(born == generation, "offspring", "survivor").astype(object),
            parent_a=np.full(n, -1),
            parent_b=np.full(n, -1),
            born=born,
            extra=extra,
            state=self._state(),
        )
        pop.measures["stop_reason"] = pop.measures["stop_reason"].astype(object)
        return self._select(pop)

    def _state(self) -> dict | None:
        """Algorithm state beyond the population's columns (JSON data), kept in the checkpoint."""
        return None

    def _set_state(self, state: dict | None) -> dict:
        """The attributes of the pymoo algorithm that `state` restores."""
        return {}

    def restore(self, pop: Population, generation: int, history: list[Population] | None = None) -> None:
        self.algo = self._algorithm(pop.X)
        attributes = {**{k: pop.measures[k] for k in CARRIED}, "born": pop.born}
        for attr in self.STATE:
            if f"{self.name}_{attr}" in pop.extra:
                attributes[attr] = pop.extra[f"{self.name}_{attr}"]
        pymoo_adapter.restore(self.algo, self.problem, X=pop.X, F=self.problem.objectives(pop.measures),
                              attributes=attributes, measures=CARRIED, generation=generation,
                              evaluations=self.problem.evaluations, algorithm_attributes=self._set_state(pop.state))
