"""The selection controls (`[selection] objective`, docs/evolution.md, "Readings of the paper") on hand-made
populations: which members the pool holds, which are copied, which can be drawn as parents."""

from __future__ import annotations

import dataclasses
import subprocess

import numpy as np
import pytest

from brachiate.evolution.algorithms.base import Population, generation_rng
from brachiate.evolution.algorithms.paper import PaperAlgorithm
from brachiate.evolution.config import ConfigError, EvolveConfig, preset
from brachiate.evolution.problem import MEASURES
from brachiate.evolution.selection import distance_elites, distance_pool, distance_rank

INF = float("inf")

# Eleven brachiators: 0 long and wasteful, 1 an efficiency expert that barely moves, 2 and 3 failures (D = 0),
# 4 and 5 two long 60-swing brachiators, 6 mid-range, 7 a copy of 0, 8-10 long but each dominated by the one
# before. Pareto fronts: {0, 1, 4, 5, 7}, {6, 8}, {9}, {10}, {2, 3}.
D = np.array([150.0, 2.0, 0.0, 0.0, 140.0, 145.0, 60.0, 150.0, 120.0, 110.0, 105.0])
E = np.array([0.10, 3.00, 0.0, 0.0, 0.30, 0.12, 0.20, 0.10, 0.05, 0.04, 0.03])
STOP = np.array(["timeout", "backward", "backward", "inverted", "complete", "complete", "timeout", "timeout",
                 "timeout", "timeout", "timeout"], dtype=object)


def population() -> Population:
    n = D.size
    m = {k: np.zeros(n) for k in MEASURES}
    m.update(distance=D.copy(), efficiency=E.copy(), stop_reason=STOP.copy())
    return Population(X=np.arange(n * 2, dtype=float).reshape(n, 2), measures=m,
                      origin=np.array(["random"] * n, dtype=object), parent_a=np.full(n, -1),
                      parent_b=np.full(n, -1), born=np.zeros(n, dtype=np.int64))


def algorithm(objective: str, **selection) -> PaperAlgorithm:
    base = preset("paper")
    config = dataclasses.replace(base, population=D.size,
                                 selection=dataclasses.replace(base.selection, objective=objective, **selection))
    return PaperAlgorithm(config, problem=None)  # selection and parents never simulate


def test_distance_alone_ranks_keeps_and_copies_the_longest():
    assert np.flatnonzero(distance_pool(D, 3)).tolist() == [0, 5, 7]  # 150, 145, 150
    assert np.flatnonzero(distance_pool(D, 9)).tolist() == [0, 1, 4, 5, 6, 7, 8, 9, 10]  # the failures left out
    assert distance_pool(D, 0).sum() == 0 and distance_pool(D, 99).all()
    assert distance_elites(D) == (0, 7)  # the two longest; the tie goes to the lower index first
    assert distance_rank(D).tolist() == [1, 8, 9, 9, 3, 2, 7, 1, 4, 5, 6]


def test_the_distance_control_pools_as_many_as_the_paper_by_distance_alone():
    paper = algorithm("paper")._select(population())
    dist = algorithm("distance")._select(population())
    assert paper.rank.tolist() == [1, 1, 5, 5, 1, 1, 2, 1, 2, 3, 4]
    assert dist.rank.tolist() == paper.rank.tolist()  # the rank column stays the Pareto front in (D, eta)
    assert np.flatnonzero(paper.in_pool).tolist() == [0, 1, 4, 5, 6, 7, 8]  # fronts 1 and 2
    # as many, by distance alone: the efficiency expert (1) and the mid-range 6 give way to 9 and 10
    assert np.flatnonzero(dist.in_pool).tolist() == [0, 4, 5, 7, 8, 9, 10]
    assert np.flatnonzero(dist.elite).tolist() == [0, 7]
    assert algorithm("distance").copies(dist, generation_rng(0, 1)).tolist() == [0, 7]
    assert algorithm("paper").copies(paper, generation_rng(0, 1)).tolist() == [0, 1]  # longest, most efficient


def test_the_distance_controls_tournament_compares_distance():
    share = {}
    for objective in ("paper", "distance"):
        alg = algorithm(objective, parents="tournament", tournament_size=8)
        pop = alg._select(population())
        a, b = alg.parents(pop, 1000, generation_rng(4, 1))
        assert set(a.tolist()) | set(b.tolist()) <= set(np.flatnonzero(pop.in_pool).tolist())
        assert np.all(a != b)
        share[objective] = np.isin(a, [0, 7]).mean()
    # 8 entrants from a pool of 7: a longest one (0 or 7) enters with probability 1 - (5/7)^8 = 0.93 and wins
    # under distance; under the paper's fronts it ties with the three others of front 1 and wins about 2/5
    assert share["distance"] > 0.88 and share["paper"] < 0.6, share


def test_the_neutral_control_ranks_nothing_and_draws_from_everyone():
    alg = algorithm("neutral")
    pop = alg._select(population())
    assert pop.in_pool.all() and not pop.elite.any()
    a, b = alg.parents(pop, 4000, generation_rng(7, 1))
    assert np.all(a != b)
    counts = np.bincount(np.concatenate([a, b]), minlength=D.size)
    # uniform: each of 8 members is 1/8 of 8000 draws (sd about 30); the failures (2, 3) as often as the longest
    assert np.all(np.abs(counts - 8000 / 11) < 120), counts  # 727 each, sd about 26
    copied = np.array([alg.copies(pop, generation_rng(s, 1)) for s in range(1100)])
    assert np.all(copied[:, 0] != copied[:, 1])
    assert np.all(np.abs(np.bincount(copied.ravel(), minlength=D.size) - 200) < 60)  # sd about 13


def test_the_controls_are_deterministic_and_keep_the_budget():
    import brachiate

    base = dataclasses.replace(preset("paper"), population=12, generations=3, seed=5)
    for objective in ("distance", "neutral"):
        config = dataclasses.replace(base, selection=dataclasses.replace(base.selection, objective=objective))
        one, two = brachiate.evolve(config), brachiate.evolve(config)
        assert one.individuals.equals(two.individuals)
        origin = one.individuals.column("origin").to_pylist()
        assert len(origin) == 36
        kept = "copy" if objective == "neutral" else "elite"
        assert origin.count(kept) == 4 and origin.count("child") == 20  # 2 copies + 10 children a generation


def test_an_unknown_control_is_refused_by_the_api_and_the_command(cli, tmp_path):
    with pytest.raises(ConfigError, match="objective must be one of paper, distance, neutral"):
        EvolveConfig(selection=dataclasses.replace(preset("paper").selection, objective="efficiency"))
    with pytest.raises(ConfigError, match="neutral"):
        EvolveConfig(selection=dataclasses.replace(preset("paper").selection, objective="neutral",
                                                   stable_rule="reserve"))
    r = subprocess.run([cli, "evolve", "--set", "selection.objective=fitness", "--out", str(tmp_path / "r")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "brachiate: error: [selection] objective must be one of paper, distance, neutral, got 'fitness'"]
    assert not (tmp_path / "r").exists()
