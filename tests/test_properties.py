"""Any 25 finite numbers give a result with a stop reason and measures as docs/model.md (Measures) defines them."""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import brachiate

finite = st.floats(allow_nan=False, allow_infinity=False)
plausible = st.floats(min_value=-5, max_value=5)
angles = st.tuples(st.floats(0.05, 1.55), st.floats(-0.5, 0.5), st.floats(-2, 2))

any_genome = st.lists(finite, min_size=25, max_size=25)
near_genome = st.builds(lambda s, t: list(s) + t, angles, st.lists(plausible, min_size=22, max_size=22))


def check_measures(r: brachiate.Result) -> None:
    assert r.stop_reason in brachiate.STOP_REASONS
    assert 0 <= r.swings <= r.settings.max_swings
    assert (r.stop_reason == "complete") == (r.swings == r.settings.max_swings)
    assert len(r.grabs) == r.swings == len(r.swing_durations)
    xs = [0.0] + [g.x for g in r.grabs]
    assert all(b > a for a, b in itertools.pairwise(xs))  # every counted grab is forward
    assert r.distance == xs[-1]
    assert r.distance <= 2 * r.body.arm_length * r.swings + 1e-12  # a swing spans at most 2 L
    assert all(0.0 < d <= r.settings.swing_time_max for d in r.swing_durations)
    assert 0.0 <= r.energy <= r.energy_total
    assert math.isfinite(r.sim_time) and r.sim_time >= 0.0
    if r.distance == 0.0:
        assert r.efficiency == 0.0 and r.energy == 0.0 and math.isinf(r.cost_of_transport)
        assert r.periodicity == 0.0
    else:
        assert r.efficiency == (r.distance / r.energy if r.energy > 0 else math.inf)
        assert r.periodicity > 0.0
    for g in r.grabs:
        assert 0.0 < g.alpha < math.pi / 2 and abs(g.theta) <= math.pi / 2


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(any_genome)
@example([1.6094661642788898e191] + [0.0] * 24)  # found by hypothesis: its first grab's state step overflowed
def test_any_finite_genome_gives_a_well_formed_result(genome):
    check_measures(brachiate.simulate(genome))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(near_genome)
def test_genomes_in_the_search_range_give_well_formed_results(genome):
    r = brachiate.simulate(genome)
    check_measures(r)
    # evaluate and simulate are the same simulation
    m = brachiate.evaluate(np.array([genome]))
    assert m["distance"][0] == r.distance and m["energy_total"][0] == r.energy_total
    assert m["stop_reason"][0] == r.stop_reason and m["periodicity"][0] == r.periodicity
