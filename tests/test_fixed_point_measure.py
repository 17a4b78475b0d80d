"""The study's fourth periodicity measure (`brachiate study --measure fixed_point`): the grab states' distance
to the fixed point of the torques' return map, batched (`brachiate.orbit_periodicity.fixed_point_distances`),
on a stable gait of the ±1 N·m front started on its fixed point and off it; how a genome without a fixed
point or without a grab scores; the batched runs against `simulate`'s; an unknown measure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from brachiate import periodicity, simulate
from brachiate.genome import GenomeBounds
from brachiate.orbit_periodicity import MEASURES, fixed_point_distances, variants
from brachiate.return_map import run_grab_states, start_orbits

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def front():
    from brachiate.analysis.fronts import load_front

    return load_front(ROOT / "results" / "fronts" / "torque_max_1.parquet")


@pytest.fixture(scope="module")
def stable_gait(front):
    """The last 60-swing member of the front whose fixed point (Newton from its start) is stable, with its
    start moved onto that fixed point."""
    rows = np.flatnonzero(front.columns["complete"])[-20:]
    o = start_orbits(front.X[rows], body=front.body, settings=front.settings)
    j = int(np.flatnonzero(o.found & (o.spectral_radius < 1))[-1])
    g = front.X[rows[j]].copy()
    g[:3] = o.states[j]
    return g


def test_a_start_on_its_fixed_point_is_at_distance_zero_and_one_off_it_is_not(front, stable_gait):
    off = stable_gait.copy()
    off[0] -= 0.005  # α0 off the fixed point, inside its (small) basin: the run comes back from 0.005 away
    r = fixed_point_distances(np.array([stable_gait, off]), body=front.body, settings=front.settings)
    assert r.found.all() and np.array_equal(r.swings, [60, 60])
    assert np.allclose(r.states[0], stable_gait[:3], atol=1e-9) and np.allclose(r.states[1], r.states[0], atol=1e-9)
    assert r.distance[0] < 1e-9 < 1e-4 < r.distance[1] < 0.005
    assert r.periodicity[0] > 1e9 > r.periodicity[1] == pytest.approx(1 / r.distance[1])
    v = variants(np.array([stable_gait, off]), body=front.body, settings=front.settings, names=("fixed_point",))
    assert np.array_equal(v["fixed_point"], r.periodicity)


def test_no_fixed_point_in_the_bounds_or_no_grab_scores_zero(front, stable_gait):
    never = stable_gait.copy()
    never[3:] = 1.0  # both motors at +1 N·m throughout: no grab at all
    assert simulate(never, body=front.body, settings=front.settings).swings == 0
    r = fixed_point_distances(np.array([never, stable_gait]), body=front.body, settings=front.settings)
    assert not r.found[0] and np.isnan(r.distance[0]) and r.periodicity[0] == 0.0 and r.found[1]
    a = stable_gait[0]
    outside = GenomeBounds(alpha0=(0.05, a - 0.1))  # the same fixed point, now outside the start's bounds
    r = fixed_point_distances(stable_gait[None], body=front.body, settings=front.settings, bounds=outside)
    assert not r.found[0] and r.distance[0] == np.inf and r.periodicity[0] == 0.0 and r.swings[0] == 60


def test_the_batched_runs_are_simulates_and_give_the_variants_numbers(front):
    X = front.X[::30]
    states = run_grab_states(X, body=front.body, settings=front.settings)
    mine = variants(X, body=front.body, settings=front.settings, names=periodicity.VARIANTS)
    theirs = periodicity.variants(X, body=front.body, settings=front.settings)
    for i, g in enumerate(X):
        s = periodicity.states_of(g, body=front.body, settings=front.settings)
        assert np.array_equal(states[i, : len(s)], s) and np.isnan(states[i, len(s):]).all()
    for name in periodicity.VARIANTS:
        assert np.array_equal(mine[name], theirs[name])


def test_an_unknown_measure_names_the_allowed_ones():
    from brachiate.analysis.study import StudyError, check_measure

    assert MEASURES == ("paper", "steady", "scaled", "fixed_point")
    check_measure("fixed_point")
    with pytest.raises(StudyError, match="unknown measure 'wobbly' .allowed: paper, steady, scaled, fixed_point"):
        check_measure("wobbly")
    with pytest.raises(ValueError, match="allowed: paper, steady, scaled, fixed_point"):
        variants(np.zeros((0, 25)), names=("wobbly",))
