"""The run loop (docs/model.md: swings, stops, measures) as a per-lane state machine: one brachiator, or many
in SIMD lanes.

A brachiator between two RK4 steps is a column of numbers (the *lane*: its
state, its torque line, its counters), kept in a flat float64 array ``z`` at
``z[field * stride + lane]``; the fields are declared once, in order and with
their units, in LANE_FIELDS, and named by the IntEnum Z (``z[Z.TH * stride + j]``)
and in Z_NAMES. A step is taken in two parts:

* `candidate_step`, branch-free: the full RK4 step with series rotations, the
  end pose's sines and cosines, and a flag saying whether anything needs the
  general logic: an event reached (grab, inverted, ceiling), a kink in the
  motor power, a knot or the swing limit ahead, a rotation too large for the
  series, a state no longer finite. Unflagged lanes commit the step there and
  then. `vector_step` is the loop of it over ``LANES`` lanes with a constant
  stride: it vectorizes (AVX2/AVX-512), and that is where the time goes.
* `slow_step`, for flagged lanes: the general logic, exactly as a scalar run
  loop would do it. Its parts: the plain step (`_plain_step`: energy split at
  kinks, the next knot's torque line, the trajectory sample, the time limit)
  or the event path (`_event_step`: the first event, `_first_event`, located
  inside the step, the short step to it, then the stop it is, `_stop_of`, or
  the grab, `_grab`: the impact, the periodicity sum, the next swing).
  `init_lane` puts a genome into a lane and `_finish` writes its result row.

Four drivers, each for a reason:

* `run_population`: `evaluate`'s: Python threads, each running `run_lanes`
  without the GIL (numba's prange would cost a second compile of the loop).
* `run_lanes`: one thread's rows, ``LANES`` at a time, refilling lanes as
  brachiators finish.
* `run_brachiator`: `simulate`'s: one brachiator with its grabs and its
  trajectory, in lane 0, through `vector_step` over one lane: the code
  `run_lanes` runs, so one compiled copy serves both.
* `run_lane`: the GPU kernel's body (brachiate.gpu): any stride, so a warp's
  reads coalesce, with `candidate_step` inlined (one thread is one lane).

All of them call the same functions on each lane, and a lane's arithmetic
does not depend on its neighbours, so a brachiator's result is the same bit
for bit however it is run (tests/test_lanes.py).

The first run compiles all of this; `warm_up` (called by `run_population`
and `run_brachiator`) has `brachiate.jitcache` compile `slow_step` in a
helper process meanwhile when numba's cache is cold. The kernels it compiles
and their argument types are declared once, in SIGNATURES.

Within a swing, the sines and cosines of the angles are carried from step to
step by the same rotations the RK4 stages use, not recomputed by the library:
they agree with sin/cos of the carried angles to ~1e-15 (rounding), and they
are reset from the library at every swing's start.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from enum import IntEnum

import numpy as np
from numba import njit, types

from . import dynamics as dyn
from . import jitcache
from .dynamics import (
    G_SIZE,
    N_EVENTS,
    T_SIZE,
    Crossing,
    G,
    Gene,
    K,
    R,
    S,
    Stop,
    T,
    select,
)

_A1, _A2, _I8, _F8 = types.float64[::1], types.float64[:, ::1], types.int64, types.float64

LANES = 64  # brachiators advanced together per thread (8 AVX-512 vectors of doubles)

# --- fields of a lane: lane j's field f is z[f * stride + j] -------------------------------------
# Declared once, in order, each with its unit and meaning; the offsets (Z.PS, Z.TH, …) and Z_NAMES follow.
# The state at the step's start: dyn.Y_NAMES, then dyn.TRIG_NAMES (the angles' carried sines and cosines).
_STATE_FIELDS = (
    ("ps", "rad", "φs, the support arm's angle"),
    ("th", "rad", "θ, the torso's angle"),
    ("pf", "rad", "φf, the free arm's angle"),
    ("ws", "rad/s", "ωs, the support arm's rate"),
    ("wt", "rad/s", "ωt, the torso's rate"),
    ("wf", "rad/s", "ωf, the free arm's rate"),
    ("en", "J", "the motor energy of the run so far"),
    ("sp", "1", "sin φs, carried"),
    ("cp", "1", "cos φs, carried"),
    ("st", "1", "sin θ, carried"),
    ("ct", "1", "cos θ, carried"),
    ("sf", "1", "sin φf, carried"),
    ("cf", "1", "cos φf, carried"),
)
LANE_FIELDS: tuple[tuple[str, str, str], ...] = (
    _STATE_FIELDS
    # the step's candidate result, in the same order: field Z.Y_PS is Z_Y + Z.PS, and so on
    + tuple(("y_" + name, unit, doc + ", after the candidate step") for name, unit, doc in _STATE_FIELDS)
    + (
        ("ta", "N m", "motor A's torque at the start of the current knot interval"),
        ("dta", "N m", "its change over the interval"),
        ("tb", "N m", "motor B's torque at the start of the current knot interval"),
        ("dtb", "N m", "its change over the interval"),
        ("m", "1", "steps taken in the current knot interval"),
        ("n", "1", "steps taken in the current swing"),
        ("below", "1", "1 once the free hand has been below the ceiling this swing"),
        ("ybelow", "1", "the same after the candidate step: never read (slow_step recomputes it), see candidate_step"),
        ("flag", "1", "1: the candidate needs slow_step"),
        ("big", "1", "1: a rotation exceeded dyn.SMALL_ROTATION (the candidate is not exact)"),
        ("steps", "1", "RK4 steps taken in the run, root-finding included"),
        ("alpha", "rad", "the current swing's α"),
        ("prev_a", "rad", "the previous grab's α, for the periodicity sum"),
        ("prev_t", "rad", "the previous grab's θ"),
        ("prev_w", "rad/s", "the previous grab's ω⁺"),
        ("hold", "m", "x of the current handhold"),
        ("t_start", "s", "run time at this swing's start"),
        ("e_grab", "J", "motor energy at the last forward grab"),
        ("swings", "1", "forward grabs so far"),
        ("psum", "1", "Σ‖s_k − s_{k−1}‖ over the grab states s = (α, θ, ω⁺)"),
        ("row", "1", "trajectory rows written"),
        ("live", "1", "1 while the brachiator runs"),
    )
)
#: The offsets: a lane's field "ps" is Z.PS (an IntEnum: numba compiles z[Z.PS * stride + j] as z[0 * stride + j]).
Z = IntEnum("Z", [(name.upper(), f) for f, (name, _, _) in enumerate(LANE_FIELDS)], module=__name__)
Z_NAMES = tuple(name for name, _, _ in LANE_FIELDS)
Z_SIZE = len(Z_NAMES)
Z_Y = Z.Y_PS  # the first field of the candidate's state: _state(z, j, stride, Z_Y) reads it
WORK_SIZE = Z_SIZE * LANES  # the work array of run_brachiator and of one run_lanes


@njit(cache=True, inline="always", error_model="numpy")
def _state(z, j, stride, base):
    """The state y (dyn.Y_NAMES) and its sines and cosines trig (dyn.TRIG_NAMES) from field `base` on."""
    return (
        (
            z[(base + Z.PS) * stride + j], z[(base + Z.TH) * stride + j], z[(base + Z.PF) * stride + j],
            z[(base + Z.WS) * stride + j], z[(base + Z.WT) * stride + j], z[(base + Z.WF) * stride + j],
            z[(base + Z.EN) * stride + j],
        ),
        (
            z[(base + Z.SP) * stride + j], z[(base + Z.CP) * stride + j], z[(base + Z.ST) * stride + j],
            z[(base + Z.CT) * stride + j], z[(base + Z.SF) * stride + j], z[(base + Z.CF) * stride + j],
        ),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _put_state(z, j, stride, base, y, trig):
    """Write y and trig as `_state` reads them, from field `base` on."""
    ps, th, pf, ws, wt, wf, en = y
    sp, cp, st, ct, sf, cf = trig
    z[(base + Z.PS) * stride + j] = ps
    z[(base + Z.TH) * stride + j] = th
    z[(base + Z.PF) * stride + j] = pf
    z[(base + Z.WS) * stride + j] = ws
    z[(base + Z.WT) * stride + j] = wt
    z[(base + Z.WF) * stride + j] = wf
    z[(base + Z.EN) * stride + j] = en
    z[(base + Z.SP) * stride + j] = sp
    z[(base + Z.CP) * stride + j] = cp
    z[(base + Z.ST) * stride + j] = st
    z[(base + Z.CT) * stride + j] = ct
    z[(base + Z.SF) * stride + j] = sf
    z[(base + Z.CF) * stride + j] = cf


@njit(cache=True, inline="always", error_model="numpy")
def _select_state(keep, y, y1):
    """y where `keep`, else y1, number by number as selects (no branch)."""
    return (
        select(keep, y[0], y1[0]), select(keep, y[1], y1[1]), select(keep, y[2], y1[2]),
        select(keep, y[3], y1[3]), select(keep, y[4], y1[4]), select(keep, y[5], y1[5]),
        select(keep, y[6], y1[6]),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _select_trig(keep, trig, trig1):
    """`_select_state` for the six sines and cosines."""
    return (
        select(keep, trig[0], trig1[0]), select(keep, trig[1], trig1[1]), select(keep, trig[2], trig1[2]),
        select(keep, trig[3], trig1[3]), select(keep, trig[4], trig1[4]), select(keep, trig[5], trig1[5]),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _turned(trig, turn):
    """The sines and cosines after the angles turned by turn = (dφs, dθ, dφf), by the series rotation."""
    sp, cp, st, ct, sf, cf = trig
    dps, dth, dpf = turn
    sp1, cp1 = dyn.rotated_series(sp, cp, dps)
    st1, ct1 = dyn.rotated_series(st, ct, dth)
    sf1, cf1 = dyn.rotated_series(sf, cf, dpf)
    return sp1, cp1, st1, ct1, sf1, cf1


@njit(cache=True, inline="always", error_model="numpy")
def candidate_step(z, j, stride, c, L, dt, du, spk, steps_max, inv):
    """The candidate RK4 step of lane j, and its commit where nothing needs `slow_step` (branch-free).

    c: dyn.body_terms(k); du = (dt/dt)/spk, the knot-interval fraction of a
    step; spk and steps_max as floats; inv: whether a torso turned over is an
    event (the setting inversion_stop). The torques at the stages are read off
    the lane's torque line exactly as `dyn.torque` computes them.
    """
    y, trig = _state(z, j, stride, 0)
    m = z[Z.M * stride + j]
    n = z[Z.N * stride + j]
    steps = z[Z.STEPS * stride + j]
    below_f = z[Z.BELOW * stride + j]
    ta = z[Z.TA * stride + j]
    dta = z[Z.DTA * stride + j]
    tb = z[Z.TB * stride + j]
    dtb = z[Z.DTB * stride + j]

    u0 = m / spk  # = (n − seg·spk)/spk + (0/dt)/spk of dyn.rk4_piece
    u1 = u0 + 0.5 * du
    u2 = u0 + du
    ta0 = ta + u0 * dta
    tb0 = tb + u0 * dtb
    ta1 = ta + u1 * dta
    tb1 = tb + u1 * dtb
    ta2 = ta + u2 * dta
    tb2 = tb + u2 * dtb
    y1, turn, big = dyn.rk4_stages(c, dt, y, trig, (ta0, tb0, ta1, tb1, ta2, tb2), dyn.rotated)
    trig1 = _turned(trig, turn)

    below = below_f != 0.0
    _, cp1, _, ct1, _, cf1 = trig1
    g1 = L * (cf1 - cp1)  # dyn.event_value(Crossing.GRAB, …)
    event = (below & (g1 >= 0.0)) | (inv & (ct1 < 0.0)) | (cp1 < 0.0)
    # dyn.step_energy's test: a motor's power changed sign over the step (rates: y[3] ωs, y[4] ωt, y[5] ωf)
    kink = (((ta0 * (y[3] - y[4])) * (ta2 * (y1[3] - y1[4])) < 0.0)
            | ((tb0 * (y[5] - y[4])) * (tb2 * (y1[5] - y1[4])) < 0.0))
    total = y1[0] + y1[1] + y1[2] + y1[3] + y1[4] + y1[5] + y1[6]
    not_finite = (total - total) != 0.0
    flag = big | not_finite | event | kink | (m + 1.0 >= spk) | (n + 1.0 >= steps_max)
    ybelow = select(below | (g1 < 0.0), 1.0, 0.0)

    _put_state(z, j, stride, Z_Y, y1, trig1)
    # Never read, but written: without this store the loop's registers are allocated otherwise, and slower
    # (docs/speed.md, "Why the code is shaped as it is").
    z[Z.YBELOW * stride + j] = ybelow
    z[Z.FLAG * stride + j] = select(flag, 1.0, 0.0)
    z[Z.BIG * stride + j] = select(big, 1.0, 0.0)
    # The commit, as selects: a flagged lane keeps its state for slow_step.
    _put_state(z, j, stride, 0, _select_state(flag, y, y1), _select_trig(flag, trig, trig1))
    z[Z.BELOW * stride + j] = select(flag, below_f, ybelow)
    z[Z.M * stride + j] = select(flag, m, m + 1.0)
    z[Z.N * stride + j] = select(flag, n, n + 1.0)
    z[Z.STEPS * stride + j] = select(flag, steps, steps + 1.0)


@njit(cache=True, error_model="numpy")
def vector_step(z, active, c, L, dt, du, spk, steps_max, inv):
    """`candidate_step` for lanes 0 … active−1 of a LANES-wide z: the loop that vectorizes."""
    for j in range(active):
        candidate_step(z, j, LANES, c, L, dt, du, spk, steps_max, inv)


@njit(cache=True, error_model="numpy")
def _record(traj, row, t, hold, y, swing):
    """Row `row` of the trajectory (dyn.T_NAMES) from time t, the handhold's x and state y, if there is room;
    returns the next row."""
    if row < traj.shape[0]:
        traj[row, T.T] = t
        traj[row, T.HOLD] = hold
        traj[row, T.PHI_S] = y[0]
        traj[row, T.THETA] = y[1]
        traj[row, T.PHI_F] = y[2]
        traj[row, T.W_S] = y[3]
        traj[row, T.W_T] = y[4]
        traj[row, T.W_F] = y[5]
        traj[row, T.ENERGY] = y[6]
        traj[row, T.SWING] = swing
        return row + 1
    return row


@njit(cache=True, error_model="numpy")
def _record_lane(z, j, stride, traj, dt):
    """A trajectory sample of lane j's state as it stands, at step Z.N of its swing."""
    y = (z[Z.PS * stride + j], z[Z.TH * stride + j], z[Z.PF * stride + j], z[Z.WS * stride + j],
         z[Z.WT * stride + j], z[Z.WF * stride + j], z[Z.EN * stride + j])
    t = z[Z.T_START * stride + j] + z[Z.N * stride + j] * dt
    z[Z.ROW * stride + j] = _record(traj, np.int64(z[Z.ROW * stride + j]), t, z[Z.HOLD * stride + j], y,
                                    z[Z.SWINGS * stride + j])


