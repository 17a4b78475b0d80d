"""``moead``: pymoo's MOEA/D in its batch form, `ParallelMOEAD`, Tchebycheff decomposition, on the
normalised objectives."""

from __future__ import annotations

import numpy as np

from ..registry import register
from .base import N_ELITES
from .pymoo_base import PymooAlgorithm


@register
class MOEADAlgorithm(PymooAlgorithm):
    """pymoo's MOEA/D (Zhang & Li 2007) in its batch form, `ParallelMOEAD`: one subproblem per member (uniform
    weights), Tchebycheff decomposition, mating within 20 neighbours, on the normalised objectives.

    ``population - 2`` subproblems, drawn at random, get one offspring a generation. Its ideal point (the
    best of each objective ever evaluated, survivor or not) is its one state beyond the population.
    """

    name = "moead"
    order = 60
    normalised = True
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
