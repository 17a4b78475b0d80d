"""The run loop (docs/model.md: swings, stops, measures) as a per-lane state machine: one brachiator, or many
in SIMD lanes.

A brachiator between two RK4 steps is a column of numbers (the *lane*: its
state, its torque line, its counters), kept in a flat float64 array ``z`` at
``z[field * stride + lane]``. A step is taken in two parts:

* `lane_step`, branch-free: the full RK4 step with series rotations, the end
  pose's sines and cosines, and a flag saying whether anything needs the
  general logic: an event reached (grab, inverted, ceiling), a kink in the
  motor power, a knot or the swing limit ahead, a rotation too large for the
  series, a state no longer finite. Unflagged lanes commit the step there and
  then. A loop of it over ``LANES`` lanes with a constant stride vectorizes
  (AVX2/AVX-512), and that is where the time goes.
* `slow_step`, for flagged lanes: the general logic, exactly as a scalar run
  loop would do it (event location, energy across kinks, the grab and impact,
  the next swing, the stops).

`run_brachiator` drives lane 0 of a work array of its own and `run_population` drives
``LANES`` per thread, refilling lanes as brachiators finish. Both call the
same two functions on each lane, and a lane's arithmetic does not depend on
its neighbours, so a brachiator's result is the same bit for bit however it
is run (tests/test_lanes.py).

The first call compiles all of this; with an empty JIT cache
`brachiate.jitcache` has a helper process compile `slow_step` meanwhile.

Within a swing, the sines and cosines of the angles are carried from step to
step by the same rotations the RK4 stages use, not recomputed by the library:
they agree with sin/cos of the carried angles to ~1e-15 (rounding), and they
are reset from the library at every swing's start.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit, types

from . import dynamics as dyn
from . import jitcache
from .dynamics import (
    EV_CEILING,
    EV_GRAB,
    EV_INVERTED,
    G_SIZE,
    K_IMPACT,
    K_L,
    R_DISTANCE,
    R_ENERGY,
    R_ENERGY_TOTAL,
    R_PERIODICITY,
    R_SIM_TIME,
    R_STEPS,
    R_STOP,
    R_SWINGS,
    R_TRAJ_ROWS,
    S_BACKWARD_TOL,
    S_DT,
    S_MAX_SWINGS,
    S_RECORD_EVERY,
    S_STEPS_MAX,
    S_STEPS_PER_KNOT,
    STOP_BACKWARD,
    STOP_CEILING,
    STOP_COMPLETE,
    STOP_INVERTED,
    STOP_NUMERICAL,
    STOP_TIMEOUT,
    T_SIZE,
    select,
)

_A1, _A2, _I8, _F8 = types.float64[::1], types.float64[:, ::1], types.int64, types.float64

LANES = 64  # brachiators advanced together per thread (8 AVX-512 vectors of doubles)

# --- fields of a lane ---------------------------------------------------------
# The state at the step's start: angles, rates, energy, then sin/cos of the angles.
Z_PS, Z_TH, Z_PF, Z_WS, Z_WT, Z_WF, Z_EN, Z_SP, Z_CP, Z_ST, Z_CT, Z_SF, Z_CF = range(13)
Z_Y = 13  # the step's candidate result, 13 fields in the same order
Z_TA = 26  # motor A's torque at the start of the current knot interval [N·m]
Z_DTA = 27  # its change over the interval
Z_TB = 28
Z_DTB = 29
Z_M = 30  # steps taken in the current knot interval
Z_N = 31  # steps taken in the current swing
Z_BELOW = 32  # 1 once the free hand has been below the ceiling this swing
Z_YBELOW = 33  # the same after the candidate step
Z_FLAG = 34  # 1: the candidate needs slow_step
Z_BIG = 35  # 1: a rotation exceeded dyn.SMALL_ROTATION (the candidate is not exact)
Z_STEPS = 36  # RK4 steps taken in the run, root-finding included
Z_ALPHA = 37  # the current swing's α
Z_PREV_A = 38  # the previous grab's (α, θ, ω⁺), for the periodicity sum
Z_PREV_T = 39
Z_PREV_W = 40
Z_HOLD = 41  # x of the current handhold [m]
Z_T_START = 42  # run time at this swing's start [s]
Z_E_GRAB = 43  # motor energy at the last forward grab [J]
Z_SWINGS = 44
Z_PSUM = 45  # Σ‖s_k − s_{k−1}‖
Z_ROW = 46  # trajectory rows written
Z_LIVE = 47  # 1 while the brachiator runs
Z_SIZE = 48
WORK_SIZE = Z_SIZE * LANES  # the work array of run_brachiator and of one run_lanes


@njit(cache=True, inline="always", error_model="numpy")
def _state(z, j, stride, base):
    """The 13 fields (φs, θ, φf, ωs, ωt, ωf, energy, sin/cos of the angles) from field `base` on."""
    return (
        z[(base + Z_PS) * stride + j], z[(base + Z_TH) * stride + j], z[(base + Z_PF) * stride + j],
        z[(base + Z_WS) * stride + j], z[(base + Z_WT) * stride + j], z[(base + Z_WF) * stride + j],
        z[(base + Z_EN) * stride + j],
        z[(base + Z_SP) * stride + j], z[(base + Z_CP) * stride + j], z[(base + Z_ST) * stride + j],
        z[(base + Z_CT) * stride + j], z[(base + Z_SF) * stride + j], z[(base + Z_CF) * stride + j],
    )


@njit(cache=True, inline="always", error_model="numpy")
def _put_state(z, j, stride, base, ps, th, pf, ws, wt, wf, en, sp, cp, st, ct, sf, cf):
    """Write the 13 fields of `_state` from field `base` on."""
    z[(base + Z_PS) * stride + j] = ps
    z[(base + Z_TH) * stride + j] = th
    z[(base + Z_PF) * stride + j] = pf
    z[(base + Z_WS) * stride + j] = ws
    z[(base + Z_WT) * stride + j] = wt
    z[(base + Z_WF) * stride + j] = wf
    z[(base + Z_EN) * stride + j] = en
    z[(base + Z_SP) * stride + j] = sp
    z[(base + Z_CP) * stride + j] = cp
    z[(base + Z_ST) * stride + j] = st
    z[(base + Z_CT) * stride + j] = ct
    z[(base + Z_SF) * stride + j] = sf
    z[(base + Z_CF) * stride + j] = cf


@njit(cache=True, inline="always", error_model="numpy")
def lane_step(z, j, stride, c, L, dt, du, spk, steps_max):
    """The candidate RK4 step of lane j, and its commit where nothing needs `slow_step` (branch-free).

    c: dyn.body_terms(k); du = (dt/dt)/spk, the knot-interval fraction of a
    step; spk and steps_max as floats. The torques at the stages are read off
    the lane's torque line exactly as `dyn.torque` computes them.
    """
    ps, th, pf, ws, wt, wf, en, sp, cp, st, ct, sf, cf = _state(z, j, stride, 0)
    m = z[Z_M * stride + j]
    n = z[Z_N * stride + j]
    steps = z[Z_STEPS * stride + j]
    below_f = z[Z_BELOW * stride + j]
    ta = z[Z_TA * stride + j]
    dta = z[Z_DTA * stride + j]
    tb = z[Z_TB * stride + j]
    dtb = z[Z_DTB * stride + j]

    u0 = m / spk  # = (n − seg·spk)/spk + (0/dt)/spk of dyn.rk4_piece
    u1 = u0 + 0.5 * du
    u2 = u0 + du
    ta0 = ta + u0 * dta
    tb0 = tb + u0 * dtb
    ta1 = ta + u1 * dta
    tb1 = tb + u1 * dtb
    ta2 = ta + u2 * dta
    tb2 = tb + u2 * dtb
    y0, y1, y2, y3, y4, y5, y6, dps, dth, dpf, big = dyn.rk4_stages(
        c, dt, ps, th, pf, ws, wt, wf, en, sp, cp, st, ct, sf, cf, ta0, tb0, ta1, tb1, ta2, tb2, dyn.rotated
    )
    sp1, cp1 = dyn.rotated_series(sp, cp, dps)
    st1, ct1 = dyn.rotated_series(st, ct, dth)
    sf1, cf1 = dyn.rotated_series(sf, cf, dpf)

    below = below_f != 0.0
    g1 = L * (cf1 - cp1)  # dyn.event_value(EV_GRAB, …)
    event = (below & (g1 >= 0.0)) | (ct1 < 0.0) | (cp1 < 0.0)
    # dyn.step_energy's test: a motor's power changed sign over the step
    kink = ((ta0 * (ws - wt)) * (ta2 * (y3 - y4)) < 0.0) | ((tb0 * (wf - wt)) * (tb2 * (y5 - y4)) < 0.0)
    total = y0 + y1 + y2 + y3 + y4 + y5 + y6
    not_finite = (total - total) != 0.0
    flag = big | not_finite | event | kink | (m + 1.0 >= spk) | (n + 1.0 >= steps_max)
    ybelow = select(below | (g1 < 0.0), 1.0, 0.0)

    _put_state(z, j, stride, Z_Y, y0, y1, y2, y3, y4, y5, y6, sp1, cp1, st1, ct1, sf1, cf1)
    z[Z_YBELOW * stride + j] = ybelow
    z[Z_FLAG * stride + j] = select(flag, 1.0, 0.0)
    z[Z_BIG * stride + j] = select(big, 1.0, 0.0)
    # The commit, as selects: a flagged lane keeps its state for slow_step.
    _put_state(
        z, j, stride, 0,
        select(flag, ps, y0), select(flag, th, y1), select(flag, pf, y2),
        select(flag, ws, y3), select(flag, wt, y4), select(flag, wf, y5), select(flag, en, y6),
        select(flag, sp, sp1), select(flag, cp, cp1), select(flag, st, st1),
        select(flag, ct, ct1), select(flag, sf, sf1), select(flag, cf, cf1),
    )
    z[Z_BELOW * stride + j] = select(flag, below_f, ybelow)
    z[Z_M * stride + j] = select(flag, m, m + 1.0)
    z[Z_N * stride + j] = select(flag, n, n + 1.0)
    z[Z_STEPS * stride + j] = select(flag, steps, steps + 1.0)


@njit(cache=True, error_model="numpy")
def lanes_step(z, active, c, L, dt, du, spk, steps_max):
    """`lane_step` for lanes 0 … active−1 of a LANES-wide z: the vectorized loop."""
    for j in range(active):
        lane_step(z, j, LANES, c, L, dt, du, spk, steps_max)


@njit(cache=True, error_model="numpy")
def _record(traj, row, t, h, ps, th, pf, ws, wt, wf, en, swing):
    if row < traj.shape[0]:
        traj[row, 0] = t
        traj[row, 1] = h
        traj[row, 2] = ps
        traj[row, 3] = th
        traj[row, 4] = pf
        traj[row, 5] = ws
        traj[row, 6] = wt
        traj[row, 7] = wf
        traj[row, 8] = en
        traj[row, 9] = swing
        return row + 1
    return row


@njit(cache=True, error_model="numpy")
def _record_lane(z, j, stride, traj, dt):
    """A trajectory sample of lane j's state as it stands, at step Z_N of its swing."""
    z[Z_ROW * stride + j] = _record(
        traj, np.int64(z[Z_ROW * stride + j]), z[Z_T_START * stride + j] + z[Z_N * stride + j] * dt,
        z[Z_HOLD * stride + j], z[Z_PS * stride + j], z[Z_TH * stride + j], z[Z_PF * stride + j],
        z[Z_WS * stride + j], z[Z_WT * stride + j], z[Z_WF * stride + j], z[Z_EN * stride + j],
        z[Z_SWINGS * stride + j],
    )


