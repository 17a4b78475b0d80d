"""The one hypervolume (moocore's, in the unit square) and its two named normalisations: exact areas of known
fronts, +inf efficiency, points on an axis, dominated points, and agreement with a sweep written here and
with the run loop's former computation (pymoo's HV), to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from brachiate.evolution import hv

C = 164.4  # the paper body's distance ceiling [m], 2 L × 60 swings


def _sweep(points) -> float:
    """The area from (0, 0) under maximised points, by a sweep from the largest x down: each strip between
    consecutive x is as high as the best y to its right."""
    area, best, x_prev = 0.0, 0.0, None
    for x, y in sorted((float(x), float(y)) for x, y in points if x > 0 and y > 0)[::-1]:
        if x_prev is not None:
            area += (x_prev - x) * best
        best, x_prev = max(best, y), x
    return area + (x_prev or 0.0) * best


def test_a_known_front_has_its_exact_area_under_each_normalisation():
    d, e = [C / 2, C], [3.0, 1.0]  # (0.5, 3 m/J) and (1, 1 m/J) of the ceiling
    assert hv.hypervolume(hv.normalise(d, e, C)) == 0.5 * 0.75 + 0.5 * 0.5  # u(3) = 3/4, u(1) = 1/2
    assert hv.hypervolume(hv.capped(d, e, ceiling=C, cap=4.0)) == 0.5 * 0.75 + 0.5 * 0.25
    # the cap at 1 m/J saturates: both reach the top, and the longer dominates the whole square
    assert hv.hypervolume(hv.capped(d, e, ceiling=C, cap=1.0)) == 1.0


def test_infinite_efficiency_is_the_top_of_the_square_under_both():
    assert hv.hypervolume(hv.normalise([C], [np.inf], C)) == 1.0
    assert hv.hypervolume(hv.capped([C], [np.inf], ceiling=C, cap=1.0)) == 1.0
    assert hv.hypervolume(hv.normalise([C / 2], [np.inf], C)) == 0.5


def test_points_on_an_axis_add_nothing():
    on_axes = ([0.0, C, 0.0], [5.0, 0.0, 0.0])
    assert hv.hypervolume(hv.normalise(*on_axes, C)) == 0.0
    assert hv.hypervolume(hv.capped(*on_axes, ceiling=C, cap=1.0)) == 0.0
    assert hv.hypervolume(np.zeros((0, 2))) == 0.0
    alone = hv.hypervolume(hv.normalise([C / 2], [1.0], C))
    assert alone == 0.25
    assert hv.hypervolume(hv.normalise([C / 2, *on_axes[0]], [1.0, *on_axes[1]], C)) == alone


def test_dominated_points_add_nothing():
    front = np.array([[0.5, 0.9], [0.8, 0.4], [1.0, 0.1]])
    dominated = np.array([[0.4, 0.9], [0.5, 0.3], [0.7, 0.4], [0.2, 0.05]])
    assert hv.hypervolume(np.vstack([front, dominated])) == hv.hypervolume(front)
    assert hv.hypervolume(np.vstack([front, front])) == hv.hypervolume(front)  # repeats, too


def test_it_agrees_with_a_sweep_and_with_the_former_computation_to_the_bit():
    from pymoo.indicators.hv import HV  # what the run loop computed generations.parquet's hypervolumes with

    rng = np.random.default_rng(7)
    for k in rng.integers(1, 40, size=300):
        p = rng.random((k, 2))
        p[rng.random(k) < 0.1, 0] = 0.0  # some on the efficiency axis
        p[rng.random(k) < 0.1, 1] = 1.0  # some at +inf efficiency
        p = np.round(p, int(rng.integers(1, 6)))  # ties of distance or efficiency
        area = hv.hypervolume(p)
        assert area == pytest.approx(_sweep(p), rel=1e-12, abs=1e-15)
        q = p[(p[:, 0] > 0) & (p[:, 1] > 0)]
        assert area == (float(HV(ref_point=np.zeros(2))(-q)) if len(q) else 0.0)


def test_the_capped_normalisation_refuses_unpaired_measures():
    with pytest.raises(ValueError, match="same length"):
        hv.capped([1.0, 2.0], [1.0], ceiling=C, cap=1.0)
