"""The paper's selection rules on hand-made populations (docs/model.md, Evolution)."""

from __future__ import annotations

import numpy as np
import pytest

from brachiate.evolve.selection import breeding_pool, elites, front_ranks, longest

INF = float("inf")


def test_fronts_are_the_pareto_fronts_of_distance_and_efficiency():
    d = [10.0, 5.0, 1.0, 8.0, 0.0, 4.0]
    e = [0.1, 0.5, 1.0, 0.05, 0.0, 0.4]
    # 0, 1, 2 trade off; 3 is beaten by 0, 5 by 1; 4 by everyone that moved
    assert front_ranks(d, e).tolist() == [1, 1, 1, 2, 3, 2]


def test_infinite_efficiency_dominates_in_efficiency_and_nothing_else():
    d = [2.0, 1.0, 10.0, 1.5]
    e = [INF, 5.0, 0.1, INF]
    rank = front_ranks(d, e)
    assert rank.tolist() == [1, 3, 1, 2]  # (1.5, inf) is beaten by (2, inf); (1, 5) by both infs


def test_identical_brachiators_share_a_front():
    assert front_ranks([3.0, 3.0, 1.0], [0.2, 0.2, 0.1]).tolist() == [1, 1, 2]


def test_pool_is_fronts_one_and_two_plus_the_stable_rule():
    d = np.array([10.0, 5.0, 8.0, 4.5, 3.0, 2.0, 2.5])
    e = np.array([0.1, 0.5, 0.05, 0.45, 0.03, 0.2, 0.02])
    complete = np.array([True, False, False, False, False, True, True])
    in_pool, rank = breeding_pool(d, e, complete)
    assert rank.tolist() == [1, 1, 2, 2, 3, 3, 4]
    # fronts 1 and 2: 0-3. Stable rule, complete and more efficient than the longest (0.1 m/J):
    # 5 (0.2) yes; 6 (0.02) no; 4 is not complete: no.
    assert np.flatnonzero(in_pool).tolist() == [0, 1, 2, 3, 5]


def test_pool_with_more_fronts():
    d = [10.0, 8.0, 6.0, 4.0]
    e = [0.1, 0.08, 0.06, 0.04]
    assert breeding_pool(d, e, [False] * 4, fronts=3)[0].tolist() == [True, True, True, False]


def test_elites_are_the_longest_and_the_most_efficient():
    d = [10.0, 5.0, 1.0, 8.0]
    e = [0.1, 0.5, 1.0, 0.05]
    assert elites(d, e) == (0, 2)


def test_when_one_brachiator_is_both_the_second_elite_is_next_by_efficiency():
    d = [10.0, 5.0, 1.0, 8.0]
    e = [2.0, 0.5, 1.0, 0.05]
    assert elites(d, e) == (0, 2)


def test_ties_break_by_the_other_objective_then_by_index():
    d = [10.0, 10.0, 10.0, 3.0]
    e = [0.1, 0.3, 0.3, 0.3]
    assert longest(d, e) == 1
    assert elites(d, e) == (1, 2)  # efficiency 0.3 three times: 2 has the longer distance than 3


@pytest.mark.parametrize("n", [4, 17, 100])
def test_elites_are_two_distinct_brachiators(n):
    rng = np.random.default_rng(n)
    d = rng.choice([0.0, 1.0, 2.0], size=n)
    e = rng.choice([0.0, 0.5, INF], size=n)
    a, b = elites(d, e)
    assert a != b and d[a] == d.max()
