"""``random``: the paper's two elites, and ``population - 2`` fresh draws from the first-population
distribution: what selection and crossover buy over sampling."""

from __future__ import annotations

import numpy as np

from ...genome import random_population
from ..registry import register
from .base import Population
from .paper import PaperAlgorithm


@register
class RandomSearch(PaperAlgorithm):
    """The paper's two elites, and fresh random brachiators for the rest."""

    name = "random"
    order = 30
    settings = ("selection",)

    def children(self, prev: Population, n: int, rng: np.random.Generator):
        X = random_population(rng, n, self.config.genome)
        return X, np.full(n, -1), np.full(n, -1), "random"