@njit(cache=True, inline="always", error_model="numpy")
def _finite7(y):
    s = y[0] + y[1] + y[2] + y[3] + y[4] + y[5] + y[6]
    return not (math.isnan(s) or math.isinf(s))


@njit(cache=True, error_model="numpy")
def _set_torque_line(z, j, stride, genome, seg):
    """The lane's torque line for knot interval `seg` (dyn.torque_line)."""
    ta, dta, tb, dtb = dyn.torque_line(genome, seg)
    z[Z_TA * stride + j] = ta
    z[Z_DTA * stride + j] = dta
    z[Z_TB * stride + j] = tb
    z[Z_DTB * stride + j] = dtb


@njit(cache=True, error_model="numpy")
def _finish(z, j, stride, result, stop, t_stop):
    """Write the run's result row from the lane (docs/model.md, Measures) and retire the lane."""
    swings = z[Z_SWINGS * stride + j]
    psum = z[Z_PSUM * stride + j]
    result[R_DISTANCE] = z[Z_HOLD * stride + j]
    result[R_ENERGY] = z[Z_E_GRAB * stride + j]
    result[R_ENERGY_TOTAL] = z[Z_EN * stride + j]
    if swings == 0.0:
        result[R_PERIODICITY] = 0.0
    elif psum == 0.0:
        result[R_PERIODICITY] = math.inf
    else:
        result[R_PERIODICITY] = swings / psum
    result[R_SWINGS] = swings
    result[R_STOP] = stop
    result[R_SIM_TIME] = t_stop
    result[R_STEPS] = z[Z_STEPS * stride + j]
    result[R_TRAJ_ROWS] = z[Z_ROW * stride + j]
    z[Z_LIVE * stride + j] = 0.0