@njit(cache=True, inline="always", error_model="numpy")
def _finite7(y):
    s = y[0] + y[1] + y[2] + y[3] + y[4] + y[5] + y[6]
    return not (math.isnan(s) or math.isinf(s))


@njit(cache=True, error_model="numpy")
def _set_torque_line(z, j, stride, genome, seg):
    """The lane's torque line for knot interval `seg` (dyn.torque_line)."""
    ta, dta, tb, dtb = dyn.torque_line(genome, seg)
    z[Z.TA * stride + j] = ta
    z[Z.DTA * stride + j] = dta
    z[Z.TB * stride + j] = tb
    z[Z.DTB * stride + j] = dtb


@njit(cache=True, error_model="numpy")
def _finish(z, j, stride, result, stop, t_stop):
    """Write the run's result row from the lane (docs/model.md, Measures) and retire the lane."""
    swings = z[Z.SWINGS * stride + j]
    psum = z[Z.PSUM * stride + j]
    result[R.DISTANCE] = z[Z.HOLD * stride + j]
    result[R.ENERGY] = z[Z.E_GRAB * stride + j]
    result[R.ENERGY_TOTAL] = z[Z.EN * stride + j]
    if swings == 0.0:
        result[R.PERIODICITY] = 0.0
    elif psum == 0.0:
        result[R.PERIODICITY] = math.inf
    else:
        result[R.PERIODICITY] = swings / psum
    result[R.SWINGS] = swings
    result[R.STOP] = stop
    result[R.SIM_TIME] = t_stop
    result[R.STEPS] = z[Z.STEPS * stride + j]
    result[R.TRAJ_ROWS] = z[Z.ROW * stride + j]
    z[Z.LIVE * stride + j] = 0.0


