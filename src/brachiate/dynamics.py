"""Equations of motion, RK4, in-step event location and energy across kinks (docs/model.md), in numba.

Everything here is scalar code over float64 numbers and 1-D arrays: no Python
objects, no allocation and no I/O inside the loops, so the same functions can
be compiled for the CPU (``@njit``) and, later, for CUDA (as device
functions). The state during a swing is seven numbers::

    (phi_s, theta, phi_f, w_s, w_t, w_f, energy)

absolute angles from the downward vertical, counter-clockwise positive
(docs/model.md, Coordinates), their rates, and the motor energy ∫ Σ|τ (ω_arm − ω_torso)| dt,
carried by the integrator as a seventh state (docs/model.md, Measures). The
functions pass it as one tuple ``y`` (Y_NAMES), with the sines and cosines of
its angles as another, ``trig`` (TRIG_NAMES). The flat vectors (constants K,
settings S, a result row R) are declared once, a name, unit and meaning a
field; their offsets (IntEnums) and names are made from the declaration.

Equations of motion (Lagrange, support hand pinned at the origin). With
c the arm's centre-of-mass distance from the shoulder and d the torso's:

    M11 = m_a (L−c)² + I_a + (m_t + m_a) L²      M12 = m_t L d cos(φs − θ)
    M22 = m_t d² + I_t                           M13 = −m_a L c cos(φs − φf)
    M33 = m_a c² + I_a                           M23 = 0

    M q̈ = Q − C(q, q̇) − ∂V/∂q,   Q = (τA, −τA − τB, τB)

Because M23 = 0 the 3×3 solve is a Schur complement on φs: no pivoting, two
divisions that are constants of the body and one that is not.

Time inside a swing is an integer step count ``n`` (t = n dt): the torque is
piecewise linear with knots every 0.15 s and zero after 1.5 s, and the step
is required to divide the knot spacing and the swing limit, so no step
straddles a kink or the jump (docs/model.md, Motors) and the swing limit of 2.0 s falls on a
step boundary.

Three RK4 entry points, each for a reason:

* `rk4_stages`: the arithmetic of one step, torques and rotation given,
  inlined and branch-free: the lanes' vector loop runs it with the series
  rotation (`rotated`), and `rk4_piece` with the exact one.
* `rk4_piece`: a step or part of one (event location, the pieces between
  kinks), the torques from the genome: a call, so the scalar path shares one
  compiled copy.
* `rk4_step`: a step from the state alone (its sines and cosines from the
  library): for tests and studies of the integrator.

The run loop that drives these functions (swings, grabs, stops, SIMD lanes)
is `brachiate.lanes`.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

# Flat float64 vectors, for the kernels: each declared once, a (name, unit, meaning) a field in order; its
# offsets are an IntEnum numbered from that list (numba compiles ``k[K.L]`` as ``k[8]``), and X_NAMES and
# X_SIZE follow from it. `_layout` makes them; the module constants K_L, S_DT, R_STEPS, STOP_TIMEOUT, … are
# the same offsets as plain integers, generated at the end of this block for code that names them so.


def _layout(name: str, fields) -> type[IntEnum]:
    """The offsets of `fields` (tuples whose first item is a field's name), as an IntEnum of the names in
    upper case, numbered 0, 1, … in order."""
    return IntEnum(name, [(field[0].upper(), i) for i, field in enumerate(fields)], module=__name__)


# --- the state during a swing (a tuple `y`), and the sines and cosines carried with it (`trig`) --------------
Y_NAMES = ("phi_s", "theta", "phi_f", "w_s", "w_t", "w_f", "energy")  # [rad] ×3, [rad/s] ×3, [J]
TRIG_NAMES = ("sin_phi_s", "cos_phi_s", "sin_theta", "cos_theta", "sin_phi_f", "cos_phi_f")

#: The constants vector k (`model_constants`), offsets K.
MODEL_CONSTANTS = (
    ("m11", "kg m²", "M11"),
    ("a", "kg m²", "m_t L d: M12 = A cos(φs − θ)"),
    ("b", "kg m²", "m_a L c: M13 = −B cos(φs − φf)"),
    ("m22", "kg m²", "M22"),
    ("m33", "kg m²", "M33"),
    ("g1", "N m", "∂V/∂φs = G1 sin φs"),
    ("g2", "N m", "∂V/∂θ = G2 sin θ"),
    ("g3", "N m", "∂V/∂φf = G3 sin φf"),
    ("l", "m", "arm length"),
    ("impact", "1/m", "m_t d / (I_t + m_t d²): the grab's ω jump per unit L ω_s cos(φs − θ)"),
    ("inv22", "1/(kg m²)", "1 / M22"),
    ("inv33", "1/(kg m²)", "1 / M33"),
)
K = _layout("K", MODEL_CONSTANTS)
K_NAMES = tuple(name for name, _, _ in MODEL_CONSTANTS)
K_SIZE = len(K_NAMES)

#: The settings vector s (`simulation.Settings.vector`), offsets S.
SETTINGS_VECTOR = (
    ("dt", "s", "the RK4 step"),
    ("steps_per_knot", "1", "steps between two torque knots (knot_dt / dt)"),
    ("steps_max", "1", "steps in the longest allowed swing (swing_time_max / dt)"),
    ("max_swings", "1", "swings after which the run is complete"),
    ("record_every", "1", "a trajectory sample every this many steps (record=True; 0: none)"),
    ("backward_tol", "m", "a grab must land more than this ahead of the handhold"),
    ("inversion_stop", "1", "1: a torso turned over stops the run (inverted); 0: it may turn over"),
)
S = _layout("S", SETTINGS_VECTOR)
S_NAMES = tuple(name for name, _, _ in SETTINGS_VECTOR)
S_SIZE = len(S_NAMES)

# --- layout of a genome (docs/model.md, Genome): its gene groups, in order, each with its genes' names -------
N_KNOTS = 11  # torque values per motor in a genome (docs/model.md, Motors)
GENE_GROUPS = (
    ("start", ("alpha0", "theta0", "omega0")),  # the first swing's α0 [rad], θ0 [rad], ω0 [rad/s]
    ("knots_a", tuple(f"A{i}" for i in range(N_KNOTS))),  # motor A's torque at t = 0, 0.15, …, 1.5 s [N m]
    ("knots_b", tuple(f"B{i}" for i in range(N_KNOTS))),  # motor B's, at the same knots [N m]
)
GENE_NAMES = tuple(name for _, names in GENE_GROUPS for name in names)
GENOME_SIZE = len(GENE_NAMES)
#: Offsets for the kernels: Gene.ALPHA0, Gene.THETA0, Gene.OMEGA0; knot i of motor A is Gene.A0 + i, of B Gene.B0 + i
Gene = IntEnum("Gene", [(name.upper(), i) for i, name in enumerate(GENE_NAMES)], module=__name__)

#: The stop reasons, in the order of docs/model.md, Stops (a result row's "stop" is one's offset, Stop).
STOPS = (
    ("timeout", "", "a swing lasted longer than swing_time_max"),
    ("backward", "", "a grab landed at or behind the handhold (not backward_tol ahead of it)"),
    ("complete", "", "max_swings swings are done"),
    ("inverted", "", "the torso turned over, its hip above its shoulder (with the setting inversion_stop)"),
    ("ceiling", "", "the shoulder rose above the ceiling"),
    ("numerical", "", "the state stopped being finite"),
)
Stop = _layout("Stop", STOPS)
STOP_NAMES = tuple(name for name, _, _ in STOPS)

#: One result row of the kernels, offsets R (the measures that `simulation` makes of it: `simulation.MEASURES`).
RESULT_ROW = (
    ("distance", "m", "the last handhold's x minus the first's"),
    ("energy", "J", "motor energy to the last forward grab"),
    ("energy_total", "J", "motor energy over the whole run"),
    ("periodicity", "1/|Δs|", "the paper's periodicity of the grab states"),
    ("swings", "1", "forward grabs made"),
    ("stop", "1", "why the run stopped: an offset of STOPS"),
    ("sim_time", "s", "simulated time at the stop"),
    ("steps", "1", "RK4 steps taken, root-finding steps included"),
    ("traj_rows", "1", "trajectory samples written (record=True)"),
)
R = _layout("R", RESULT_ROW)
R_NAMES = tuple(name for name, _, _ in RESULT_ROW)
R_SIZE = len(R_NAMES)

# The offsets as plain module constants (K_M11, …, S_DT, …, STOP_TIMEOUT, …, R_DISTANCE, …), generated from
# the declarations above, never numbered by hand.
globals().update({f"{prefix}_{f.name}": int(f) for prefix, layout in (("K", K), ("S", S), ("STOP", Stop), ("R", R))
                  for f in layout})

# --- one grab record (a row of `grabs`) and one trajectory sample (a row of `traj`) ---------------------------
G_NAMES = ("t", "x", "alpha", "theta", "omega")  # simulation.Grab's fields
G_SIZE = len(G_NAMES)
#: A grab record's columns (``grabs[i, G.ALPHA]``).
G = IntEnum("G", [(name.upper(), i) for i, name in enumerate(G_NAMES)], module=__name__)
T_NAMES = ("t", "hold") + Y_NAMES + ("swing",)  # the handhold's x, then the state y
T_SIZE = len(T_NAMES)
#: A trajectory sample's columns (``traj[row, T.PHI_S]``).
T = IntEnum("T", [(name.upper(), i) for i, name in enumerate(T_NAMES)], module=__name__)

_ROOT_ITERS = 80
_PI = math.pi


def mass_matrix_terms(body) -> tuple[float, float, float, float, float]:
    """(M11, A, B, M22, M33) of the module docstring [kg m²], for a `brachiate.body.Body`: M12 = A cos(φs − θ),
    M13 = −B cos(φs − φf). The equations of motion and the kinetic energy both read them from here."""
    L, ma, c, Ia = body.arm_length, body.arm_mass, body.arm_com, body.arm_inertia
    mt, d, It = body.torso_mass, body.torso_com, body.torso_inertia
    return ma * (L - c) ** 2 + Ia + (mt + ma) * L**2, mt * L * d, ma * L * c, mt * d**2 + It, ma * c**2 + Ia


def model_constants(body) -> np.ndarray:
    """The constants of the equations of motion for a `brachiate.body.Body` (the K_NAMES vector)."""
    L, ma, c = body.arm_length, body.arm_mass, body.arm_com
    mt, d, g = body.torso_mass, body.torso_com, body.gravity
    k = np.zeros(K_SIZE)
    k[K.M11], k[K.A], k[K.B], k[K.M22], k[K.M33] = mass_matrix_terms(body)
    k[K.G1] = g * (ma * (L - c) + (mt + ma) * L)
    k[K.G2] = g * mt * d
    k[K.G3] = -g * ma * c
    k[K.L] = L
    k[K.IMPACT] = mt * d / k[K.M22]
    k[K.INV22] = 1.0 / k[K.M22]
    k[K.INV33] = 1.0 / k[K.M33]
    return k


@intrinsic
def select(typingctx, cond, a, b):
    """`a if cond else b` for two numbers of one type, as one LLVM ``select``.

    Python's conditional expression is a branch and two blocks in numba's IR,
    and numba copies an inlined function's whole scope once per block: the
    lanes' commit (twenty of them) then cost seconds of compile time. A
    select is neither, and it vectorizes.
    """
    if not isinstance(cond, types.Boolean) or a != b or not isinstance(a, (types.Float, types.Integer)):
        return None
    sig = a(cond, a, b)

    def codegen(context, builder, signature, args):
        return builder.select(args[0], args[1], args[2])

    return sig, codegen


@njit(cache=True, error_model="numpy")
def wrap_angle(a):
    """a wrapped to (−π, π]. A call, not inlined: its branches would cost compile time at each call site."""
    if -_PI < a <= _PI:
        return a  # unchanged, bit for bit
    if abs(a) < 1e6:
        w = a - 2.0 * _PI * math.floor((a + _PI) / (2.0 * _PI))
    else:  # far out (a genome's α0 = 1e17): the library's exact range reduction, not a rounded multiple of 2π
        w = math.atan2(math.sin(a), math.cos(a))
    if w <= -_PI:
        w += 2.0 * _PI
    elif w > _PI:
        w -= 2.0 * _PI
    return w


@njit(cache=True, inline="always", error_model="numpy")
def body_terms(k):
    """The constants the accelerations read, as a tuple: loaded once, outside the loops."""
    return (k[K.A], k[K.B], k[K.G1], k[K.G2], k[K.G3], k[K.INV22], k[K.INV33], k[K.M11])


@njit(cache=True, inline="always", error_model="numpy")
def accelerations(c, sp, cp, st, ct, sf, cf, ws, wt, wf, tau_a, tau_b):
    """Accelerations (φs¨, θ¨, φf¨) and motor power, from `body_terms` c.

    The angles come as their sines and cosines (sp = sin φs, ct = cos θ, …):
    the differences φs − θ and φs − φf then cost products, not trig calls.
    """
    k_a, k_b, k_g1, k_g2, k_g3, inv22, inv33, m11 = c
    s12 = sp * ct - cp * st  # sin(φs − θ)
    c12 = cp * ct + sp * st
    s13 = sp * cf - cp * sf  # sin(φs − φf)
    c13 = cp * cf + sp * sf
    m12 = k_a * c12
    m13 = -k_b * c13
    r1 = tau_a - k_a * s12 * wt * wt + k_b * s13 * wf * wf - k_g1 * sp
    r2 = -tau_a - tau_b + k_a * s12 * ws * ws - k_g2 * st
    r3 = tau_b - k_b * s13 * ws * ws - k_g3 * sf
    a_s = (r1 - m12 * r2 * inv22 - m13 * r3 * inv33) / (m11 - m12 * m12 * inv22 - m13 * m13 * inv33)
    a_t = (r2 - m12 * a_s) * inv22
    a_f = (r3 - m13 * a_s) * inv33
    power = abs(tau_a * (ws - wt)) + abs(tau_b * (wf - wt))
    return a_s, a_t, a_f, power


@njit(cache=True, inline="always", error_model="numpy")
def derivative(k, sp, cp, st, ct, sf, cf, ws, wt, wf, tau_a, tau_b):
    """`accelerations` for the constants vector k."""
    return accelerations(body_terms(k), sp, cp, st, ct, sf, cf, ws, wt, wf, tau_a, tau_b)


SMALL_ROTATION = 0.05  # below this |δ| [rad] the series below is exact to rounding (δ¹¹/11! < 1e-22)
_S3, _S5, _S7, _S9 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
_C2, _C4, _C6, _C8, _C10 = -0.5, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0, -1.0 / 3628800.0


@njit(cache=True, inline="always", error_model="numpy")
def rotated_series(s0, c0, delta):
    """(sin, cos) of a + δ from s0 = sin a, c0 = cos a, by a short Taylor series for δ and one rotation.

    An RK4 stage moves each angle by a small δ from the step's start; for
    |δ| ≤ SMALL_ROTATION the series is exact to rounding and replaces two trig
    calls. It is branch-free, so a loop of it vectorizes.
    """
    d2 = delta * delta
    # Horner in δ²; multiplications by the exact reciprocals' roundings, no divisions.
    sd = delta * (1.0 + d2 * (_S3 + d2 * (_S5 + d2 * (_S7 + d2 * _S9))))
    cd = 1.0 + d2 * (_C2 + d2 * (_C4 + d2 * (_C6 + d2 * (_C8 + d2 * _C10))))
    return s0 * cd + c0 * sd, c0 * cd - s0 * sd


@njit(cache=True, inline="always", error_model="numpy")
def rotated(s0, c0, a0, delta):
    """`rotated_series` in `rk4_stages`' form (a0 = the angle itself, unused): the lanes' rotation.

    Whatever δ: `rk4_stages` reports a δ over SMALL_ROTATION, for the caller
    to take the step again with `rotated_exact`.
    """
    return rotated_series(s0, c0, delta)


@njit(cache=True, error_model="numpy")
def rotated_exact(s0, c0, a0, delta):
    """`rotated`, or the library's sin and cos of a0 + δ where |δ| > SMALL_ROTATION (wild genomes).

    A call, not inlined by numba: the scalar path's rotation. Its branch
    stays out of the callers' numba IR, where every block of an inlined
    function costs a copy of its whole scope at compile time.
    """
    if abs(delta) > SMALL_ROTATION:
        a = a0 + delta
        return math.sin(a), math.cos(a)
    return rotated_series(s0, c0, delta)


@njit(cache=True, inline="always", error_model="numpy")
def torque_line(genome, segment):
    """Both motors' torque on knot interval `segment` as lines a + u (b − a), u ∈ [0, 1]: (aA, bA − aA, aB, bB − aB).

    Zero after the last knot. a + u·0 is exactly `torque`'s 0.0 there, so
    either form gives the same numbers bit for bit. Branch-free (selects, the
    reads kept inside the genome), as `rk4_piece` inlines it.
    """
    after = segment >= N_KNOTS - 1
    i = min(segment, N_KNOTS - 2)
    a = genome[Gene.A0 + i]
    b = genome[Gene.B0 + i]
    return (
        select(after, 0.0, a),
        select(after, 0.0, genome[Gene.A0 + i + 1] - a),
        select(after, 0.0, b),
        select(after, 0.0, genome[Gene.B0 + i + 1] - b),
    )


@njit(cache=True, inline="always", error_model="numpy")
def torque(genome, offset, segment, u):
    """Motor torque at fraction u ∈ [0, 1] of knot interval `segment`; zero after the last knot."""
    if segment >= N_KNOTS - 1:
        return 0.0
    a = genome[offset + segment]
    return a + u * (genome[offset + segment + 1] - a)


@njit(cache=True, inline="always", error_model="numpy")
def trig_of(y):
    """The sines and cosines of the state's angles from the library (TRIG_NAMES), for a state with none carried."""
    return math.sin(y[0]), math.cos(y[0]), math.sin(y[1]), math.cos(y[1]), math.sin(y[2]), math.cos(y[2])


@njit(cache=True, inline="always", error_model="numpy")
def rk4_stages(c, h, y, trig, torques, rotate):
    """The four stages of one classical RK4 step of length h from state y (Y_NAMES) and its sines and cosines
    trig (TRIG_NAMES); torques = (τA, τB) at the step's start, middle and end, six numbers.

    `rotate` is how the angles move inside the step: `rotated` (the series,
    inlined and branch-free: the lanes) or `rotated_exact` (a call: the
    scalar path). numba inlines a call through the argument like a direct one.

    Returns the new state, the angles' increments over the step (dφs, dθ,
    dφf) and whether any rotation was by more than SMALL_ROTATION (a step
    taken with `rotated` is then not exact, and must be taken again with
    `rotated_exact`).
    """
    ps, th, pf, ws, wt, wf, en = y
    sp, cp, st, ct, sf, cf = trig
    ta0, tb0, ta1, tb1, ta2, tb2 = torques
    hh = 0.5 * h
    a1s, a1t, a1f, p1 = accelerations(c, sp, cp, st, ct, sf, cf, ws, wt, wf, ta0, tb0)
    v2s, v2t, v2f = ws + hh * a1s, wt + hh * a1t, wf + hh * a1f
    d2s, d2t, d2f = hh * ws, hh * wt, hh * wf
    sp2, cp2 = rotate(sp, cp, ps, d2s)
    st2, ct2 = rotate(st, ct, th, d2t)
    sf2, cf2 = rotate(sf, cf, pf, d2f)
    a2s, a2t, a2f, p2 = accelerations(c, sp2, cp2, st2, ct2, sf2, cf2, v2s, v2t, v2f, ta1, tb1)
    v3s, v3t, v3f = ws + hh * a2s, wt + hh * a2t, wf + hh * a2f
    d3s, d3t, d3f = hh * v2s, hh * v2t, hh * v2f
    sp3, cp3 = rotate(sp, cp, ps, d3s)
    st3, ct3 = rotate(st, ct, th, d3t)
    sf3, cf3 = rotate(sf, cf, pf, d3f)
    a3s, a3t, a3f, p3 = accelerations(c, sp3, cp3, st3, ct3, sf3, cf3, v3s, v3t, v3f, ta1, tb1)
    v4s, v4t, v4f = ws + h * a3s, wt + h * a3t, wf + h * a3f
    d4s, d4t, d4f = h * v3s, h * v3t, h * v3f
    sp4, cp4 = rotate(sp, cp, ps, d4s)
    st4, ct4 = rotate(st, ct, th, d4t)
    sf4, cf4 = rotate(sf, cf, pf, d4f)
    a4s, a4t, a4f, p4 = accelerations(c, sp4, cp4, st4, ct4, sf4, cf4, v4s, v4t, v4f, ta2, tb2)

    h6 = h / 6.0
    dps = h6 * (ws + 2.0 * v2s + 2.0 * v3s + v4s)
    dth = h6 * (wt + 2.0 * v2t + 2.0 * v3t + v4t)
    dpf = h6 * (wf + 2.0 * v2f + 2.0 * v3f + v4f)
    # | not or: no branches, so the lanes' loop stays vectorizable
    big = (
        (abs(d2s) > SMALL_ROTATION) | (abs(d2t) > SMALL_ROTATION) | (abs(d2f) > SMALL_ROTATION)
        | (abs(d3s) > SMALL_ROTATION) | (abs(d3t) > SMALL_ROTATION) | (abs(d3f) > SMALL_ROTATION)
        | (abs(d4s) > SMALL_ROTATION) | (abs(d4t) > SMALL_ROTATION) | (abs(d4f) > SMALL_ROTATION)
        | (abs(dps) > SMALL_ROTATION) | (abs(dth) > SMALL_ROTATION) | (abs(dpf) > SMALL_ROTATION)
    )
    y1 = (
        ps + dps,
        th + dth,
        pf + dpf,
        ws + h6 * (a1s + 2.0 * a2s + 2.0 * a3s + a4s),
        wt + h6 * (a1t + 2.0 * a2t + 2.0 * a3t + a4t),
        wf + h6 * (a1f + 2.0 * a2f + 2.0 * a3f + a4f),
        en + h6 * (p1 + 2.0 * p2 + 2.0 * p3 + p4),
    )
    return y1, (dps, dth, dpf), big


@njit(cache=True, error_model="numpy")
def rk4_piece(k, genome, n, spk, dt, h0, h, y, trig):
    """The state after an RK4 step of length h that starts h0 into swing step n (h0 + h ≤ dt), torques
    from the genome, exact rotations.

    The torque is linear over the knot interval holding step n, so stages are
    evaluated on that interval's line: h < dt is a partial step used to locate
    events, and it uses the same torques as the full step would at those times.
    A call, not inlined: the slow path, event location and kink integration
    share this one compiled copy (inlining it at each call site was no faster,
    measured, and made the first compile much longer: docs/speed.md, "Why the
    code is shaped as it is").
    """
    seg = n // spk
    u0 = (n - seg * spk) / spk + (h0 / dt) / spk
    du = (h / dt) / spk
    ta, dta, tb, dtb = torque_line(genome, seg)  # what `torque` gives at the three stage times
    u1 = u0 + 0.5 * du
    u2 = u0 + du
    torques = (ta + u0 * dta, tb + u0 * dtb, ta + u1 * dta, tb + u1 * dtb, ta + u2 * dta, tb + u2 * dtb)
    y1, _, _ = rk4_stages(body_terms(k), h, y, trig, torques, rotated_exact)
    return y1


@njit(cache=True, error_model="numpy")
def rk4_step(k, genome, n, spk, dt, h, y):
    """`rk4_piece` from swing step n's start, from the state y alone (its sines and cosines from the
    library): the entry for tests and studies of the integrator."""
    return rk4_piece(k, genome, n, spk, dt, 0.0, h, y, trig_of(y))


@njit(cache=True, inline="always", error_model="numpy")
def motor_power(genome, offset, seg, u, w_arm, w_torso):
    return torque(genome, offset, seg, u) * (w_arm - w_torso)


#: The crossings located inside a step, offsets Crossing (``locate_crossing(Crossing.GRAB, …)``): first the
#: events (their function g crossing from one sign to the other), then the kinks of the energy integrand (a
#: motor's power changing sign); the unit is g's.
CROSSINGS = (
    ("grab", "m", "free hand height L (cos φf − cos φs): from < 0 to ≥ 0"),
    ("inverted", "1", "cos θ (hip above shoulder when < 0): from ≥ 0 to < 0"),
    ("ceiling", "1", "cos φs (shoulder above ceiling when < 0): from ≥ 0 to < 0"),
    ("kink_a", "W", "motor A's power τA (ω_s − ω_t) changes sign"),
    ("kink_b", "W", "motor B's power τB (ω_f − ω_t) changes sign"),
)
Crossing = _layout("Crossing", CROSSINGS)
#: The events are the crossings before the first kink: Crossing 0, …, N_EVENTS − 1.
N_EVENTS = int(Crossing.KINK_A)


@njit(cache=True, inline="always", error_model="numpy")
def event_value(which, L, cp, ct, cf):
    """The event function from the cosines of φs, θ, φf."""
    if which == Crossing.GRAB:
        return L * (cf - cp)
    if which == Crossing.INVERTED:
        return ct
    return cp


@njit(cache=True, inline="always", error_model="numpy")
def event_reached(which, g):
    if which == Crossing.GRAB:
        return g >= 0.0
    return g < 0.0


@njit(cache=True, error_model="numpy")
def _crossing_value(which, k, genome, n, spk, dt, h, y):
    if which == Crossing.KINK_A or which == Crossing.KINK_B:
        seg = n // spk
        u = (n - seg * spk) / spk + (h / dt) / spk
        if which == Crossing.KINK_A:
            return motor_power(genome, Gene.A0, seg, u, y[3], y[4])
        return motor_power(genome, Gene.B0, seg, u, y[5], y[4])
    return event_value(which, k[K.L], math.cos(y[0]), math.cos(y[1]), math.cos(y[2]))


@njit(cache=True, error_model="numpy")
def locate_crossing(which, k, genome, n, spk, dt, h, y, trig, g0, g1):
    """Step length h* ∈ (0, h] at which crossing `which` happens inside a step of length h from state y
    (and its sines and cosines trig), where the crossing's function goes from g0 to g1.

    Illinois (modified regula falsi) on g(RK4(y0, h*)): the crossing is found
    to the integrator's own accuracy, not at the step's end. Returns h* and
    the RK4 evaluations spent; h* is on the far side of the crossing, so a
    located pose satisfies its event's condition. Events are closed to
    1e-15 dt; kinks, which only split the energy quadrature (an error δ in
    the kink costs O(δ²) energy), to 1e-8 dt.
    """
    kink = which == Crossing.KINK_A or which == Crossing.KINK_B
    tol = (1e-8 if kink else 1e-15) * dt
    a = 0.0
    b = h
    fa = g0
    fb = g1
    side = 0
    evals = 0
    for _ in range(_ROOT_ITERS):
        if b - a <= tol or fb == 0.0:
            break
        c = b - fb * (b - a) / (fb - fa)
        if not (a < c < b):
            c = 0.5 * (a + b)
        yc = rk4_piece(k, genome, n, spk, dt, 0.0, c, y, trig)
        evals += 1
        fc = _crossing_value(which, k, genome, n, spk, dt, c, yc)
        far = ((fc > 0.0) == (g1 > 0.0)) if kink else event_reached(which, fc)
        if far:
            b = c
            fb = fc
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a = c
            fa = fc
            if side == -1:
                fb *= 0.5
            side = -1
    return b, evals


@njit(cache=True, error_model="numpy")
def step_energy(k, genome, n, spk, dt, h, y, trig, y1):
    """Motor energy at the end of a step of length h from state y (sines and cosines trig) whose RK4 result is y1.

    The integrand |τ (ω_arm − ω_torso)| has a kink where a motor's power
    changes sign; RK4's quadrature across a kink is only first-order
    accurate, and that, not the mechanics, limited the step. Where a motor's
    power has changed sign over the step, the kink is located and the energy
    integrated piecewise on either side of it (the mechanical state stays the
    full step's, so trajectories are the plain RK4 ones). Returns the energy
    and the RK4 evaluations spent. A call: `lanes.slow_step` runs this one
    compiled copy for full and short steps alike.
    """
    seg = n // spk
    u0 = (n - seg * spk) / spk
    u1 = u0 + (h / dt) / spk
    pa0 = motor_power(genome, Gene.A0, seg, u0, y[3], y[4])
    pa1 = motor_power(genome, Gene.A0, seg, u1, y1[3], y1[4])
    pb0 = motor_power(genome, Gene.B0, seg, u0, y[5], y[4])
    pb1 = motor_power(genome, Gene.B0, seg, u1, y1[5], y1[4])
    kink_a = pa0 * pa1 < 0.0
    kink_b = pb0 * pb1 < 0.0
    if not (kink_a or kink_b):
        return y1[6], 0  # the common case: no kink in this step
    return _energy_across_kinks(k, genome, n, spk, dt, h, y, trig, y1, (kink_a, kink_b), (pa0, pa1, pb0, pb1))


@njit(cache=True, error_model="numpy")
def _energy_across_kinks(k, genome, n, spk, dt, h, y, trig, y1, kinks, powers):
    """step_energy's slow path: locate the kinks, integrate the energy piece by piece.

    kinks: whether motor A's and motor B's power changed sign; powers: (A's at the step's start, at its end,
    B's at its start, at its end).
    """
    kink_a, kink_b = kinks
    pa0, pa1, pb0, pb1 = powers
    evals = 0
    c1 = h
    c2 = h
    # np.int64(...): a plain integer, not a literal, so locate_crossing is compiled once for all events
    if kink_a:
        c1, e = locate_crossing(np.int64(Crossing.KINK_A), k, genome, n, spk, dt, h, y, trig, pa0, pa1)
        evals += e
    if kink_b:
        c2, e = locate_crossing(np.int64(Crossing.KINK_B), k, genome, n, spk, dt, h, y, trig, pb0, pb1)
        evals += e
    if c2 < c1:
        c1, c2 = c2, c1
    # Pieces [0, c1], [c1, c2], [c2, h]; empty ones are skipped. Each starts from the library's sin and cos.
    energy = y[6]
    piece = y
    off = 0.0
    for cut in (c1, c2, h):
        if cut <= off:
            continue
        end = rk4_piece(k, genome, n, spk, dt, off, cut - off, piece, trig_of(piece))
        evals += 1
        energy += end[6] - piece[6]
        piece = end
        off = cut
    if math.isnan(energy) or math.isinf(energy):
        # A state so wild that the pieces overflow where the whole step did not: keep RK4's own sum.
        return y1[6], evals
    return energy, evals


def mechanical_energy(body, ps, th, pf, ws, wt, wf):
    """Kinetic plus potential energy [J] of the swinging brachiator (plain numpy, not the hot path).

    Potential energy is zero with every centre of mass at the ceiling's
    height. Accepts scalars or arrays.
    """
    L, c, ma = body.arm_length, body.arm_com, body.arm_mass
    d, mt, g = body.torso_com, body.torso_mass, body.gravity
    m11, a, b, m22, m33 = mass_matrix_terms(body)
    kinetic = 0.5 * (
        m11 * ws**2 + m22 * wt**2 + m33 * wf**2
        + 2.0 * a * np.cos(ps - th) * ws * wt
        - 2.0 * b * np.cos(ps - pf) * ws * wf
    )
    potential = -g * ((ma * (L - c) + (mt + ma) * L) * np.cos(ps) + mt * d * np.cos(th) - ma * c * np.cos(pf))
    return kinetic + potential