@njit(cache=True, error_model="numpy")
def _start_swing(z, j, stride, genome, k, s, traj, result):
    """Double support at rest (docs/model.md, A swing): the front hand holds (φs = −α), the rear lets go (φf = α)."""
    dt = s[S_DT]
    steps_max = np.int64(s[S_STEPS_MAX])
    alpha = z[Z_ALPHA * stride + j]
    t_start = z[Z_T_START * stride + j]
    # Wrapped (a no-op for any α, θ in range): the angles and their carried sines and cosines move
    # together only where an angle's rounding is fine, which it is not for a genome's α0 = 1e17.
    th = dyn.wrap_angle(z[Z_TH * stride + j])
    ps = dyn.wrap_angle(-alpha)
    pf = dyn.wrap_angle(alpha)
    z[Z_TH * stride + j] = th
    z[Z_PS * stride + j] = ps
    z[Z_PF * stride + j] = pf
    z[Z_WS * stride + j] = 0.0
    z[Z_WF * stride + j] = 0.0
    z[Z_N * stride + j] = 0.0
    z[Z_M * stride + j] = 0.0
    if s[S_RECORD_EVERY] > 0:
        _record_lane(z, j, stride, traj, dt)
    if math.cos(th) < 0.0:
        _finish(z, j, stride, result, np.int64(STOP_INVERTED), t_start)
        return
    if math.cos(ps) < 0.0:
        _finish(z, j, stride, result, np.int64(STOP_CEILING), t_start)
        return
    sp, cp = math.sin(ps), math.cos(ps)
    st, ct = math.sin(th), math.cos(th)
    sf, cf = math.sin(pf), math.cos(pf)
    z[Z_SP * stride + j] = sp
    z[Z_CP * stride + j] = cp
    z[Z_ST * stride + j] = st
    z[Z_CT * stride + j] = ct
    z[Z_SF * stride + j] = sf
    z[Z_CF * stride + j] = cf
    z[Z_BELOW * stride + j] = 1.0 if dyn.event_value(EV_GRAB, k[K_L], cp, ct, cf) < 0.0 else 0.0
    _set_torque_line(z, j, stride, genome, np.int64(0))
    if steps_max <= 0:
        _finish(z, j, stride, result, np.int64(STOP_TIMEOUT), t_start)