@njit(cache=True, error_model="numpy")
def _start_swing(z, j, stride, genome, k, s, traj, result):
    """Double support at rest (docs/model.md, A swing): the front hand holds (φs = −α), the rear lets go (φf = α)."""
    dt = s[S.DT]
    steps_max = np.int64(s[S.STEPS_MAX])
    alpha = z[Z.ALPHA * stride + j]
    t_start = z[Z.T_START * stride + j]
    # Wrapped (a no-op for any α, θ in range): the angles and their carried sines and cosines move
    # together only where an angle's rounding is fine, which it is not for a genome's α0 = 1e17.
    th = dyn.wrap_angle(z[Z.TH * stride + j])
    ps = dyn.wrap_angle(-alpha)
    pf = dyn.wrap_angle(alpha)
    z[Z.TH * stride + j] = th
    z[Z.PS * stride + j] = ps
    z[Z.PF * stride + j] = pf
    z[Z.WS * stride + j] = 0.0
    z[Z.WF * stride + j] = 0.0
    z[Z.N * stride + j] = 0.0
    z[Z.M * stride + j] = 0.0
    if s[S.RECORD_EVERY] > 0:
        _record_lane(z, j, stride, traj, dt)
    if s[S.INVERSION_STOP] != 0.0 and math.cos(th) < 0.0:
        _finish(z, j, stride, result, np.int64(Stop.INVERTED), t_start)
        return
    if math.cos(ps) < 0.0:
        _finish(z, j, stride, result, np.int64(Stop.CEILING), t_start)
        return
    sp, cp = math.sin(ps), math.cos(ps)
    st, ct = math.sin(th), math.cos(th)
    sf, cf = math.sin(pf), math.cos(pf)
    z[Z.SP * stride + j] = sp
    z[Z.CP * stride + j] = cp
    z[Z.ST * stride + j] = st
    z[Z.CT * stride + j] = ct
    z[Z.SF * stride + j] = sf
    z[Z.CF * stride + j] = cf
    z[Z.BELOW * stride + j] = 1.0 if dyn.event_value(Crossing.GRAB, k[K.L], cp, ct, cf) < 0.0 else 0.0
    _set_torque_line(z, j, stride, genome, np.int64(0))
    if steps_max <= 0:
        _finish(z, j, stride, result, np.int64(Stop.TIMEOUT), t_start)


