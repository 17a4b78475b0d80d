"""The reference cases of tests/data/simulate_cases.json are reproduced to the tolerances they state."""

from __future__ import annotations

import math

import numpy as np
import pytest

import brachiate
from brachiate import dynamics as dyn
from brachiate.simulation import DEFAULT_DT

from .conftest import load_vectors, number

VECTORS = load_vectors()
CASES = VECTORS["cases"]
TOL = VECTORS["tolerance"]
REF_DT = 2.5e-4  # the step the reference implementation used (the file's "about")
# The reference ends `inverted` and `ceiling` runs at the end of the step that
# contains the event, and counts energy_total to there; docs/model.md (Stops) locates those
# stops inside the step (as we do), so energy_total differs by part of a step.
UNLOCATED_IN_REFERENCE = ("inverted", "ceiling")


def rel(a: float, b: float) -> float:
    if a == b:
        return 0.0
    if b == 0 or math.isinf(b):
        return math.inf
    return abs(a - b) / abs(b)


@pytest.fixture(scope="module", params=[REF_DT, DEFAULT_DT], ids=["ref_dt", "default_dt"])
def results(request):
    return {c["name"]: brachiate.simulate(c["genome"], body=VECTORS["body"], dt=request.param) for c in CASES}


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_case_measures(case, results):
    r = results[case["name"]]
    e = case["expected"]
    assert r.stop_reason == e["stop_reason"]
    assert r.swings == e["swings"]
    assert rel(r.distance, number(e["distance"])) <= TOL["distance_rel"]
    assert rel(r.energy, number(e["energy"])) <= TOL["energy_rel"]
    assert rel(r.efficiency, number(e["efficiency"])) <= TOL["energy_rel"] + TOL["distance_rel"]
    assert rel(r.periodicity, number(e["periodicity"])) <= TOL["periodicity_rel"]
    assert rel(r.cost_of_transport, number(e["cost_of_transport"])) <= TOL["energy_rel"] + TOL["distance_rel"]
    if e["stop_reason"] not in UNLOCATED_IN_REFERENCE:
        assert rel(r.energy_total, number(e["energy_total"])) <= TOL["energy_rel"]
    assert len(r.grabs) == len(e["grabs"])
    for got, want in zip(r.grabs, e["grabs"], strict=False):
        assert abs(got.t - want["t"]) <= TOL["grab_t_abs"]
        assert abs(got.x - want["x"]) <= TOL["grab_x_abs"]
        assert abs(got.alpha - want["alpha"]) <= TOL["grab_angle_abs"]
        assert abs(got.theta - want["theta"]) <= TOL["grab_angle_abs"]
        assert abs(got.omega - want["omega"]) <= TOL["grab_omega_abs"]


@pytest.mark.parametrize(
    "case",
    [c for c in CASES if c["expected"]["stop_reason"] in UNLOCATED_IN_REFERENCE],
    ids=lambda c: c["name"],
)
def test_reference_energy_total_is_the_step_end_of_our_located_stop(case):
    """Where the reference's energy_total differs from ours, it is exactly our run carried to the step's end.

    That pins the difference on one convention (the reference does not locate
    `inverted`/`ceiling` inside the step) and nothing else; ours converges as
    the step shrinks.
    """
    r = brachiate.simulate(case["genome"], dt=REF_DT, record=True, record_every=1)
    tr = r.trajectory
    i = len(tr) - 2  # the last full step before the located stop
    swing_start = r.grabs[-1].t if r.grabs else 0.0
    n = round((tr.t[i] - swing_start) / REF_DT)
    k = dyn.model_constants(r.body)
    y = (tr.phi_s[i], tr.theta[i], tr.phi_f[i], tr.omega_s[i], tr.omega_t[i], tr.omega_f[i], tr.energy[i])
    end = dyn.rk4_step(k, np.asarray(case["genome"]), n, round(0.15 / REF_DT), REF_DT, REF_DT, y)
    # (to 1e-6, not to rounding: the reference integrates the energy across power kinks as plain RK4 does)
    assert rel(end[6], case["expected"]["energy_total"]) < 1e-6
    assert r.energy_total < end[6]
    finer = brachiate.simulate(case["genome"], dt=REF_DT / 4)
    assert rel(r.energy_total, finer.energy_total) < 1e-6
