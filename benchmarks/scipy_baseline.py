"""The simulator as one would write it with scipy: `solve_ivp` (RK45, rtol 1e-9) and its events.

A baseline for speed and a cross-check of accuracy, written independently of
`brachiate.dynamics` from docs/model.md (plain Python, numpy arrays). It is
"straightforward" on purpose: one `solve_ivp` call per phase of a swing, the
torque a Python function of time, the events as Python functions.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from brachiate.body import get_body
from brachiate.genome import split


def simulate(genome, *, body="paper", rtol=1e-9, atol=1e-12, max_swings=60, swing_time_max=2.0, knot_dt=0.15):
    """Distance, energy up to the last grab, swings and stop reason of one genome."""
    b = get_body(body)
    L, c, ma, Ia = b.arm_length, b.arm_com, b.arm_mass, b.arm_inertia
    d, mt, It, g = b.torso_com, b.torso_mass, b.torso_inertia, b.gravity
    genome = np.asarray(genome, float)
    knots_t = np.arange(11) * knot_dt
    _, a_knots, b_knots = split(genome)

    def torques(t):
        if t > knots_t[-1]:
            return 0.0, 0.0
        return float(np.interp(t, knots_t, a_knots)), float(np.interp(t, knots_t, b_knots))

    def rhs(t, y):
        ps, th, pf, ws, wt, wf, _ = y
        ta, tb = torques(t)
        M = np.array(
            [
                [ma * (L - c) ** 2 + Ia + (mt + ma) * L**2, mt * L * d * math.cos(ps - th),
                 -ma * L * c * math.cos(ps - pf)],
                [mt * L * d * math.cos(ps - th), mt * d**2 + It, 0.0],
                [-ma * L * c * math.cos(ps - pf), 0.0, ma * c**2 + Ia],
            ]
        )
        rhs_ = np.array(
            [
                ta - mt * L * d * math.sin(ps - th) * wt**2 + ma * L * c * math.sin(ps - pf) * wf**2
                - g * (ma * (L - c) + (mt + ma) * L) * math.sin(ps),
                -ta - tb + mt * L * d * math.sin(ps - th) * ws**2 - g * mt * d * math.sin(th),
                tb - ma * L * c * math.sin(ps - pf) * ws**2 + g * ma * c * math.sin(pf),
            ]
        )
        acc = np.linalg.solve(M, rhs_)
        power = abs(ta * (ws - wt)) + abs(tb * (wf - wt))
        return [ws, wt, wf, acc[0], acc[1], acc[2], power]

    def hand(t, y):
        return L * (math.cos(y[2]) - math.cos(y[0]))

    def inverted(t, y):
        return math.cos(y[1])

    def ceiling(t, y):
        return math.cos(y[0])

    for ev in (inverted, ceiling):
        ev.terminal, ev.direction = True, -1
    down = lambda t, y: hand(t, y)  # noqa: E731
    down.terminal, down.direction = True, -1
    up = lambda t, y: hand(t, y)  # noqa: E731
    up.terminal, up.direction = True, 1

    alpha, theta, omega = split(genome).start
    hold, energy, energy_at_grab, swings = 0.0, 0.0, 0.0, 0
    stop = "timeout"
    while True:
        y = [-alpha, theta, alpha, 0.0, omega, 0.0, energy]
        t = 0.0
        grabbed = False
        # Phase 1: until the free hand has gone below the ceiling; phase 2: until it comes back up.
        for phase in (down, up):
            sol = solve_ivp(rhs, (t, swing_time_max), y, method="RK45", rtol=rtol, atol=atol,
                            events=(phase, inverted, ceiling))
            y, t = sol.y[:, -1], sol.t[-1]
            if len(sol.t_events[1]) or len(sol.t_events[2]):
                stop = "inverted" if len(sol.t_events[1]) else "ceiling"
                break
            if not len(sol.t_events[0]):
                stop = "timeout"
                break
            if phase is up:
                grabbed = True
        energy = y[6]
        if not grabbed:
            break
        ps, th, pf, ws, wt = y[:5]
        x_new = hold + L * (math.sin(ps) - math.sin(pf))
        if x_new <= hold + 1e-9:
            stop = "backward"
            break
        alpha = math.atan2(math.sin(ps), math.cos(ps))
        theta = math.atan2(math.sin(th), math.cos(th))
        omega = wt + mt * d * L * ws * math.cos(ps - th) / (It + mt * d * d)
        hold, energy_at_grab, swings = x_new, energy, swings + 1
        if swings >= max_swings:
            stop = "complete"
            break
    return {"distance": hold, "energy": energy_at_grab, "swings": swings, "stop_reason": stop}