@njit(cache=True, error_model="numpy")
def init_lane(z, j, stride, genome, k, s, traj, result):
    """Put a brachiator from its genome (α0, θ0, ω0, A…, B…) into lane j; a genome that is not finite
    stops at once as `numerical`."""
    for f in range(Z_SIZE):
        z[f * stride + j] = 0.0
    for i in range(genome.shape[0]):
        if math.isnan(genome[i]) or math.isinf(genome[i]):
            _finish(z, j, stride, result, np.int64(Stop.NUMERICAL), 0.0)
            return
    z[Z.ALPHA * stride + j] = genome[Gene.ALPHA0]
    z[Z.TH * stride + j] = genome[Gene.THETA0]
    z[Z.WT * stride + j] = genome[Gene.OMEGA0]
    # s_0 of the periodicity sum: the genome's own initial state.
    z[Z.PREV_A * stride + j] = genome[Gene.ALPHA0]
    z[Z.PREV_T * stride + j] = genome[Gene.THETA0]
    z[Z.PREV_W * stride + j] = genome[Gene.OMEGA0]
    z[Z.LIVE * stride + j] = 1.0
    _start_swing(z, j, stride, genome, k, s, traj, result)


# --- slow_step and its parts -------------------------------------------------------------------------
# Inlined but for the grab, as measured: each compiled function costs its own first compile and one more
# optimization of its whole call tree (each part a call lengthens the cold start), and an array passed
# into a call or an inlined loop costs an atomic reference count per step (k, s and the genome rows are
# shared by the threads: the plain step as a call slowed the warm loop). So the plain step, taken
# at every knot, passes no part that takes arrays but its inlined commit; the event path, taken about
# once a swing, holds the rest; the grab, once a swing and with a small call tree, is a call. What each
# costs: docs/speed.md, "Why the code is shaped as it is".
@njit(cache=True, error_model="numpy")
def slow_step(z, j, stride, genome, k, s, grabs, traj, result):
    """Lane j's step where `candidate_step` flagged it: the full step's end, then the event path
    (`_event_step`) if it reached an event, else the plain step with its energy split at kinks
    (`_plain_step`).

    The step's start is the lane's state, its candidate end is in the Z_Y
    fields (taken again here with exact rotations if Z.BIG).
    """
    dt = s[S.DT]
    spk = np.int64(s[S.STEPS_PER_KNOT])
    n = np.int64(z[Z.N * stride + j])
    y, trig = _state(z, j, stride, 0)
    if z[Z.BIG * stride + j] != 0.0:  # a rotation too large for the series: the step again, exactly
        y1 = dyn.rk4_piece(k, genome, n, spk, dt, 0.0, dt, y, trig)
        trig1 = dyn.trig_of(y1)
    else:
        y1, trig1 = _state(z, j, stride, Z_Y)
    z[Z.STEPS * stride + j] += 1.0  # the full step
    if not _finite7(y1):
        _finish(z, j, stride, result, np.int64(Stop.NUMERICAL), z[Z.T_START * stride + j] + n * dt)
        return
    if _reaches_event(z[Z.BELOW * stride + j] != 0.0, k[K.L], trig1, s[S.INVERSION_STOP] != 0.0):
        _event_step(z, j, stride, genome, k, s, grabs, traj, result, y, trig, trig1)
        return
    e1, ev = dyn.step_energy(k, genome, n, spk, dt, dt, y, trig, y1)
    _plain_step(z, j, stride, genome, s, traj, result, k[K.L], y1[:6] + (e1,), trig1, ev)


