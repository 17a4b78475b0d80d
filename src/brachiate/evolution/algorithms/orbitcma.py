"""``orbitcma``: `epscma` with every genome's start moved onto its torques' periodic orbit before it is
simulated (docs/optimisers.md, "The start from the orbit").

The gaits of the reference fronts are periodic orbits: fixed points s* = P(s*) of the one-swing return map
under the genome's 22 torque knots (`brachiate.return_map`). A genome started at s* repeats its first
swing, so its run is as long and as efficient as that swing allows; one started elsewhere may fall long
before. So, before each generation's genomes are simulated, Newton's method on P(s) - s runs for all of
them at once from their own starts (`return_map.project_starts`, batched in the CPU lanes), and a genome
whose fixed point lies inside the start's bounds is simulated (and kept) with that start; the others keep
theirs. CMA-ES is told the fitness of the moved genome at the point it asked (the search is over the 22
torques; its 3 start coordinates are only Newton's first guess). The first population is moved too.

The objective and its schedule are epscma's (`eps_constraint_fitness`, the ``[epscma]`` settings). The
projection's RK4 steps are added to the run's ``steps`` (`BrachiationProblem.steps`): a run of orbitcma
costs the same simulations as epscma's and more steps. State: epscma's, and the start each ask was given
(``orbit_starts``), so that the replay of a resume gives the same genomes without Newton.
"""

from __future__ import annotations

import numpy as np

from ...return_map import project_starts
from ..registry import register
from .base import Population
from .epscma import EpsCMAAlgorithm


@register
class OrbitCMAAlgorithm(EpsCMAAlgorithm):
    """ε-constraint CMA-ES restarts (`EpsCMAAlgorithm`) on genomes whose starts are projected onto their
    torques' fixed points (module docstring)."""

    name = "orbitcma"
    order = 75
    settings = ("epscma",)

    def __init__(self, config, problem) -> None:
        super().__init__(config, problem)
        self._starts: list[np.ndarray] = []
        self._replay: dict[int, np.ndarray] = {}

    def project(self, X: np.ndarray) -> np.ndarray:
        """X with each start moved onto its fixed point where one lies inside the bounds; the projection's
        steps are counted in the problem's."""
        pr = project_starts(X, body=self.config.body, settings=self.config.simulation, bounds=self.config.genome)
        self.problem.steps += pr.total_steps
        return pr.genomes

    def first(self, rng: np.random.Generator) -> Population:
        from ...genome import random_population
        from .base import _trim

        n = self.config.population
        X = self.project(random_population(rng, n, self.config.genome))
        pop = Population(X=X, measures=_trim(self.problem.measure(X)), origin=np.array(["random"] * n, dtype=object),
                         parent_a=np.full(n, -1), parent_b=np.full(n, -1), born=np.zeros(n, dtype=np.int64))
        return self._select(pop)

    def _place(self, X: np.ndarray, generation: int, at: int, *, replay: bool) -> np.ndarray:
        if replay:
            starts = self._replay.get(generation)
            if starts is None or len(starts) < at + len(X):
                raise ValueError(f"the orbitcma checkpoint of generation {generation} holds too few starts")
            X = X.copy()
            X[:, :3] = starts[at: at + len(X)]
            return X
        X = self.project(X)
        self._starts.extend(X[:, :3])
        return X

    def next(self, prev: Population, generation: int, rng: np.random.Generator) -> Population:
        self._starts = []
        pop = super().next(prev, generation, rng)
        pop.state["orbit_starts"] = [[float(v) for v in s] for s in self._starts]
        return pop

    def restore(self, pop: Population, generation: int, history: list[Population] | None = None) -> None:
        self._replay = {g: np.asarray(h.state["orbit_starts"], dtype=float) for g, h in enumerate(history or [])
                        if h.state and "orbit_starts" in h.state}
        try:
            super().restore(pop, generation, history)
        finally:
            self._replay = {}
