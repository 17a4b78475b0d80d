"""Periodic gaits: the return map, Newton's fixed points, multipliers, basin, continuation, passive search."""

from __future__ import annotations

import itertools
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import brachiate
from brachiate import return_map as per
from brachiate.genome import split, torques

ROOT = Path(__file__).resolve().parents[1]
GENOME = json.loads((ROOT / "examples" / "reference.json").read_text())["genome"]
START, TORQUES = split(GENOME).start, torques(GENOME)  # the reference genome's gene groups


def test_newton_finds_a_known_fixed_point_and_its_multipliers():
    """A nonlinear map built around s* with Jacobian A there: s* and eig(A) must come back to 1e-8."""
    s_star = np.array([0.7, -0.2, 1.3])
    rot = np.array([[0.6, -0.5, 0.0], [0.5, 0.6, 0.0], [0.0, 0.0, 1.7]])  # eigenvalues 0.6 ± 0.5i, 1.7
    basis = np.array([[1.0, 0.2, 0.1], [0.0, 1.0, 0.3], [0.1, 0.0, 1.0]])
    A = basis @ rot @ np.linalg.inv(basis)

    def P(s):
        d = s - s_star
        return s_star + A @ d + 0.3 * np.array([d[1] ** 2, d[0] * d[2], np.sin(d[0]) * d[1]])

    def J(s):  # central differences, as for the brachiator
        h = 1e-6
        return np.column_stack([(P(s + h * e) - P(s - h * e)) / (2 * h) for e in np.eye(3)])

    x, res, it, status = per.newton(lambda s: P(s) - s, lambda s: J(s) - np.eye(3), s_star + [0.2, -0.15, 0.1])
    assert status == "converged" and res < 1e-11
    assert np.allclose(x, s_star, rtol=0, atol=1e-8)
    mult = np.sort_complex(np.linalg.eigvals(J(x)))
    assert np.allclose(mult, np.sort_complex(np.array([0.6 - 0.5j, 0.6 + 0.5j, 1.7])), atol=1e-8)


def test_the_return_map_is_one_swing_of_simulate():
    run = brachiate.simulate(GENOME)
    step = per.swing(START, TORQUES)
    g = run.grabs[0]
    assert step.ok and np.array_equal(step.state, [g.alpha, g.theta, g.omega])
    assert step.distance == g.x and step.duration == g.t
    # the second swing starts where the first ended, at the new handhold
    step2 = per.swing(step.state, TORQUES)
    g2 = run.grabs[1]
    assert np.allclose(step2.state, [g2.alpha, g2.theta, g2.omega], rtol=0, atol=1e-12)
    assert step2.distance == pytest.approx(g2.x - g.x, abs=1e-12)
    fail = per.swing([1.5, 0.0, 30.0], TORQUES)
    assert not fail.ok and np.all(np.isnan(fail.state)) and fail.stop_reason != "grab"


@pytest.fixture(scope="module")
def reference_fixed_point():
    fp, start, k = per.nearest_fixed_point(GENOME)
    assert fp.converged, fp.status
    return fp


def test_sixty_swings_from_a_stable_fixed_point_stay_on_it(reference_fixed_point):
    fp = reference_fixed_point
    assert fp.stable and fp.residual < 1e-10
    states = per.grab_states(fp.state, TORQUES, swings=60)
    assert len(states) == 60
    assert np.abs(states - fp.state).max() < 1e-8


def test_a_perturbation_decays_as_the_largest_multiplier_says(reference_fixed_point):
    """Along the dominant eigenvector a small offset shrinks by |μ1| a swing (the multipliers are real here)."""
    fp = reference_fixed_point
    mu = fp.multipliers[0]
    assert abs(mu.imag) < 1e-12
    w, v = np.linalg.eig(fp.jacobian)
    e = np.real(v[:, np.argmax(np.abs(w))])
    states = per.grab_states(fp.state + 1e-5 * e, TORQUES, swings=12)
    dev = states - fp.state
    ratios = np.linalg.norm(dev[1:], axis=1) / np.linalg.norm(dev[:-1], axis=1)
    assert np.allclose(ratios[:8], abs(mu.real), rtol=2e-3)
    assert np.all(np.sign(dev[1:] @ e) == np.sign(mu.real) * np.sign(dev[:-1] @ e))  # it flips if μ1 < 0


def test_basin_counts_starts_that_converge(reference_fixed_point):
    b = per.basin(reference_fixed_point, TORQUES, samples=12, radius=(1e-3, 1e-3, 1e-3))
    assert b["converged"] == 12  # a tiny box around a stable gait: every start is drawn in
    far = per.basin(reference_fixed_point, TORQUES, samples=6, radius=(0.6, 0.6, 3.0), seed=1)
    assert far["converged"] < 6