@njit(cache=True, inline="always", error_model="numpy")
def _reaches_event(below, L, trig1, inv):
    """Whether a step ending with sines and cosines trig1 reached an event (dyn.event_reached of each; the
    grab only once the free hand has been below the ceiling, the inversion only with `inv`, the setting
    inversion_stop). Branch-free, as it is inlined."""
    _, cp1, _, ct1, _, cf1 = trig1
    return (below & (L * (cf1 - cp1) >= 0.0)) | (inv & (ct1 < 0.0)) | (cp1 < 0.0)


@njit(cache=True, inline="always", error_model="numpy")
def _plain_step(z, j, stride, genome, s, traj, result, L, y1, trig1, evals):
    """Commit a full step that reached no event, to state y1 (its energy split at kinks in `evals` RK4
    steps): the free hand below the ceiling, the next knot's torque line, the trajectory sample, the
    swing's time limit."""
    dt = s[S.DT]
    spk = np.int64(s[S.STEPS_PER_KNOT])
    steps_max = np.int64(s[S.STEPS_MAX])
    rec_every = np.int64(s[S.RECORD_EVERY])
    n = np.int64(z[Z.N * stride + j]) + 1
    _, cp1, _, _, _, cf1 = trig1
    below = (z[Z.BELOW * stride + j] != 0.0) | (L * (cf1 - cp1) < 0.0)  # dyn.event_value(Crossing.GRAB, …) < 0
    z[Z.STEPS * stride + j] += evals
    _put_state(z, j, stride, 0, y1, trig1)
    z[Z.BELOW * stride + j] = select(below, 1.0, 0.0)
    z[Z.N * stride + j] = n
    seg = n // spk
    if n - seg * spk == 0:
        _set_torque_line(z, j, stride, genome, seg)
    z[Z.M * stride + j] = n - seg * spk
    if rec_every > 0 and n % rec_every == 0:
        _record_lane(z, j, stride, traj, dt)
    if n >= steps_max:
        _finish(z, j, stride, result, np.int64(Stop.TIMEOUT), z[Z.T_START * stride + j] + steps_max * dt)


