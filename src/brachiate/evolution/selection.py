"""The paper's selection (docs/model.md, Evolution): Pareto fronts, the breeding pool, the two elites.

Both objectives, distance D and efficiency η, are maximised. η is +inf where
D > 0 and E = 0 (docs/model.md, Measures); such a brachiator is better in efficiency than any
finite one, and pymoo's sorting is given each objective's dense rank instead
of its value, which keeps every dominance relation (ranks are a strictly
increasing function of the value) and stays finite.

Ties (two brachiators with the same longest distance, or the same highest
efficiency) are broken by the other objective, then by the lower index, so the
choice is deterministic.
"""

from __future__ import annotations

import numpy as np
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting


def _dense_rank(x: np.ndarray) -> np.ndarray:
    x = np.where(np.isnan(x), -np.inf, x)
    return np.unique(x, return_inverse=True)[1].reshape(-1).astype(float)


def front_ranks(distance, efficiency) -> np.ndarray:
    """The Pareto front of each brachiator, 1 for the non-dominated, 2 for the next, …"""
    d = np.asarray(distance, dtype=float)
    e = np.asarray(efficiency, dtype=float)
    if d.size == 0:
        return np.zeros(0, dtype=np.int64)
    F = -np.column_stack([_dense_rank(d), _dense_rank(e)])
    fronts = NonDominatedSorting().do(F)
    rank = np.empty(d.size, dtype=np.int64)
    for i, front in enumerate(fronts):
        rank[front] = i + 1
    return rank


def _top(primary: np.ndarray, secondary: np.ndarray, exclude: int = -1) -> int:
    """Index of the highest `primary`, ties to the highest `secondary`, then the lowest index."""
    order = np.lexsort((np.arange(primary.size), -_dense_rank(secondary), -_dense_rank(primary)))
    for i in order:
        if i != exclude:
            return int(i)
    raise ValueError("no candidate left")


def longest(distance, efficiency) -> int:
    """The longest-distance brachiator (ties: higher efficiency, then lower index)."""
    return _top(np.asarray(distance, float), np.asarray(efficiency, float))


def elites(distance, efficiency) -> tuple[int, int]:
    """The two brachiators copied unchanged: the longest, and the most efficient other one.

    If the longest-distance brachiator is also the most efficient, the second
    elite is the next best by efficiency (docs/model.md, Evolution, as the issue reads it).
    """
    d = np.asarray(distance, float)
    e = np.asarray(efficiency, float)
    first = _top(d, e)
    second = _top(e, d, exclude=first)
    return first, second


def breeding_pool(distance, efficiency, complete, *, fronts: int = 2,
                  rule: str = "literal") -> tuple[np.ndarray, np.ndarray]:
    """The breeding pool and the front rank of every brachiator.

    The pool is the first `fronts` Pareto fronts, plus, by `rule` (the
    readings of the paper's stable-brachiator rule, docs/evolution.md):

    - ``literal``: every brachiator that completed its run (60 swings,
      ``complete``) with an efficiency above that of the longest-distance
      brachiator;
    - ``complete`` and ``reserve``: every brachiator that completed its run
      (``reserve`` also reserves a share of the children for them:
      `reserved_parents`);
    - ``none``: nobody (the fronts alone, which the paper says collapse).

    Returns (in_pool boolean mask, rank).
    """
    d = np.asarray(distance, float)
    e = np.asarray(efficiency, float)
    c = np.asarray(complete, bool)
    rank = front_ranks(d, e)
    in_pool = rank <= fronts
    if d.size and rule == "literal":
        e_longest = e[longest(d, e)]
        in_pool |= c & (e > e_longest)
    elif rule in ("complete", "reserve"):
        in_pool |= c
    return in_pool, rank


def tournament(pool: np.ndarray, rank: np.ndarray, size: int, n: int, rng: np.random.Generator,
               exclude: np.ndarray | None = None) -> np.ndarray:
    """`n` parents, each the best-ranked (lowest front) of `size` pool members drawn uniformly with
    replacement (ties: the first drawn); with `exclude`, child i's entrants never include exclude[i]."""
    if exclude is None or pool.size < 2:
        entrants = pool[rng.integers(0, pool.size, size=(n, size))]
    else:
        j = rng.integers(0, pool.size - 1, size=(n, size))  # uniform over the pool without exclude[i]
        pos = np.searchsorted(pool, exclude)[:, None]
        entrants = pool[np.where(j >= pos, j + 1, j)]
    best = np.argmin(rank[entrants], axis=1)  # argmin takes the first of equal ranks
    return entrants[np.arange(n), best]


# The controls (`[selection] objective`, docs/evolution.md, "Readings of the paper"): selection on distance
# alone, and no selection at all. Both keep the paper's numbers (two members copied, population - 2 children),
# so that only what is selected on differs.

def distance_pool(distance, size: int) -> np.ndarray:
    """The `size` longest brachiators as a boolean mask (ties: the lower index): the control ``distance``'s
    breeding pool, as large as the paper's pool of the same generation, chosen by distance alone."""
    d = np.asarray(distance, float)
    d = np.where(np.isnan(d), -np.inf, d)
    order = np.lexsort((np.arange(d.size), -d))
    mask = np.zeros(d.size, dtype=bool)
    mask[order[:max(0, min(int(size), d.size))]] = True
    return mask


def distance_rank(distance) -> np.ndarray:
    """1 for the longest distance, 2 for the next distinct one, …: the fronts of distance alone (what a
    tournament compares under the control ``distance``)."""
    r = _dense_rank(np.asarray(distance, float))
    return (r.max() - r + 1).astype(np.int64) if r.size else np.zeros(0, dtype=np.int64)


def distance_elites(distance) -> tuple[int, int]:
    """The two longest brachiators (ties: the lower index): the control ``distance``'s copies."""
    d = np.asarray(distance, float)
    first = _top(d, np.zeros(d.size))
    return first, _top(d, np.zeros(d.size), exclude=first)


def neutral_copies(n: int, rng: np.random.Generator, k: int = 2) -> np.ndarray:
    """`k` distinct members of a population of `n`, drawn uniformly: the control ``neutral``'s copies, kept
    for no merit, so that the population drifts as a random walk (the parents are uniform over everyone)."""
    return rng.choice(n, size=k, replace=False)