@njit(cache=True, error_model="numpy")
def init_lane(z, j, stride, genome, k, s, traj, result):
    """Put a brachiator from its genome (α0, θ0, ω0, A…, B…) into lane j; a genome that is not finite
    stops at once as `numerical`."""
    for f in range(Z_SIZE):
        z[f * stride + j] = 0.0
    for i in range(genome.shape[0]):
        if math.isnan(genome[i]) or math.isinf(genome[i]):
            _finish(z, j, stride, result, np.int64(STOP_NUMERICAL), 0.0)
            return
    z[Z_ALPHA * stride + j] = genome[0]
    z[Z_TH * stride + j] = genome[1]
    z[Z_WT * stride + j] = genome[2]
    # s_0 of the periodicity sum: the genome's own initial state.
    z[Z_PREV_A * stride + j] = genome[0]
    z[Z_PREV_T * stride + j] = genome[1]
    z[Z_PREV_W * stride + j] = genome[2]
    z[Z_LIVE * stride + j] = 1.0
    _start_swing(z, j, stride, genome, k, s, traj, result)


@njit(cache=True, error_model="numpy")
def slow_step(z, j, stride, genome, k, s, grabs, traj, result):
    """Lane j's step where `lane_step` flagged it: events, kinks, knots, the grab, the stops.

    The step's start is the lane's state, its candidate end is in the Z_Y
    fields (recomputed here with exact rotations if Z_BIG).
    """
    dt = s[S_DT]
    spk = np.int64(s[S_STEPS_PER_KNOT])
    steps_max = np.int64(s[S_STEPS_MAX])
    max_swings = np.int64(s[S_MAX_SWINGS])
    rec_every = np.int64(s[S_RECORD_EVERY])
    back_tol = s[S_BACKWARD_TOL]
    L = k[K_L]

    ps, th, pf, ws, wt, wf, en, sp, cp, st, ct, sf, cf = _state(z, j, stride, 0)
    n = np.int64(z[Z_N * stride + j])
    below = z[Z_BELOW * stride + j] != 0.0
    hold = z[Z_HOLD * stride + j]
    t_start = z[Z_T_START * stride + j]
    swings = np.int64(z[Z_SWINGS * stride + j])
    row = np.int64(z[Z_ROW * stride + j])
    steps = z[Z_STEPS * stride + j] + 1.0  # the full step

    if z[Z_BIG * stride + j] != 0.0:
        y = dyn.rk4_piece_call(k, genome, n, spk, dt, 0.0, dt, ps, th, pf, ws, wt, wf, en, sp, cp, st, ct, sf, cf)
        sp1, cp1 = math.sin(y[0]), math.cos(y[0])
        st1, ct1 = math.sin(y[1]), math.cos(y[1])
        sf1, cf1 = math.sin(y[2]), math.cos(y[2])
    else:
        y0, y1, y2, y3, y4, y5, y6, sp1, cp1, st1, ct1, sf1, cf1 = _state(z, j, stride, Z_Y)
        y = (y0, y1, y2, y3, y4, y5, y6)
    z[Z_STEPS * stride + j] = steps
    if not _finite7(y):
        _finish(z, j, stride, result, np.int64(STOP_NUMERICAL), t_start + n * dt)
        return

    # Which events happened in this step; the earliest wins.
    best = -1
    h_best = 2.0 * dt
    for which in range(3):
        g1 = dyn.event_value(which, L, cp1, ct1, cf1)
        if not dyn.event_reached(which, g1):
            continue
        if which == EV_GRAB and not below:
            continue
        g0 = dyn.event_value(which, L, cp, ct, cf)
        h_ev, ev = dyn.locate_crossing(
            which, k, genome, n, spk, dt, dt, ps, th, pf, ws, wt, wf, en, sp, cp, st, ct, sf, cf, g0, g1
        )
        steps += ev
        # Ties go to the stops, which come after the grab in this order.
        if h_ev < h_best or (h_ev == h_best and which != EV_GRAB):
            h_best = h_ev
            best = which

    if best < 0:  # a plain step, with the energy split at kinks and the next knot's torque line
        if not below and dyn.event_value(EV_GRAB, L, cp1, ct1, cf1) < 0.0:
            below = True
        e1, ev = dyn.step_energy(k, genome, n, spk, dt, dt, ps, th, pf, ws, wt, wf, en, sp, cp, st, ct, sf, cf, y)
        steps += ev
        n += 1
        _put_state(z, j, stride, 0, y[0], y[1], y[2], y[3], y[4], y[5], e1, sp1, cp1, st1, ct1, sf1, cf1)
        z[Z_BELOW * stride + j] = 1.0 if below else 0.0
        z[Z_N * stride + j] = n
        seg = n // spk
        if n - seg * spk == 0:
            _set_torque_line(z, j, stride, genome, seg)
        z[Z_M * stride + j] = n - seg * spk
        z[Z_STEPS * stride + j] = steps
        if rec_every > 0 and n % rec_every == 0:
            _record_lane(z, j, stride, traj, dt)
        if n >= steps_max:
            _finish(z, j, stride, result, np.int64(STOP_TIMEOUT), t_start + steps_max * dt)
        return

    # The short step to the event, from the same start (and its carried sines and cosines).
    y = dyn.rk4_piece_call(k, genome, n, spk, dt, 0.0, h_best, ps, th, pf, ws, wt, wf, en, sp, cp, st, ct, sf, cf)
    e1, ev = dyn.step_energy(k, genome, n, spk, dt, h_best, ps, th, pf, ws, wt, wf, en, sp, cp, st, ct, sf, cf, y)
    steps += 1 + ev
    ps, th, pf, ws, wt, wf, _ = y
    en = e1
    t_ev = t_start + n * dt + h_best
    if rec_every > 0:
        row = _record(traj, row, t_ev, hold, ps, th, pf, ws, wt, wf, en, float(swings))
    z[Z_EN * stride + j] = en
    z[Z_STEPS * stride + j] = steps
    z[Z_ROW * stride + j] = row
    if best == EV_GRAB and math.cos(th) < 0.0:
        best = EV_INVERTED
    if best == EV_GRAB and math.cos(ps) < 0.0:
        best = EV_CEILING
    if best == EV_INVERTED:
        _finish(z, j, stride, result, np.int64(STOP_INVERTED), t_ev)
        return
    if best == EV_CEILING:
        _finish(z, j, stride, result, np.int64(STOP_CEILING), t_ev)
        return

    # The grab: where the free hand is, and the plastic impact (docs/model.md, A swing and the grab).
    x_new = hold + L * (math.sin(ps) - math.sin(pf))
    if not (x_new > hold + back_tol):
        _finish(z, j, stride, result, np.int64(STOP_BACKWARD), t_ev)
        return
    alpha = dyn.wrap_angle(ps)
    th = dyn.wrap_angle(th)
    wt = wt + k[K_IMPACT] * L * ws * math.cos(ps - th)
    swings += 1
    da = alpha - z[Z_PREV_A * stride + j]
    dth = th - z[Z_PREV_T * stride + j]
    dw = wt - z[Z_PREV_W * stride + j]
    d2 = da * da + dth * dth + dw * dw
    # the overflow-safe form only where the squares overflow (a genome's α0 = 1e191): elsewhere bit for bit as ever
    z[Z_PSUM * stride + j] += math.sqrt(d2) if d2 < math.inf else math.hypot(math.hypot(da, dth), dw)
    z[Z_PREV_A * stride + j] = alpha
    z[Z_PREV_T * stride + j] = th
    z[Z_PREV_W * stride + j] = wt
    if swings - 1 < grabs.shape[0]:
        grabs[swings - 1, 0] = t_ev
        grabs[swings - 1, 1] = x_new
        grabs[swings - 1, 2] = alpha
        grabs[swings - 1, 3] = th
        grabs[swings - 1, 4] = wt
    z[Z_HOLD * stride + j] = x_new
    z[Z_SWINGS * stride + j] = swings
    z[Z_E_GRAB * stride + j] = en
    z[Z_ALPHA * stride + j] = alpha
    z[Z_TH * stride + j] = th
    z[Z_WT * stride + j] = wt
    z[Z_T_START * stride + j] = t_ev
    if swings >= max_swings:
        if rec_every > 0:
            z[Z_ROW * stride + j] = _record(traj, row, t_ev, x_new, -alpha, th, alpha, 0.0, wt, 0.0, en, float(swings))
        _finish(z, j, stride, result, np.int64(STOP_COMPLETE), t_ev)
        return
    _start_swing(z, j, stride, genome, k, s, traj, result)


