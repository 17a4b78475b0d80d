"""Physics against physics: conservation, convergence, symmetry, a known limit, an independent engine."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

import brachiate
from brachiate import dynamics as dyn
from brachiate.body import PRESETS
from brachiate.simulation import DEFAULT_DT

from .conftest import load_vectors

CASES = {c["name"]: c for c in load_vectors()["cases"]}
PAPER = PRESETS["paper"]
K = dyn.model_constants(PAPER)
SPK = round(0.15 / DEFAULT_DT)


@njit
def _free_swing(k, genome, y, dt, spk, n_steps, out):
    """Integrate the swing equations with no events (the hand passes through the ceiling)."""
    for n in range(n_steps):
        y = dyn.rk4_step(k, genome, n, spk, dt, dt, y)
        for j in range(7):
            out[n, j] = y[j]


def free_swing(genome, y0, dt=DEFAULT_DT, seconds=60.0):
    n = round(seconds / dt)
    out = np.zeros((n, 7))
    _free_swing(K, np.asarray(genome, float), tuple(y0), dt, round(0.15 / dt), n, out)
    return out


def lowest_energy(body):
    # Every centre of mass straight below the shoulder, the shoulder straight below the hand.
    return float(dyn.mechanical_energy(body, 0.0, 0.0, math.pi, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("y0", [(-0.9, 0.3, 0.9, 0.0, 1.5, 0.0, 0.0), (-0.4, -0.2, 1.2, 0.5, -2.0, 1.0, 0.0)])
def test_mechanical_energy_is_conserved_without_torque(y0):
    """Zero torque, no grab, 60 s at the default step: energy drifts < 1e-7 of the energy in motion."""
    out = free_swing(np.zeros(25), y0)
    e = dyn.mechanical_energy(PAPER, *(out[:, j] for j in range(6)))
    e0 = dyn.mechanical_energy(PAPER, *y0[:6])
    scale = e0 - lowest_energy(PAPER)
    assert scale > 1.0  # a real swing, not a body at rest
    drift = np.max(np.abs(e - e0)) / scale
    assert drift < 1e-7, drift
    assert np.all(out[:, 6] == 0.0)  # no motor, no motor energy


def test_motor_energy_bounds_the_mechanical_work():
    """|ΔE_mech| ≤ ∫|τ Δω| dt, with equality when every motor's power keeps one sign."""
    genome = np.zeros(25)
    genome[dyn.Gene.A0:dyn.Gene.B0] = 0.8  # motor A only, constant torque
    y0 = (-0.6, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0)
    out = free_swing(genome, y0, seconds=0.3)
    de = dyn.mechanical_energy(PAPER, *(out[-1, :6])) - dyn.mechanical_energy(PAPER, *y0[:6])
    # Over the first 0.3 s the relative rate of motor A keeps its sign (checked here), so work = energy.
    rel_rate = out[:, 3] - out[:, 4]
    assert np.all(rel_rate > 0) or np.all(rel_rate < 0)
    assert abs(abs(de) - out[-1, 6]) < 1e-8 * out[-1, 6]  # to the integrator's accuracy


def test_default_step_is_converged():
    """At the default step a 60-swing brachiator agrees with a 16x finer step: D to 1e-8, E to 1e-6."""
    genome = CASES["complete_paperlike_T2"]["genome"]
    a = brachiate.simulate(genome)
    b = brachiate.simulate(genome, dt=DEFAULT_DT / 16)
    assert a.swings == b.swings == 60
    assert abs(a.distance - b.distance) / b.distance < 1e-8
    assert abs(a.energy - b.energy) / b.energy < 1e-6


def test_distance_converges_at_fourth_order():
    """Halving the step divides the distance error by about 2^4 (classical RK4, no straddled kinks)."""
    genome = CASES["random_21_T1"]["genome"]
    ref = brachiate.simulate(genome, dt=6.25e-5).distance
    errs = [abs(brachiate.simulate(genome, dt=dt).distance - ref) for dt in (5e-3, 2.5e-3)]
    assert 10.0 < errs[0] / errs[1] < 24.0, errs


def test_energy_converges_at_high_order_across_power_kinks():
    """The kinks of |τ Δω| are located, so the energy converges like the mechanics, not at first order.

    Plain RK4 quadrature across the kinks gave a ratio of 9.5 per halving here; now about 26.
    """
    genome = CASES["random_21_T1"]["genome"]
    ref = brachiate.simulate(genome, dt=6.25e-5).energy
    errs = [abs(brachiate.simulate(genome, dt=dt).energy - ref) for dt in (5e-3, 2.5e-3)]
    assert errs[0] / errs[1] > 16.0, errs