@njit(cache=True, inline="always", error_model="numpy")
def _event_step(z, j, stride, genome, k, s, grabs, traj, result, y, trig, trig1):
    """The step from y reached an event: the first of them, the short step to it (its energy, its
    trajectory sample), then the stop or the grab it is."""
    dt = s[S.DT]
    spk = np.int64(s[S.STEPS_PER_KNOT])
    n = np.int64(z[Z.N * stride + j])
    inv = s[S.INVERSION_STOP] != 0.0
    which, h = _first_event(z, j, stride, genome, k, dt, spk, n, y, trig, trig1, inv)
    # The short step to the event, from the same start (and its carried sines and cosines).
    y_ev = dyn.rk4_piece(k, genome, n, spk, dt, 0.0, h, y, trig)
    e1, ev = dyn.step_energy(k, genome, n, spk, dt, h, y, trig, y_ev)
    y_ev = y_ev[:6] + (e1,)
    z[Z.STEPS * stride + j] += 1 + ev
    t_ev = z[Z.T_START * stride + j] + n * dt + h
    if np.int64(s[S.RECORD_EVERY]) > 0:
        z[Z.ROW * stride + j] = _record(traj, np.int64(z[Z.ROW * stride + j]), t_ev, z[Z.HOLD * stride + j], y_ev,
                                        float(np.int64(z[Z.SWINGS * stride + j])))
    z[Z.EN * stride + j] = e1
    stop = _stop_of(which, y_ev, inv)
    if stop >= 0:
        _finish(z, j, stride, result, stop, t_ev)
        return
    _grab(z, j, stride, genome, k, s, grabs, traj, result, y_ev, t_ev)


@njit(cache=True, inline="always", error_model="numpy")
def _first_event(z, j, stride, genome, k, dt, spk, n, y, trig, trig1, inv):
    """Which event (a `dyn.Crossing` below N_EVENTS) the step from y to the end with sines and cosines trig1
    reaches first, and the step length to it; the inversion is one only with `inv` (the setting
    inversion_stop). Counts the root finder's RK4 steps in Z.STEPS."""
    below = z[Z.BELOW * stride + j] != 0.0
    L = k[K.L]
    _, cp, _, ct, _, cf = trig
    _, cp1, _, ct1, _, cf1 = trig1
    best = -1
    h_best = 2.0 * dt
    for which in range(N_EVENTS):
        g1 = dyn.event_value(which, L, cp1, ct1, cf1)
        if not dyn.event_reached(which, g1):
            continue
        if (which == Crossing.GRAB and not below) or (which == Crossing.INVERTED and not inv):
            continue
        g0 = dyn.event_value(which, L, cp, ct, cf)
        h_ev, ev = dyn.locate_crossing(which, k, genome, n, spk, dt, dt, y, trig, g0, g1)
        z[Z.STEPS * stride + j] += ev
        # Ties go to the stops, which come after the grab in this order.
        if h_ev < h_best or (h_ev == h_best and which != Crossing.GRAB):
            h_best = h_ev
            best = which
    return best, h_best