@njit(cache=True, inline="always", error_model="numpy")
def _loop_constants(k, s):
    spk = np.int64(s[S_STEPS_PER_KNOT])
    dt = s[S_DT]
    # spk and steps_max as floats; du is dyn.rk4_piece's (h/dt)/spk for h = dt
    return dyn.body_terms(k), k[K_L], dt, (dt / dt) / spk, float(spk), float(np.int64(s[S_STEPS_MAX]))


@njit(cache=True, error_model="numpy")
def _run_brachiator(genome, k, s, result, grabs, traj, z):
    """`run_brachiator`, compiled."""
    if z.shape[0] < WORK_SIZE:
        raise ValueError("run_brachiator: the work array z needs WORK_SIZE numbers")
    c, L, dt, du, spk, steps_max = _loop_constants(k, s)
    rec_every = np.int64(s[S_RECORD_EVERY])
    lane = np.int64(0)  # not literals: the callees are compiled once, for run_lanes and for this
    stride = np.int64(LANES)
    init_lane(z, lane, stride, genome, k, s, traj, result)
    while z[Z_LIVE * LANES] != 0.0:
        lanes_step(z, 1, c, L, dt, du, spk, steps_max)
        if z[Z_FLAG * LANES] != 0.0:
            slow_step(z, lane, stride, genome, k, s, grabs, traj, result)
        elif rec_every > 0 and np.int64(z[Z_N * LANES]) % rec_every == 0:
            _record_lane(z, lane, stride, traj, dt)


