"""Genome bounds, the smooth random first population, and the variation operators (docs/model.md, Evolution)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import brachiate
from brachiate.evolution.operators import crossover, mutate, reflect
from brachiate.genome import GENE_NAMES, BoundsError, GenomeBounds, random_population, split, torques


def test_gene_names_are_the_contract():
    assert GENE_NAMES[:4] == ("alpha0", "theta0", "omega0", "A0")
    assert GENE_NAMES[13] == "A10" and GENE_NAMES[14] == "B0" and GENE_NAMES[-1] == "B10"


def test_first_population_lies_within_the_bounds():
    b = GenomeBounds(torque_max=1.5)
    p = random_population(np.random.default_rng(0), 500, b)
    assert p.shape == (500, 25)
    assert np.all(p >= b.lower) and np.all(p <= b.upper)
    # and fills them: the initial states are uniform
    assert p[:, 0].min() < 0.1 and p[:, 0].max() > 1.5
    assert np.abs(torques(p)).max() == pytest.approx(1.5)


def test_torque_curves_are_smooth_random_walks():
    """The second differences (slope changes) stay within the turbulence, except where a bound reflects."""
    b = GenomeBounds(torque_max=1.0, walk_slope=0.3, walk_turbulence=0.1)
    p = random_population(np.random.default_rng(1), 2000, b)
    curves = np.vstack(split(p)[1:])
    second = np.diff(curves, n=2, axis=1)
    touched = np.abs(curves) >= 1.0 - 1e-12
    free = ~(touched[:, :-2] | touched[:, 1:-1] | touched[:, 2:])
    assert np.abs(second[free]).max() <= 0.1 + 1e-12
    # a white-noise curve of the same range would have second differences up to 4
    assert np.abs(np.diff(curves, axis=1)).max() <= 0.3 + 10 * 0.1 + 1e-12


def test_about_half_of_a_random_first_generation_moves():
    """The default bounds are chosen so, as in the paper (docs/model.md, What the paper reports; docs/evolution.md)."""
    fractions = []
    for seed in range(5):
        p = random_population(np.random.default_rng(seed), 100, GenomeBounds())
        fractions.append(np.mean(brachiate.evaluate(p)["distance"] > 0))
    assert 0.42 <= np.mean(fractions) <= 0.62


@pytest.mark.parametrize(
    "kwargs",
    [{"alpha0": (1.0, 0.5)}, {"alpha0": (0.0, 1.0)}, {"torque_max": -1.0}, {"omega0": (0, float("nan"))}],
)
def test_bad_bounds_are_refused(kwargs):
    with pytest.raises(BoundsError):
        GenomeBounds(**kwargs)


@given(st.integers(0, 2**32 - 1), st.sampled_from(["one_point", "two_point", "uniform", "blend"]))
@settings(max_examples=40, deadline=None)
def test_a_child_takes_every_gene_from_between_its_parents(seed, kind):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(8, 25)), rng.normal(size=(8, 25))
    c = crossover(kind, a, b, rng)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    assert np.all((c >= lo) & (c <= hi))
    if kind != "blend":
        assert np.all((c == a) | (c == b))


def test_one_point_crossover_cuts_once():
    rng = np.random.default_rng(3)
    a, b = np.zeros((200, 25)), np.ones((200, 25))
    c = crossover("one_point", a, b, rng)
    changes = np.abs(np.diff(c, axis=1)).sum(axis=1)
    assert np.all(changes == 1)  # every child has one cut, a head of a and a tail of b


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_mutation_stays_within_the_bounds(seed):
    rng = np.random.default_rng(seed)
    b = GenomeBounds()
    x = random_population(rng, 20, b)
    y = mutate("gaussian", x, b.lower, b.upper, rng, rate=0.5, scale=3.0)
    assert np.all(y >= b.lower) and np.all(y <= b.upper)
    assert np.array_equal(mutate("none", x, b.lower, b.upper, rng, rate=0.5, scale=3.0), x)


def test_reflect_is_a_fold_at_the_walls():
    lo, hi = np.array([0.0]), np.array([1.0])
    assert reflect(np.array([1.25]), lo, hi)[0] == pytest.approx(0.75)
    assert reflect(np.array([-0.25]), lo, hi)[0] == pytest.approx(0.25)
    assert reflect(np.array([2.25]), lo, hi)[0] == pytest.approx(0.25)