@njit(cache=True, inline="always", error_model="numpy")
def _stop_of(which, y_ev, inv):
    """The stop (a `dyn.Stop`) that event `which` at state y_ev is, or -1 for a grab: a grab whose pose is
    inverted (with `inv`, the setting inversion_stop; without it such a grab is a grab) or over the
    ceiling is that stop instead. Branch-free (selects), as it is inlined."""
    grab = which == Crossing.GRAB
    inverted = inv & ((which == Crossing.INVERTED) | (grab & (math.cos(y_ev[1]) < 0.0)))
    ceiling = (which == Crossing.CEILING) | (grab & (not inverted) & (math.cos(y_ev[0]) < 0.0))
    return select(inverted, np.int64(Stop.INVERTED), select(ceiling, np.int64(Stop.CEILING), np.int64(-1)))


@njit(cache=True, error_model="numpy")
def _grab(z, j, stride, genome, k, s, grabs, traj, result, y_ev, t_ev):
    """The grab at state y_ev, time t_ev (docs/model.md, A swing and the grab): the new handhold (or the
    backward stop), the plastic impact, the periodicity sum, the grab's record; then the next swing, or
    the run's end after the last."""
    ps, th, pf, ws, wt, _, en = y_ev
    L = k[K.L]
    hold = z[Z.HOLD * stride + j]
    x_new = hold + L * (math.sin(ps) - math.sin(pf))
    if not (x_new > hold + s[S.BACKWARD_TOL]):
        _finish(z, j, stride, result, np.int64(Stop.BACKWARD), t_ev)
        return
    alpha = dyn.wrap_angle(ps)
    th = dyn.wrap_angle(th)
    wt = wt + k[K.IMPACT] * L * ws * math.cos(ps - th)
    swings = np.int64(z[Z.SWINGS * stride + j]) + 1
    _add_to_periodicity(z, j, stride, alpha, th, wt)
    if swings - 1 < grabs.shape[0]:
        grabs[swings - 1, G.T] = t_ev
        grabs[swings - 1, G.X] = x_new
        grabs[swings - 1, G.ALPHA] = alpha
        grabs[swings - 1, G.THETA] = th
        grabs[swings - 1, G.OMEGA] = wt
    z[Z.HOLD * stride + j] = x_new
    z[Z.SWINGS * stride + j] = swings
    z[Z.E_GRAB * stride + j] = en
    z[Z.ALPHA * stride + j] = alpha
    z[Z.TH * stride + j] = th
    z[Z.WT * stride + j] = wt
    z[Z.T_START * stride + j] = t_ev
    if swings >= np.int64(s[S.MAX_SWINGS]):
        if np.int64(s[S.RECORD_EVERY]) > 0:
            z[Z.ROW * stride + j] = _record(traj, np.int64(z[Z.ROW * stride + j]), t_ev, x_new,
                                            (-alpha, th, alpha, 0.0, wt, 0.0, en), float(swings))
        _finish(z, j, stride, result, np.int64(Stop.COMPLETE), t_ev)
        return
    _start_swing(z, j, stride, genome, k, s, traj, result)


@njit(cache=True, inline="always", error_model="numpy")
def _add_to_periodicity(z, j, stride, alpha, th, wt):
    """Add ‖s_k − s_{k−1}‖ of the grab states s = (α, θ, ω⁺) to the lane's Z.PSUM, and keep s_k."""
    da = alpha - z[Z.PREV_A * stride + j]
    dth = th - z[Z.PREV_T * stride + j]
    dw = wt - z[Z.PREV_W * stride + j]
    d2 = da * da + dth * dth + dw * dw
    # the overflow-safe form only where the squares overflow (a genome's α0 = 1e191): elsewhere bit for bit as ever
    z[Z.PSUM * stride + j] += math.sqrt(d2) if d2 < math.inf else math.hypot(math.hypot(da, dth), dw)
    z[Z.PREV_A * stride + j] = alpha
    z[Z.PREV_T * stride + j] = th
    z[Z.PREV_W * stride + j] = wt


@njit(cache=True, inline="always", error_model="numpy")
def _loop_constants(k, s):
    spk = np.int64(s[S.STEPS_PER_KNOT])
    dt = s[S.DT]
    # spk and steps_max as floats; du is dyn.rk4_piece's (h/dt)/spk for h = dt; whether inversion is an event
    return (dyn.body_terms(k), k[K.L], dt, (dt / dt) / spk, float(spk), float(np.int64(s[S.STEPS_MAX])),
            s[S.INVERSION_STOP] != 0.0)


