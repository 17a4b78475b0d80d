"""An independent engine: the same body in MuJoCo, RK4 at the same step, agrees with ours."""

from __future__ import annotations

import numpy as np
import pytest

import brachiate
from brachiate.simulation import DEFAULT_DT
from brachiate.validation import mujoco_model

from .conftest import load_vectors

CASES = {c["name"]: c for c in load_vectors()["cases"]}


@pytest.mark.parametrize("name", ["complete_paperlike_T2", "complete_longest_T10", "random_21_T1"])
def test_mujoco_agrees_over_several_swings(name):
    genome = CASES[name]["genome"]
    swings = 5
    mj = mujoco_model.run(genome, dt=DEFAULT_DT, swings=swings)
    ours = brachiate.simulate(genome, record=True, record_every=1)
    assert len(mj.grabs) == swings
    n = len(mj.t)
    tr = ours.trajectory
    np.testing.assert_allclose(tr.t[:n], mj.t, rtol=0, atol=1e-9)
    angles = np.stack([tr.phi_s[:n], tr.theta[:n], tr.phi_f[:n]], axis=1)
    assert np.max(np.abs(angles - mj.angles)) < 1e-9
    # MuJoCo runs a fixed time: it may have made fewer grabs
    for got, (t, x, alpha, theta, omega) in zip(ours.grabs, mj.grabs, strict=False):
        assert abs(got.t - t) < 1e-9
        assert abs(got.x - x) < 1e-9
        assert abs(got.alpha - alpha) < 1e-9
        assert abs(got.theta - theta) < 1e-9
        assert abs(got.omega - omega) < 1e-8


def test_mujoco_model_has_the_bodys_mass_and_inertia():
    import mujoco

    body = brachiate.get_body("gibbon")
    model, data = mujoco_model.build(body)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert np.isclose(model.body_mass.sum(), body.total_mass)
    mujoco.mj_forward(model, data)
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    assert np.isclose(model.body_inertia[torso][1], body.torso_inertia)
    assert np.isclose(data.xpos[torso][2], -body.arm_length)  # shoulder below the hand at qpos = 0