def run_brachiator(genome, k, s, result, grabs, traj, z):
    """Simulate one brachiator from its genome to its stop (docs/model.md), in lane 0 of z.

    genome: 25 numbers (α0, θ0, ω0, A0…A10, B0…B10), used as they are.
    k: dyn.model_constants(body); s: the settings vector.
    result: a row of R_SIZE numbers, written.
    grabs: (≥0, G_SIZE), filled with the forward grabs while there is room.
    traj: (≥0, T_SIZE), filled with samples every S_RECORD_EVERY steps and
    at every grab and stop while there is room (shape (0, T_SIZE) records none).
    z: WORK_SIZE numbers of work space. The step is `lanes_step` over one
    lane, the very code run_lanes runs (its loop's scalar remainder), so one
    compiled copy serves both.
    """
    warm_up()
    _run_brachiator(genome, k, s, result, grabs, traj, z)


@njit(cache=True, error_model="numpy")
def run_lane(genome, k, s, result, grabs, traj, z, lane, stride):
    """run_brachiator in lane `lane` of a work array of any stride, with `lane_step` inlined: the GPU
    kernel's body (one thread per lane, the lanes' fields side by side for coalesced reads)."""
    if not (0 <= lane < stride and z.shape[0] >= Z_SIZE * stride):
        raise ValueError("run_lane: lane outside the work array")
    c, L, dt, du, spk, steps_max = _loop_constants(k, s)
    rec_every = np.int64(s[S_RECORD_EVERY])
    init_lane(z, lane, stride, genome, k, s, traj, result)
    while z[Z_LIVE * stride + lane] != 0.0:
        lane_step(z, lane, stride, c, L, dt, du, spk, steps_max)
        if z[Z_FLAG * stride + lane] != 0.0:
            slow_step(z, lane, stride, genome, k, s, grabs, traj, result)
        elif rec_every > 0 and np.int64(z[Z_N * stride + lane]) % rec_every == 0:
            _record_lane(z, lane, stride, traj, dt)


