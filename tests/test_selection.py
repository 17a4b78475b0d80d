"""The paper's selection rules on hand-made populations (docs/model.md, Evolution)."""

from __future__ import annotations

import numpy as np
import pytest

from brachiate.evolution.selection import breeding_pool, elites, front_ranks, longest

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


# --- the readings of the stable-brachiator rule (docs/evolution.md, "Readings of the paper") ---------

#: A collapsed population, as the paper describes it: one long brachiator (0), efficiency experts (1-3),
#: and 60-swing brachiators (4, 5, 6) that are neither.
D = [150.0, 2.0, 1.0, 0.5, 90.0, 60.0, 30.0, 20.0]
E = [0.2, 5.0, 8.0, INF, 0.3, 0.25, 0.1, 0.15]
C = [True, False, False, False, True, True, True, False]


def pool(rule, fronts=1):
    return breeding_pool(D, E, C, fronts=fronts, rule=rule)[0].tolist()


def test_the_literal_rule_adds_a_60_swing_brachiator_only_if_more_efficient_than_the_longest():
    ranks = front_ranks(D, E).tolist()
    # front 1: the longest, the three experts and (90, 0.3); (60, 0.25) is behind (90, 0.3); then 6 and 7
    assert ranks == [1, 1, 1, 1, 1, 2, 3, 3]
    assert pool("none") == [r == 1 for r in ranks]
    # 5 (60 m, 0.25 m/J) is more efficient than the longest (0.2) and on front 2: the literal rule adds it;
    # 6 (0.1 m/J) is less efficient than the longest: left out
    assert pool("literal") == [True, True, True, True, True, True, False, False]


def test_in_a_collapsed_population_the_literal_rule_adds_nobody_beyond_two_fronts():
    """The paper calls the rule crucial exactly where, read literally, it admits no one new."""
    lit, rank = breeding_pool(D, E, C, fronts=2, rule="literal")
    assert (lit == (rank <= 2)).all()
    comp, _ = breeding_pool(D, E, C, fronts=2, rule="complete")
    assert comp.sum() > lit.sum() and comp[6]


def test_the_complete_and_reserve_rules_take_every_60_swing_brachiator():
    assert pool("complete") == [True, True, True, True, True, True, True, False]
    assert pool("reserve") == pool("complete")


def test_tournament_picks_the_best_front_of_its_entrants_and_never_the_excluded():
    from brachiate.evolution.selection import tournament

    rng = np.random.default_rng(1)
    rank = np.array([1, 2, 3, 4])
    pool_ = np.arange(4)
    won = tournament(pool_, rank, 4, 2000, rng)
    assert np.bincount(won, minlength=4)[0] > np.bincount(won, minlength=4)[3]
    one = tournament(pool_, rank, 1, 2000, rng)  # size 1: uniform
    assert set(one.tolist()) == {0, 1, 2, 3}
    exclude = rng.integers(0, 4, size=2000)
    other = tournament(pool_, rank, 2, 2000, rng, exclude=exclude)
    assert (other != exclude).all()


def test_reserve_gives_the_set_share_of_children_a_60_swing_parent():
    import dataclasses

    from brachiate.evolution import preset
    from brachiate.evolution.algorithms import PaperAlgorithm, Population

    config = dataclasses.replace(preset("default"), population=len(D))
    config = dataclasses.replace(config, selection=dataclasses.replace(config.selection, stable_rule="reserve",
                                                                       reserve_share=0.5))
    n = len(D)
    prev = Population(X=np.zeros((n, 25)), measures={"stop_reason": np.where(C, "complete", "fall"),
                                                     "distance": np.array(D), "efficiency": np.array(E)},
                      origin=np.array(["random"] * n), parent_a=np.full(n, -1), parent_b=np.full(n, -1),
                      born=np.zeros(n, int))
    prev.in_pool, prev.rank = breeding_pool(D, E, C, fronts=2, rule="reserve")
    algo = PaperAlgorithm(config, problem=None)
    a, b = algo.parents(prev, 100, np.random.default_rng(0))
    stable = np.flatnonzero(C)
    assert np.isin(a[:50], stable).all()  # the reserved half
    assert (a != b).all() and prev.in_pool[a].all() and prev.in_pool[b].all()


@pytest.mark.parametrize("key, value, words", [
    ("stable_rule", "loose", "stable_rule must be one of literal, complete, reserve, none"),
    ("parents", "roulette", "parents must be one of uniform, tournament"),
    ("energy", "kinetic", "energy must be one of paper, total"),
    ("reserve_share", 1.5, "reserve_share must lie within [0, 1]"),
    ("tournament_size", 0, "tournament_size must lie within [1, 100]"),
])
def test_an_unknown_reading_is_refused_with_the_allowed_values(key, value, words, tmp_path):
    from brachiate.evolution import ConfigError, resolve

    f = tmp_path / "c.toml"
    f.write_text(f"[selection]\n{key} = {value!r}\n".replace("'", '"'))
    with pytest.raises(ConfigError, match=words.replace("[", r"\[").replace("]", r"\]")):
        resolve(config_file=f)
