"""``nsga2``: pymoo's NSGA-II (rank and crowding survival, binary tournament, SBX, polynomial
mutation), ``population - 2`` offspring a generation."""

from __future__ import annotations

from ..registry import register
from .base import N_ELITES
from .pymoo_base import PymooAlgorithm


@register
class NSGA2Algorithm(PymooAlgorithm):
    """pymoo's NSGA-II: rank and crowding survival, binary tournaments, SBX, polynomial mutation."""

    name = "nsga2"
    order = 20


    def _make(self, X0, crossover, mutation):
        from pymoo.algorithms.moo.nsga2 import NSGA2

        return NSGA2(pop_size=self.config.population, n_offsprings=self.config.population - N_ELITES,
                     sampling=X0, crossover=crossover, mutation=mutation, eliminate_duplicates=True)