@njit(cache=True, nogil=True, error_model="numpy")
def run_lanes(genomes, k, s, results, first, every, z, rows, no_grabs, no_traj):
    """Rows first, first + every, … of `genomes`, LANES at a time in SIMD lanes; a finished lane's place
    goes to the next row, and when none is left the last live lane moves into it, so the vector loop
    only ever runs over live lanes.

    z: WORK_SIZE numbers and rows: LANES integers of work space; no_grabs and
    no_traj: (0, G_SIZE) and (0, T_SIZE). The caller allocates them (numba's
    own np.zeros would cost most of a second of first compile).
    """
    if z.shape[0] < WORK_SIZE or rows.shape[0] < LANES:
        raise ValueError("run_lanes: the work arrays need WORK_SIZE and LANES numbers")
    c, L, dt, du, spk, steps_max = _loop_constants(k, s)
    stride = np.int64(LANES)
    n_rows = genomes.shape[0]
    every = np.int64(every)
    nxt = np.int64(first)
    active = np.int64(0)
    while True:
        while active < LANES and nxt < n_rows:
            i = nxt
            nxt += every
            init_lane(z, active, stride, genomes[i], k, s, no_traj, results[i])
            if z[Z_LIVE * LANES + active] != 0.0:
                rows[active] = i
                active += 1
        if active == 0:
            return
        lanes_step(z, active, c, L, dt, du, spk, steps_max)
        for j in range(active):
            if z[Z_FLAG * LANES + j] != 0.0:
                i = rows[j]
                slow_step(z, j, stride, genomes[i], k, s, no_grabs, no_traj, results[i])
        j = 0
        while j < active:
            if z[Z_LIVE * LANES + j] != 0.0:
                j += 1
                continue
            active -= 1
            if j < active:  # the last live lane moves here and is looked at next
                for f in range(Z_SIZE):
                    z[f * LANES + j] = z[f * LANES + active]
                rows[j] = rows[active]