def test_continuation_follows_the_fixed_point(reference_fixed_point):
    path = per.continuation(TORQUES, reference_fixed_point.state, to=1.33, steps=4)
    assert [round(p["arm_length"], 6) for p in path] == [1.37, 1.36, 1.35, 1.34, 1.33]
    assert all(p["converged"] for p in path)
    assert np.allclose(path[0]["fixed_point"], reference_fixed_point.state, atol=1e-9)
    d = [p["distance_per_swing"] for p in path]
    assert all(a > b for a, b in itertools.pairwise(d))  # shorter arms, shorter swings


def test_passive_search_reports_how_hard_it_looked():
    res = per.passive_search(alphas=[0.4, 0.7], thetas=[0.0], omegas=[-0.1, 1.7])
    assert res["starts"] == 4 and 0 <= res["converged"] <= res["swung"] <= 4
    for f in res["fixed_points"]:
        assert f["residual"] < 1e-9 and f["energy_per_swing"] == 0.0


def test_passive_cli_grid_sets_the_starts_and_a_bad_grid_is_one_line(cli):
    r = subprocess.run([cli, "passive", "--grid", "1x1x2", "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["starts"] == 2
    r = subprocess.run([cli, "passive", "--grid", "8x5"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == "" and r.stderr.count("\n") == 1, r.stderr
    assert r.stderr.startswith("brachiate: error: --grid must be three whole numbers"), r.stderr


def test_periodic_cli_json_and_the_fixed_point_as_a_genome(cli, tmp_path):
    r = subprocess.run([cli, "periodic", str(ROOT / "examples" / "reference.json"), "--json"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    for key in ("converged", "fixed_point", "residual", "multipliers", "stable", "distance_per_swing",
                "energy_per_swing", "start_distance"):
        assert key in doc, key
    assert doc["converged"] and doc["stable"] and len(doc["multipliers"]) == 3
    s = doc["fixed_point"]
    assert doc["start_distance"] == pytest.approx(np.linalg.norm(np.subtract(START, s)), rel=1e-12)
    g = tmp_path / "periodic.json"
    g.write_text(json.dumps({"genome": s + TORQUES.tolist()}))
    r = subprocess.run([cli, "simulate", str(g), "--json"], capture_output=True, text=True)
    grabs = json.loads(r.stdout)["grabs"]
    assert len(grabs) == 60
    for gr in grabs:
        assert np.allclose([gr["alpha"], gr["theta"], gr["omega"]], s, rtol=0, atol=1e-8)
    assert grabs[0]["x"] == pytest.approx(doc["distance_per_swing"], abs=1e-12)


def test_periodic_cli_bad_input(cli, tmp_path):
    r = subprocess.run([cli, "periodic", str(tmp_path / "none.json")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no such file" in r.stderr
    r = subprocess.run([cli, "periodic", str(ROOT / "examples" / "reference.json"), "--basin", "-1"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--basin" in r.stderr


def test_rotation_and_best_period_of_a_slowly_decaying_spiral():
    """A spiral that turns ~107° a swing looks period-3; the paper's measure calls it aperiodic."""
    from brachiate.return_map import best_period, lagged_periodicity, rotation_per_swing

    assert rotation_per_swing([-0.28 + 0.89j, -0.28 - 0.89j, 0.1]) == pytest.approx(107.46, abs=0.01)
    assert rotation_per_swing([0.9, 0.5, 0.1]) == 0.0
    base = np.array([[0.40, 0.0, 1.5], [0.43, -0.3, 1.2], [0.45, -0.08, 2.4]])
    states = np.array([base[j % 3] + 1e-3 * 0.9**j for j in range(61)])
    k, pk = best_period(states)
    assert k == 3 and pk > 1000 * lagged_periodicity(states, 1)
    assert lagged_periodicity(states, 1) == pytest.approx(60 / np.linalg.norm(np.diff(states, axis=0), axis=1).sum())


def test_a_fixed_point_is_a_periodic_orbit_of_every_period(reference_fixed_point):
    from brachiate.return_map import periodic_orbit

    fp = reference_fixed_point
    orbit = periodic_orbit(TORQUES, fp.state + 1e-4, 2)
    assert orbit.converged and np.allclose(orbit.state, fp.state, atol=1e-8)
    # the multipliers of P² are the squares of P's
    assert np.allclose(sorted(np.abs(orbit.multipliers)), sorted(np.abs(fp.multipliers) ** 2), rtol=1e-4, atol=1e-7)
    assert orbit.distance_per_swing == pytest.approx(2 * fp.distance_per_swing, rel=1e-9)
