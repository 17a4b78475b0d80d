"""``agemoea2``: pymoo's AGE-MOEA-II, on the normalised objectives."""

from __future__ import annotations

from ..registry import register
from .base import N_ELITES
from .pymoo_base import PymooAlgorithm


@register
class AGEMOEA2Algorithm(PymooAlgorithm):
    """pymoo's AGE-MOEA-II: survival by the front's estimated geometry, on the normalised objectives."""

    name = "agemoea2"
    order = 50
    normalised = True


    def _make(self, X0, crossover, mutation):
        from ..pymoo_adapter import agemoea2

        return agemoea2()(pop_size=self.config.population, n_offsprings=self.config.population - N_ELITES,
                        sampling=X0, crossover=crossover, mutation=mutation, eliminate_duplicates=True)
