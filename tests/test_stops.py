"""Every stop reason of docs/model.md (Stops) is reached by a constructed genome, and means what it says."""

from __future__ import annotations

import math

import numpy as np
import pytest

import brachiate
from brachiate.simulation import DEFAULT_DT

from .conftest import load_vectors

CASES = {c["name"]: c for c in load_vectors()["cases"]}


def genome(alpha, theta, omega, a=0.0, b=0.0):
    a = np.broadcast_to(np.asarray(a, float), (11,))
    b = np.broadcast_to(np.asarray(b, float), (11,))
    return np.concatenate([[alpha, theta, omega], a, b])


def test_timeout_a_passive_body_that_cannot_reach_the_next_hold():
    # Arms nearly together, no torque: the free hand never rises back to the ceiling in 2 s.
    r = brachiate.simulate(genome(0.05, 0.0, 0.0))
    assert r.stop_reason == "timeout"
    assert r.swings == 0 and r.distance == 0.0 and r.energy_total == 0.0
    assert r.sim_time == pytest.approx(2.0, abs=1e-12)


def test_backward_the_mirror_image_of_a_good_brachiator():
    g = np.asarray(CASES["complete_paperlike_T2"]["genome"])
    r = brachiate.simulate(-g)
    assert r.stop_reason == "backward" and r.swings == 0 and r.distance == 0.0


def test_complete_after_the_set_number_of_swings():
    g = CASES["complete_paperlike_T2"]["genome"]
    r = brachiate.simulate(g, settings=brachiate.Settings(max_swings=7))
    assert r.stop_reason == "complete" and r.swings == 7 and len(r.grabs) == 7
    assert r.sim_time == r.grabs[-1].t
    assert r.energy == r.energy_total  # nothing after the last grab


def test_inverted_a_torso_started_past_horizontal():
    r = brachiate.simulate(genome(0.8, 2.0, 0.0))
    assert r.stop_reason == "inverted" and r.sim_time == 0.0


def test_inverted_inside_a_swing_is_located_where_the_hip_passes_the_shoulder():
    # A strong constant torque between support arm and torso flips the torso over.
    r = brachiate.simulate(genome(0.8, 0.0, 0.0, a=-60.0), record=True, record_every=1)
    assert r.stop_reason == "inverted"
    theta = r.trajectory.theta[-1]
    assert abs(math.cos(theta)) < 1e-12  # the located instant, not a step's end
    assert 0.0 < r.sim_time < 2.0


def test_ceiling_a_shoulder_started_above_the_ceiling():
    r = brachiate.simulate(genome(1.7, 0.0, 0.0))
    assert r.stop_reason == "ceiling" and r.sim_time == 0.0


def test_ceiling_inside_a_swing_is_located_where_the_shoulder_crosses():
    r = brachiate.simulate(CASES["fails_ceiling"]["genome"], record=True, record_every=1)
    assert r.stop_reason == "ceiling"
    assert abs(math.cos(r.trajectory.phi_s[-1])) < 1e-12


def test_numerical_a_torque_too_large_to_stay_finite():
    r = brachiate.simulate(genome(0.8, 0.0, 0.0, a=1e300, b=-1e300))
    assert r.stop_reason == "numerical"
    assert r.swings == 0 and r.distance == 0.0


def test_a_free_hand_rising_before_it_has_been_below_is_no_grab():
    # Motor B lifts the released rear hand straight up through the ceiling: that is not a grab.
    r = brachiate.simulate(genome(0.5, 0.0, 0.0, b=-20.0), record=True, record_every=1)
    tr = r.trajectory
    height = brachiate.get_body("paper").arm_length * (np.cos(tr.phi_f[:5]) - np.cos(tr.phi_s[:5]))
    assert height[1] > 0  # it went up first
    assert r.swings == 0 or r.grabs[0].t > tr.t[4]


def test_grab_instant_is_found_inside_the_step():
    r = brachiate.simulate(CASES["complete_paperlike_T2"]["genome"], record=True, record_every=1)
    L = r.body.arm_length
    tr = r.trajectory
    at_grab = np.flatnonzero(np.diff(tr.swing) == 1)  # samples just before each new swing
    assert len(at_grab) == 60
    heights = L * (np.cos(tr.phi_f[at_grab]) - np.cos(tr.phi_s[at_grab]))
    assert np.max(np.abs(heights)) < 1e-12
    # and the instants are not on the step grid
    starts = np.concatenate([[0.0], [g.t for g in r.grabs[:-1]]])
    fractions = ((np.array([g.t for g in r.grabs]) - starts) / DEFAULT_DT) % 1.0
    assert np.any((fractions > 1e-6) & (fractions < 1 - 1e-6))
