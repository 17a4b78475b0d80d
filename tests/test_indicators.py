"""The front indicators (brachiate.analysis.indicators) against values worked out by hand here.

Each indicator is a library's (moocore); the tests check that the map into
the unit square, +inf efficiency, empty fronts and the orientation (both
objectives maximised) reach the library as intended, on fronts small enough
to compute by hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymoo.indicators.hv import HV

from brachiate import Settings
from brachiate.analysis import indicators as ind

CEILING = 164.4


def _front(points):
    """(distance [m], efficiency [m/J]) whose normalised points are `points`: u = η/(η+1) -> η = u/(1−u)."""
    p = np.asarray(points, float)
    u = p[:, 1]
    with np.errstate(divide="ignore"):
        eta = np.where(u == 1.0, np.inf, u / (1.0 - u))
    return p[:, 0] * CEILING, eta


# A three-point staircase in the normalised square, and its area by rectangles from (0, 0):
# [0, 0.2] x [0, 0.8] + [0.2, 0.5] x [0, 0.5] + [0.5, 0.8] x [0, 0.2].
SQUARE = [(0.2, 0.8), (0.5, 0.5), (0.8, 0.2)]
SQUARE_HV = 0.2 * 0.8 + 0.3 * 0.5 + 0.3 * 0.2  # 0.37


def test_ceiling_of_the_bodies():
    assert ind.distance_ceiling("paper") == pytest.approx(164.4)
    assert ind.distance_ceiling("gibbon") == pytest.approx(110.4)
    assert ind.distance_ceiling("paper", Settings(max_swings=10)) == pytest.approx(27.4)


def test_normalise_maps_efficiency_without_saturating():
    n = ind.normalise([0.0, 82.2, 164.4, 100.0, 100.0], [0.0, 1.0, 5.0, 10.0, math.inf], CEILING)
    assert n[:, 0] == pytest.approx([0.0, 0.5, 1.0, 100 / 164.4, 100 / 164.4])
    assert n[:, 1] == pytest.approx([0.0, 0.5, 5 / 6, 10 / 11, 1.0])
    # strictly increasing above the old cap of 1 m/J: 2, 5, 10 m/J stay apart
    u = ind.normalise([1.0] * 4, [1.0, 2.0, 5.0, 10.0], CEILING)[:, 1]
    assert np.all(np.diff(u) > 0)
    # the inverse
    d, e = ind.denormalise(n, CEILING)
    assert d == pytest.approx([0.0, 82.2, 164.4, 100.0, 100.0])
    assert e[:4] == pytest.approx([0.0, 1.0, 5.0, 10.0]) and e[4] == math.inf


def test_normalise_refuses_what_is_not_a_measure():
    with pytest.raises(ValueError, match="ceiling"):
        ind.normalise([120.0], [1.0], 110.4)  # a paper-body distance against the gibbon's ceiling
    with pytest.raises(ValueError, match="NaN"):
        ind.normalise([1.0], [math.nan], CEILING)
    with pytest.raises(ValueError, match=">= 0"):
        ind.normalise([1.0], [-1.0], CEILING)
    with pytest.raises(ValueError, match="same length"):
        ind.normalise([1.0, 2.0], [1.0], CEILING)
    with pytest.raises(ValueError, match="ceiling"):
        ind.normalise([1.0], [1.0], 0.0)


def test_hypervolume_by_rectangles():
    d, e = _front(SQUARE)
    assert ind.hypervolume(d, e, CEILING) == pytest.approx(SQUARE_HV, abs=1e-12)
    # pymoo's HV on the same square (minimised, hence negated) agrees
    assert HV(ref_point=np.zeros(2))(-np.array(SQUARE)) == pytest.approx(SQUARE_HV, abs=1e-12)
    # dominated points and points on an axis add nothing; order does not matter
    d2, e2 = _front(SQUARE + [(0.1, 0.1), (0.5, 0.5), (0.0, 0.9), (0.9, 0.0)])
    assert ind.hypervolume(d2[::-1], e2[::-1], CEILING) == pytest.approx(SQUARE_HV, abs=1e-12)


def test_hypervolume_with_infinite_efficiency_and_empty():
    # a brachiator at +inf efficiency is the full height: [0, 0.3] x [0, 1] + [0.3, 0.8] x [0, 0.2]
    d, e = _front([(0.3, 1.0), (0.8, 0.2)])
    assert e[0] == math.inf
    assert ind.hypervolume(d, e, CEILING) == pytest.approx(0.3 + 0.5 * 0.2, abs=1e-12)
    assert ind.hypervolume([], [], CEILING) == 0.0
    assert ind.hypervolume([0.0, 10.0], [5.0, 0.0], CEILING) == 0.0


def test_igd_plus_against_itself_and_a_shifted_copy():
    d, e = _front(SQUARE)
    assert ind.igd_plus(d, e, d, e, CEILING) == pytest.approx(0.0, abs=1e-15)
    # every point 0.05 of the ceiling shorter: each reference point's nearest shortfall is 0.05
    # (the neighbours are 0.3 away in efficiency), so the mean is 0.05
    assert ind.igd_plus(d - 0.05 * CEILING, e, d, e, CEILING) == pytest.approx(0.05, abs=1e-12)
    # shorter by 0.03 and less efficient by 0.04 (normalised): each shortfall is the hypotenuse 0.05
    ds, es = _front([(x - 0.03, y - 0.04) for x, y in SQUARE])
    assert ind.igd_plus(ds, es, d, e, CEILING) == pytest.approx(0.05, abs=1e-12)
    # a front that dominates the reference has IGD+ 0 (IGD would not)
    du, eu = _front([(x + 0.1, y + 0.1) for x, y in SQUARE])
    assert ind.igd_plus(du, eu, d, e, CEILING) == pytest.approx(0.0, abs=1e-15)


def test_igd_plus_infinite_efficiency_and_empty():
    d, e = _front([(0.3, 1.0), (0.8, 0.2)])
    assert ind.igd_plus(d, e, d, e, CEILING) == pytest.approx(0.0, abs=1e-15)
    # the +inf point replaced by one at 1 m/J (u = 0.5): its reference point is 0.5 short
    assert ind.igd_plus(d, [1.0, e[1]], d, e, CEILING) == pytest.approx(0.5 / 2, abs=1e-12)
    assert ind.igd_plus([], [], d, e, CEILING) == math.inf
    with pytest.raises(ValueError, match="reference front is empty"):
        ind.igd_plus(d, e, [], [], CEILING)


def test_epsilon_of_shifted_copies():
    d, e = _front(SQUARE)
    assert ind.epsilon(d, e, d, e, CEILING) == pytest.approx(0.0, abs=1e-15)
    ds, es = _front([(x - 0.03, y - 0.04) for x, y in SQUARE])
    assert ind.epsilon(ds, es, d, e, CEILING) == pytest.approx(0.04, abs=1e-12)  # the larger shortfall
    du, eu = _front([(x + 0.1, y + 0.1) for x, y in SQUARE])
    assert ind.epsilon(du, eu, d, e, CEILING) == pytest.approx(-0.1, abs=1e-12)
    assert ind.epsilon([], [], d, e, CEILING) == math.inf
    with pytest.raises(ValueError, match="reference front is empty"):
        ind.epsilon(d, e, [], [], CEILING)


def test_attainment_surfaces_of_three_runs():
    a = _front(SQUARE)
    b = _front([(0.1, 0.9), (0.6, 0.3)])
    surfaces = ind.attainment_surfaces([a, b, ([], [])], CEILING, normalised=True)
    assert sorted(surfaces) == [1, 2, 3]
    # k = 1: what either run attained (the union's non-dominated points)
    assert surfaces[1] == pytest.approx(np.array([(0.1, 0.9), (0.2, 0.8), (0.5, 0.5), (0.6, 0.3), (0.8, 0.2)]))
    # k = 2: what both attained, the corners of the intersection of their dominated regions
    assert surfaces[2] == pytest.approx(np.array([(0.1, 0.8), (0.5, 0.3), (0.6, 0.2)]))
    # k = 3: the empty run attains nothing, so no point is attained by all three
    assert surfaces[3].shape == (0, 2)
    # in measure units, with the map inverted
    dist = ind.attainment_surfaces([a, b, ([], [])], CEILING)
    assert dist[2][:, 0] == pytest.approx([0.1 * CEILING, 0.5 * CEILING, 0.6 * CEILING])
    assert dist[2][:, 1] == pytest.approx([4.0, 3 / 7, 0.25])
    assert ind.attainment_surfaces([], CEILING) == {}


def test_staircase():
    xs, ys = ind.staircase([131.52, 32.88, 82.2, 10.0], [0.25, 4.0, 1.0, 0.1])
    assert list(xs) == [0.0, 32.88, 32.88, 82.2, 82.2, 131.52, 131.52]
    assert list(ys) == [4.0, 4.0, 1.0, 1.0, 0.25, 0.25, 0.0]
    xs, ys = ind.staircase([], [])
    assert xs.size == ys.size == 0