def test_grab_keeps_torso_momentum_about_shoulder_and_never_adds_kinetic_energy():
    genome = CASES["complete_paperlike_T2"]["genome"]
    r = brachiate.simulate(genome, record=True, record_every=10_000)
    tr = r.trajectory
    L, d, mt, It = PAPER.arm_length, PAPER.torso_com, PAPER.torso_mass, PAPER.torso_inertia
    checked = 0
    for i in range(1, len(tr)):
        if tr.swing[i] != tr.swing[i - 1] + 1:
            continue
        before, after = i - 1, i  # the located grab, then the next swing's start
        assert tr.t[before] == tr.t[after]
        ps, th, ws, wt = tr.phi_s[before], tr.theta[before], tr.omega_s[before], tr.omega_t[before]
        # H_S = (I_t + m_t d^2) ω + m_t (r × v_S), with r = d e(θ), v_S = L ω_s e'(φs)
        h_before = (It + mt * d * d) * wt + mt * d * L * ws * math.cos(ps - th)
        h_after = (It + mt * d * d) * tr.omega_t[after]
        assert abs(h_after - h_before) <= 1e-12 * max(1.0, abs(h_before))
        assert tr.omega_s[after] == tr.omega_f[after] == 0.0
        def ke(j):
            at = (tr.phi_s[j], tr.theta[j], tr.phi_f[j])
            return (dyn.mechanical_energy(PAPER, *at, tr.omega_s[j], tr.omega_t[j], tr.omega_f[j])
                    - dyn.mechanical_energy(PAPER, *at, 0, 0, 0))

        assert ke(after) <= ke(before) + 1e-12
        checked += 1
    assert checked == 60


def test_mirrored_genome_gives_the_mirrored_motion():
    """x → −x: (α, θ, ω, A, B) → (−α, −θ, −ω, −A, −B) negates every angle at every step."""
    g = np.asarray(CASES["complete_paperlike_T2"]["genome"])
    m = -g
    a = brachiate.simulate(g, record=True, record_every=1)
    b = brachiate.simulate(m, record=True, record_every=1)
    first = a.trajectory.swing == 0
    n = int(first.sum())
    for name in ("phi_s", "theta", "phi_f", "omega_s", "omega_t", "omega_f"):
        np.testing.assert_allclose(getattr(b.trajectory, name)[:n], -getattr(a.trajectory, name)[:n], rtol=0,
                                   atol=1e-12)
    np.testing.assert_allclose(b.trajectory.energy[:n], a.trajectory.energy[:n], rtol=1e-13, atol=0)
    # The mirror image travels backwards: its first grab lands behind, at the same instant.
    assert b.stop_reason == "backward"
    assert b.swings == 0
    assert abs(b.sim_time - a.grabs[0].t) < 1e-12


def test_locked_body_swings_with_the_compound_pendulum_period():
    """Motors that hold the joints rigid make one compound pendulum about the hand.

    The holding torques are found at every stage from the equations of motion
    themselves (they are linear in the torques); the period of the rigid body
    must then be 4 sqrt(I_O / (M g r)) K(sin(A/2)) for amplitude A.
    """
    from scipy.special import ellipk

    body = PAPER
    rel_t, rel_f = 0.3, math.pi - 0.4  # torso and free arm angles relative to the support arm
    L, c, ma, Ia = body.arm_length, body.arm_com, body.arm_mass, body.arm_inertia
    d, mt, It, g = body.torso_com, body.torso_mass, body.torso_inertia, body.gravity

    # Rigid body about the hand, in the support arm's frame (φs = 0): centres of mass and inertia.
    def e(a):
        return np.array([math.sin(a), -math.cos(a)])

    coms = [((L - c) * e(0.0), ma, Ia), (L * e(0.0) + d * e(rel_t), mt, It), (L * e(0.0) - c * e(rel_f), ma, Ia)]
    mass = sum(m for _, m, _ in coms)
    r_cm = sum(m * p for p, m, _ in coms) / mass
    i_hand = sum(i + m * p @ p for p, m, i in coms)
    offset = math.atan2(r_cm[0], -r_cm[1])  # φs at equilibrium is −offset
    r = float(np.hypot(*r_cm))
    amplitude = 0.5
    expected = 4.0 * math.sqrt(i_hand / (mass * g * r)) * ellipk(math.sin(amplitude / 2) ** 2)

    def acc(ps, ws):
        th, pf = ps + rel_t, ps + rel_f
        args = (math.sin(ps), math.cos(ps), math.sin(th), math.cos(th), math.sin(pf), math.cos(pf), ws, ws, ws)
        a0 = np.array(dyn.derivative(K, *args, 0.0, 0.0)[:3])
        ja = np.array(dyn.derivative(K, *args, 1.0, 0.0)[:3]) - a0
        jb = np.array(dyn.derivative(K, *args, 0.0, 1.0)[:3]) - a0
        # Relative accelerations zero: θ¨ = φs¨ and φf¨ = φs¨.
        A = np.array([[ja[1] - ja[0], jb[1] - jb[0]], [ja[2] - ja[0], jb[2] - jb[0]]])
        tau = np.linalg.solve(A, -np.array([a0[1] - a0[0], a0[2] - a0[0]]))
        a = a0 + ja * tau[0] + jb * tau[1]
        assert abs(a[1] - a[0]) < 1e-9 and abs(a[2] - a[0]) < 1e-9
        return a[0]

    h = 1e-3
    ps, ws, t = amplitude - offset, 0.0, 0.0
    crossings = []
    prev = ps + offset
    while len(crossings) < 3:
        k1v, k1a = ws, acc(ps, ws)
        k2v, k2a = ws + h / 2 * k1a, acc(ps + h / 2 * k1v, ws + h / 2 * k1a)
        k3v, k3a = ws + h / 2 * k2a, acc(ps + h / 2 * k2v, ws + h / 2 * k2a)
        k4v, k4a = ws + h * k3a, acc(ps + h * k3v, ws + h * k3a)
        ps += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        ws += h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        t += h
        cur = ps + offset
        if prev > 0 >= cur or prev < 0 <= cur:
            crossings.append(t - h * cur / (cur - prev))
        prev = cur
    period = crossings[2] - crossings[0]
    assert abs(period - expected) / expected < 1e-5, (period, expected)
