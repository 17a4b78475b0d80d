"""``smsemoa``: pymoo's SMS-EMOA, on the normalised objectives."""

from __future__ import annotations

from ..registry import register
from .base import N_ELITES
from .pymoo_base import PymooAlgorithm


@register
class SMSEMOAAlgorithm(PymooAlgorithm):
    """pymoo's SMS-EMOA: survival by least hypervolume contribution, on the normalised objectives."""

    name = "smsemoa"
    order = 40
    normalised = True
    STATE = ("rank",)

    def _make(self, X0, crossover, mutation):
        from pymoo.algorithms.moo.sms import SMSEMOA

        return SMSEMOA(pop_size=self.config.population, n_offsprings=self.config.population - N_ELITES,
                       sampling=X0, crossover=crossover, mutation=mutation, eliminate_duplicates=True)