def run_population(genomes, k, s, results, groups):
    """run_brachiator's result for every row of `genomes`, on `groups` threads.

    Rows are independent and a lane's arithmetic does not depend on its
    neighbours, so each result is the same bit for bit whatever the number of
    threads or their schedule. Thread j takes rows j, j + groups, j + 2 groups,
    …: a run of expensive rows (the 60-swing elites of a generation, a sorted
    population) is dealt out evenly. The threads are Python's, each running
    the compiled `run_lanes` without the GIL: numba's prange would cost a
    second compile of the whole loop at first use (~3 s) for nothing more.
    """
    warm_up()
    groups = max(1, min(int(groups), genomes.shape[0]))

    def rows_of(first: int) -> None:
        work = np.zeros(WORK_SIZE), np.zeros(LANES, dtype=np.int64), np.zeros((0, G_SIZE)), np.zeros((0, T_SIZE))
        run_lanes(genomes, k, s, results, first, groups, *work)

    if groups == 1:
        rows_of(0)
        return
    with ThreadPoolExecutor(max_workers=groups) as pool:
        for done in [pool.submit(rows_of, j) for j in range(groups)]:
            done.result()


#: The kernels the drivers call first, with the argument types they call them with. `warm_up` compiles them
#: (the slow path in a helper process, with a cold cache); the drivers then find them compiled or cached.
SIGNATURES = {
    # (z, active, c, L, dt, du, spk, steps_max)
    "lanes_step": (_A1, _I8, types.UniTuple(_F8, 8), _F8, _F8, _F8, _F8, _F8),
    "init_lane": (_A1, _I8, _I8, _A1, _A1, _A1, _A2, _A1),  # (z, j, stride, genome, k, s, traj, result)
    "slow_step": (_A1, _I8, _I8, _A1, _A1, _A1, _A2, _A2, _A1),  # (z, j, stride, genome, k, s, grabs, traj, result)
}


def warm_up() -> None:
    """Compile the kernels (or load them from numba's cache) before a first run: the vector kernel and the lane
    setup here, the slow path meanwhile in a helper process (`brachiate.jitcache`). Once per process."""
    jitcache.prepare(__name__, here=("lanes_step", "init_lane"), helper=("slow_step",))


jitcache.key_on_sources(globals(), [dyn.__file__])  # lanes inline dynamics: an edit there must recompile them
