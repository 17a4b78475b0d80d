"""Crossover and mutation: pure functions of the parents, the bounds and an explicit generator.

The paper (docs/model.md, Evolution) names neither operator; docs/evolution.md says why
these were chosen:

- ``one_point`` crossover (the default): one cut, uniformly between two of
  the 25 genes; the child takes the genes before the cut from the first
  parent and the rest from the second. Each torque curve of the child is a
  piece of one parent's smooth curve joined to the other's at most once, so
  the smoothness of the first generation survives, and every value stays
  within the bounds with no repair.
- ``two_point`` and ``uniform`` crossover, for comparison.
- ``blend`` crossover (BLX-0): each gene uniformly between the parents' values;
  makes new values (one-point only reshuffles existing ones).
- ``gaussian`` mutation (the ``default`` preset): each gene, with probability
  ``rate``, moves by a normal step of ``scale`` times its bound width,
  reflected back into the bounds. ``none`` is the paper's crossover-only rule.
"""

from __future__ import annotations

import numpy as np

CROSSOVERS = ("one_point", "two_point", "uniform", "blend")
MUTATIONS = ("none", "gaussian")


def crossover(kind: str, a: np.ndarray, b: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Children of parent rows ``a[i]`` and ``b[i]`` (both (n, 25)), one child per pair."""
    n, size = a.shape
    if kind == "one_point":
        cut = rng.integers(1, size, size=n)
        take_a = np.arange(size)[None, :] < cut[:, None]
    elif kind == "two_point":
        cuts = np.sort(np.stack([rng.integers(1, size, size=n), rng.integers(1, size, size=n)], axis=1), axis=1)
        j = np.arange(size)[None, :]
        take_a = (j < cuts[:, :1]) | (j >= cuts[:, 1:])
    elif kind == "uniform":
        take_a = rng.random((n, size)) < 0.5
    elif kind == "blend":
        u = rng.random((n, size))
        return a + u * (b - a)
    else:
        raise ValueError(f"unknown crossover {kind!r}; one of {', '.join(CROSSOVERS)}")
    return np.where(take_a, a, b)


def mutate(
    kind: str,
    x: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    rng: np.random.Generator,
    *,
    rate: float,
    scale: float,
) -> np.ndarray:
    """Mutated copies of the rows of ``x``, inside [lower, upper]."""
    if kind == "none":
        return x.copy()
    if kind != "gaussian":
        raise ValueError(f"unknown mutation {kind!r}; one of {', '.join(MUTATIONS)}")
    width = upper - lower
    hit = rng.random(x.shape) < rate
    step = rng.standard_normal(x.shape) * (scale * width)
    y = np.where(hit, x + step, x)
    return reflect(y, lower, upper)


def reflect(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Fold values that left [lower, upper] back inside, as a ball off the walls."""
    width = upper - lower
    safe = np.where(width > 0, width, 1.0)
    u = np.mod(x - lower, 2.0 * safe)
    folded = lower + np.where(u > safe, 2.0 * safe - u, u)
    return np.where(width > 0, folded, lower)