@njit(cache=True, error_model="numpy")
def _run_brachiator(genome, k, s, result, grabs, traj, z):
    """`run_brachiator`, compiled."""
    if z.shape[0] < WORK_SIZE:
        raise ValueError("run_brachiator: the work array z needs WORK_SIZE numbers")
    c, L, dt, du, spk, steps_max, inv = _loop_constants(k, s)
    rec_every = np.int64(s[S.RECORD_EVERY])
    lane = np.int64(0)  # not literals: the callees are compiled once, for run_lanes and for this
    stride = np.int64(LANES)
    init_lane(z, lane, stride, genome, k, s, traj, result)
    while z[Z.LIVE * LANES] != 0.0:
        vector_step(z, 1, c, L, dt, du, spk, steps_max, inv)
        if z[Z.FLAG * LANES] != 0.0:
            slow_step(z, lane, stride, genome, k, s, grabs, traj, result)
        elif rec_every > 0 and np.int64(z[Z.N * LANES]) % rec_every == 0:
            _record_lane(z, lane, stride, traj, dt)


def run_brachiator(genome, k, s, result, grabs, traj, z):
    """Simulate one brachiator from its genome to its stop (docs/model.md), in lane 0 of z.

    genome: 25 numbers (α0, θ0, ω0, A0…A10, B0…B10), used as they are.
    k: dyn.model_constants(body); s: the settings vector.
    result: a row of R_SIZE numbers, written.
    grabs: (≥0, G_SIZE), filled with the forward grabs while there is room.
    traj: (≥0, T_SIZE), filled with samples every S.RECORD_EVERY steps and
    at every grab and stop while there is room (shape (0, T_SIZE) records none).
    z: WORK_SIZE numbers of work space. The step is `vector_step` over one
    lane, the very code run_lanes runs (its loop's scalar remainder), so one
    compiled copy serves both.
    """
    warm_up()
    _run_brachiator(genome, k, s, result, grabs, traj, z)


@njit(cache=True, error_model="numpy")
def run_lane(genome, k, s, result, grabs, traj, z, lane, stride):
    """run_brachiator in lane `lane` of a work array of any stride, with `candidate_step` inlined: the GPU
    kernel's body (one thread per lane, the lanes' fields side by side for coalesced reads)."""
    if not (0 <= lane < stride and z.shape[0] >= Z_SIZE * stride):
        raise ValueError("run_lane: lane outside the work array")
    c, L, dt, du, spk, steps_max, inv = _loop_constants(k, s)
    rec_every = np.int64(s[S.RECORD_EVERY])
    init_lane(z, lane, stride, genome, k, s, traj, result)
    while z[Z.LIVE * stride + lane] != 0.0:
        candidate_step(z, lane, stride, c, L, dt, du, spk, steps_max, inv)
        if z[Z.FLAG * stride + lane] != 0.0:
            slow_step(z, lane, stride, genome, k, s, grabs, traj, result)
        elif rec_every > 0 and np.int64(z[Z.N * stride + lane]) % rec_every == 0:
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
    c, L, dt, du, spk, steps_max, inv = _loop_constants(k, s)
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
            if z[Z.LIVE * LANES + active] != 0.0:
                rows[active] = i
                active += 1
        if active == 0:
            return
        vector_step(z, active, c, L, dt, du, spk, steps_max, inv)
        for j in range(active):
            if z[Z.FLAG * LANES + j] != 0.0:
                i = rows[j]
                slow_step(z, j, stride, genomes[i], k, s, no_grabs, no_traj, results[i])
        j = 0
        while j < active:
            if z[Z.LIVE * LANES + j] != 0.0:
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
    second compile of the whole loop at first use for nothing more
    (docs/speed.md, "Why the code is shaped as it is").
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


#: The kernels `warm_up` compiles before a first run, with the argument types the drivers call them with.
SIGNATURES = {
    "vector_step": (_A1, _I8, types.UniTuple(_F8, 8), _F8, _F8, _F8, _F8, _F8, types.boolean),  # (z, active, c, …, inv)
    "init_lane": (_A1, _I8, _I8, _A1, _A1, _A1, _A2, _A1),  # (z, j, stride, genome, k, s, traj, result)
    "slow_step": (_A1, _I8, _I8, _A1, _A1, _A1, _A2, _A2, _A1),  # (z, j, stride, genome, k, s, grabs, traj, result)
    "_grab": (_A1, _I8, _I8, _A1, _A1, _A1, _A2, _A2, _A1, types.UniTuple(_F8, 7), _F8),  # (…, result, y_ev, t_ev)
}


def warm_up() -> None:
    """Compile the kernels (or load them from numba's cache) before a first run; once per process.

    With a cold cache the two cores share the work: this process compiles
    the lane setup and the grab (which the slow path calls too: the helper
    then finds them in the cache), then the vector kernel; a helper process
    (`brachiate.jitcache`) compiles the slow path meanwhile. The drivers then
    find everything compiled or cached.
    """
    jitcache.prepare(__name__, here=("init_lane", "_grab", "vector_step"), helper=("slow_step",))


jitcache.key_on_sources(globals(), [dyn.__file__])  # lanes inline dynamics: an edit there must recompile them
