"""``paper`` (Timm & Lipson): the breeding pool of fronts 1 and 2 plus the stable-brachiator rule; the two
elites copied unchanged (not evaluated again); ``population - 2`` children by crossover (and mutation, if
set) of two distinct parents drawn uniformly from the pool (or by tournament, `[selection] parents`).

The controls (`[selection] objective`, docs/evolution.md, "Readings of the paper") change only what is
selected on: ``distance`` keeps the two longest and takes a pool as large as the paper's by distance alone;
``neutral`` copies two members drawn uniformly and draws the parents uniformly from the whole population."""

from __future__ import annotations

import numpy as np

from ...genome import GenomeBounds
from ..operators import crossover, mutate
from ..registry import register
from ..selection import distance_elites, distance_pool, distance_rank, elites, neutral_copies, tournament
from .base import Algorithm, Population, _concat, _take, _trim


@register
class PaperAlgorithm(Algorithm):
    """Timm & Lipson's selection with crossover (and, optionally, mutation)."""

    name = "paper"
    order = 10
    settings = ("selection", "crossover", "mutation")

    def children(self, prev: Population, n: int, rng: np.random.Generator):
        a, b = self.parents(prev, n, rng)
        X = crossover(self.config.crossover.kind, prev.X[a], prev.X[b], rng)
        mut = self.config.mutation
        bounds: GenomeBounds = self.config.genome
        X = mutate(mut.kind, X, bounds.lower, bounds.upper, rng, rate=mut.rate, scale=mut.scale)
        return X, a, b, "child"

    def _select(self, pop: Population) -> Population:
        """The paper's fronts and pool (`base._select`); under a control, its own pool and elites. The rank
        column stays the Pareto front in (D, η), a measure of the population whatever selects."""
        pop = super()._select(pop)
        objective = self.config.selection.objective
        if objective == "distance":
            d = pop.measures["distance"]
            pop.in_pool = distance_pool(d, int(pop.in_pool.sum()))
            pop.elite = np.zeros(len(pop), dtype=bool)
            pop.elite[list(distance_elites(d))] = True
        elif objective == "neutral":
            pop.in_pool = np.ones(len(pop), dtype=bool)
            pop.elite = np.zeros(len(pop), dtype=bool)  # its copies are drawn, not chosen (`next`)
        return pop

    def copies(self, prev: Population, rng: np.random.Generator) -> np.ndarray:
        """The members of `prev` copied unchanged into the next generation: the paper's two elites, the two
        longest (``distance``), or two drawn uniformly (``neutral``)."""
        objective = self.config.selection.objective
        if objective == "neutral":
            return neutral_copies(len(prev), rng)
        if objective == "distance":
            return np.array(distance_elites(prev.measures["distance"]))
        return np.array(elites(prev.measures["distance"], prev.measures["efficiency"]))

    def next(self, prev: Population, generation: int, rng: np.random.Generator) -> Population:
        keep = self.copies(prev, rng)
        n_new = self.config.population - keep.size
        X_new, a, b, origin = self.children(prev, n_new, rng)
        m_new = _trim(self.problem.measure(X_new))
        kept = "copy" if self.config.selection.objective == "neutral" else "elite"
        pop = Population(
            X=np.vstack([prev.X[keep], X_new]),
            measures=_concat([_take(prev.measures, keep), m_new]),
            origin=np.array([kept] * keep.size + [origin] * n_new, dtype=object),
            parent_a=np.concatenate([keep, a]),
            parent_b=np.concatenate([np.full(keep.size, -1), b]),
            born=np.concatenate([prev.born[keep], np.full(n_new, generation)]),
        )
        return self._select(pop)

    def parents(self, prev: Population, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Two distinct parents per child from the pool (one twice only if the pool has one member).

        ``uniform`` draws each uniformly; ``tournament`` takes the best front
        of `tournament_size` uniform draws. With ``stable_rule = reserve``,
        the first round(reserve_share × n) children take their first parent
        from the 60-swing brachiators, whenever there is one.
        """
        sel = self.config.selection
        pool = np.flatnonzero(prev.in_pool)
        rank = distance_rank(prev.measures["distance"]) if sel.objective == "distance" else prev.rank
        if sel.parents == "tournament":
            a = tournament(pool, rank, sel.tournament_size, n, rng)
        else:
            a = pool[rng.integers(0, pool.size, size=n)]
        stable = np.flatnonzero(prev.measures["stop_reason"] == "complete")
        if sel.stable_rule == "reserve" and stable.size:
            m = int(round(sel.reserve_share * n))
            a[:m] = stable[rng.integers(0, stable.size, size=m)]
        if pool.size < 2:
            return a, a.copy()
        if sel.parents == "tournament":
            return a, tournament(pool, rank, sel.tournament_size, n, rng, exclude=a)
        # the second parent: uniform over the pool without the first (a reserved first parent is in the pool:
        # every 60-swing brachiator is, under the reserve rule)
        j = rng.integers(0, pool.size - 1, size=n)
        pos_a = np.searchsorted(pool, a)
        return a, pool[np.where(j >= pos_a, j + 1, j)]
