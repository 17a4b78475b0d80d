"""The same brachiator built in MuJoCo: an independent engine to check ours against.

MuJoCo is a test and benchmark dependency only (``pip install brachiate[test]``);
nothing in the simulator imports this module.

The model lives in MuJoCo's x-z plane (x forward, z up, gravity −z), every
hinge about −y so that a positive joint angle turns counter-clockwise as in
docs/model.md (Coordinates). The chain is world → support arm (hinge at the hand) → torso (hinge
at the shoulder) → free arm (hinge at the shoulder), so MuJoCo's joint angles
are relative:

    q_s = φs,   q_t = θ − φs,   q_f = φf − θ.

Motor A acts on q_t with gear −1 and motor B on q_f with gear +1, which gives
the generalised forces of +τ on the arm and −τ on the torso.

The torque, linear in time between knots, is made exact at every RK4 stage
without a control callback: each motor is an ``integrator`` actuator whose
activation is the torque itself (force = act) and whose control is the slope
(act˙ = ctrl). At every knot the activation is set to the knot's value and
the control to the next slope, so MuJoCo's RK4 sees the same piecewise-linear
torque as ours, at every stage.

Grabs are found here the same way the simulator finds them, by re-stepping
MuJoCo from the start of the step with a shorter timestep (Illinois), and the
impact is computed from MuJoCo's own kinematics (shoulder velocity, torso
centre of mass, masses and inertias read back from the compiled model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..body import Body, get_body
from ..dynamics import N_KNOTS  # torque values per motor, defined once: in the dynamics
from ..genome import split

#: Radii of the drawn capsules and the ceiling's half-thickness [m]: what MuJoCo's viewer shows. Drawing only:
#: the inertias are the body's own (``inertiafromgeom="false"``) and contacts are off, so no geom touches the
#: dynamics.
ARM_RADIUS = 0.03
TORSO_RADIUS = 0.07
CEILING_HALF_THICKNESS = 0.02


def mjcf(body: Body, *, timestep: float = 5e-4, ceiling: float | None = None, extra: str = "") -> str:
    """The MJCF text of the brachiator with the support hand at the origin: the one definition of the model,
    which the tests drive (`run`) and `brachiate export` writes (`brachiate.validation.export`).

    ``ceiling`` is how far forward the drawn ceiling reaches [m] (default: 60 swings of 2 L); ``extra`` is
    MJCF inserted at the end (the export's ``<custom>`` data and ``<keyframe>``).
    """
    L, c, ma, Ia = body.arm_length, body.arm_com, body.arm_mass, body.arm_inertia
    d, mt, It, lt = body.torso_com, body.torso_mass, body.torso_inertia, body.torso_length
    g = body.gravity
    reach = 120 * L if ceiling is None else ceiling
    half = 0.5 * (reach + 2 * L)  # from one arm span behind the first handhold to `reach` ahead of it
    drawn = 'contype="0" conaffinity="0" group="1"'
    return f"""
<mujoco model="brachiator">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{timestep!r}" integrator="RK4" gravity="0 0 {-g!r}">
    <flag contact="disable" constraint="disable" energy="enable"/>
  </option>
  <visual>
    <global azimuth="90" elevation="-5"/>
  </visual>
  <worldbody>
    <light name="sun" pos="0 -10 10" dir="0 1 -1" directional="true"/>
    <geom name="ceiling" type="box" pos="{half - 2 * L!r} 0 {CEILING_HALF_THICKNESS!r}"
          size="{half!r} 0.1 {CEILING_HALF_THICKNESS!r}" rgba="0.45 0.35 0.25 1" {drawn}/>
    <body name="support_arm" pos="0 0 0">
      <joint name="q_s" type="hinge" axis="0 -1 0" pos="0 0 0"/>
      <inertial pos="0 0 {-(L - c)!r}" mass="{ma!r}" diaginertia="{Ia!r} {Ia!r} {Ia!r}"/>
      <geom name="support_arm" type="capsule" fromto="0 0 0 0 0 {-L!r}" size="{ARM_RADIUS!r}"
            rgba="0.8 0.5 0.3 1" {drawn}/>
      <site name="support_hand" pos="0 0 0"/>
      <body name="torso" pos="0 0 {-L!r}">
        <joint name="q_t" type="hinge" axis="0 -1 0" pos="0 0 0"/>
        <inertial pos="0 0 {-d!r}" mass="{mt!r}" diaginertia="{It!r} {It!r} {It!r}"/>
        <geom name="torso" type="capsule" fromto="0 0 0 0 0 {-lt!r}" size="{TORSO_RADIUS!r}"
              rgba="0.55 0.4 0.3 1" {drawn}/>
        <body name="free_arm" pos="0 0 0">
          <joint name="q_f" type="hinge" axis="0 -1 0" pos="0 0 0"/>
          <inertial pos="0 0 {c!r}" mass="{ma!r}" diaginertia="{Ia!r} {Ia!r} {Ia!r}"/>
          <geom name="free_arm" type="capsule" fromto="0 0 0 0 0 {L!r}" size="{ARM_RADIUS!r}"
                rgba="0.9 0.6 0.35 1" {drawn}/>
          <site name="free_hand" pos="0 0 {L!r}"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="motor_a" joint="q_t" gear="-1" dyntype="integrator" gainprm="1" biastype="none"/>
    <general name="motor_b" joint="q_f" gear="1" dyntype="integrator" gainprm="1" biastype="none"/>
  </actuator>{extra}
</mujoco>
"""


def build(body: str | Body = "paper", dt: float = 5e-4):
    """(MjModel, MjData) of the brachiator, RK4 at step dt."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mjcf(get_body(body), timestep=dt))
    return model, mujoco.MjData(model)


@dataclass(frozen=True)
class MujocoRun:
    """What the MuJoCo driver saw: per-step angles and the grabs."""

    t: np.ndarray  # [s] run time of every sample
    angles: np.ndarray  # (n, 3) absolute φs, θ, φf
    grabs: list  # (t, x, alpha, theta, omega)
    steps: int


def run(genome, *, body: str | Body = "paper", dt: float = 5e-4, swings: int = 3, knot_dt: float = 0.15,
        swing_time_max: float = 2.0) -> MujocoRun:
    """Drive the MuJoCo model through up to `swings` forward swings of `genome`.

    Samples every step's end (and each located grab), in the simulator's
    conventions, for comparison with ``simulate(..., record=True, record_every=1)``.
    Stops at the first swing that does not end in a forward grab.
    """
    import mujoco

    body = get_body(body)
    model, data = build(body, dt)
    g = np.asarray(genome, dtype=float)
    (alpha, theta, omega), a_knots, b_knots = split(g)
    spk = round(knot_dt / dt)
    steps_max = round(swing_time_max / dt)
    L = body.arm_length
    torso_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    hand_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "free_hand")
    m_t = float(model.body_mass[torso_id])
    i_t = float(model.body_inertia[torso_id][1])

    def absolute(qpos):
        return qpos[0], qpos[0] + qpos[1], qpos[0] + qpos[1] + qpos[2]

    def hand_height(qpos):
        ps, _, pf = absolute(qpos)
        return L * (math.cos(pf) - math.cos(ps))

    def set_motors(n):
        seg = n // spk
        if seg >= N_KNOTS - 1:
            data.act[:] = 0.0
            data.ctrl[:] = 0.0
        elif n % spk == 0:
            data.act[:] = (a_knots[seg], b_knots[seg])
            data.ctrl[:] = ((a_knots[seg + 1] - a_knots[seg]) / knot_dt, (b_knots[seg + 1] - b_knots[seg]) / knot_dt)

    hold, t0 = 0.0, 0.0
    ts, angles, grabs = [0.0], [(-alpha, theta, alpha)], []
    steps = 0
    for _ in range(swings):
        data.qpos[:] = (-alpha, theta + alpha, alpha - theta)
        data.qvel[:] = (0.0, omega, -omega)
        data.act[:] = 0.0
        data.ctrl[:] = 0.0
        mujoco.mj_forward(model, data)
        below = False
        grabbed = False
        for n in range(steps_max):
            set_motors(n)
            start = (data.qpos.copy(), data.qvel.copy(), data.act.copy(), data.ctrl.copy())
            y0 = hand_height(data.qpos)
            below = below or y0 < 0.0
            mujoco.mj_step(model, data)
            steps += 1
            y1 = hand_height(data.qpos)
            if not (below and y1 >= 0.0):
                ts.append(t0 + (n + 1) * dt)
                angles.append(absolute(data.qpos))
                continue

            def restep(h):
                data.qpos[:], data.qvel[:], data.act[:], data.ctrl[:] = (x.copy() for x in start)  # noqa: B023 - used in this iteration
                model.opt.timestep = h
                mujoco.mj_step(model, data)
                model.opt.timestep = dt
                return hand_height(data.qpos)

            a, b, fa, fb, side = 0.0, dt, y0, y1, 0
            for _ in range(80):
                if b - a <= 1e-15 * dt or fb == 0.0:
                    break
                c = b - fb * (b - a) / (fb - fa)
                if not a < c < b:
                    c = 0.5 * (a + b)
                fc = restep(c)
                if fc >= 0.0:
                    b, fb = c, fc
                    if side == 1:
                        fa *= 0.5
                    side = 1
                else:
                    a, fa = c, fc
                    if side == -1:
                        fb *= 0.5
                    side = -1
            restep(b)
            mujoco.mj_forward(model, data)
            t_grab = t0 + n * dt + b
            ps, th, pf = absolute(data.qpos)
            ts.append(t_grab)
            angles.append((ps, th, pf))
            x_new = hold + float(data.site_xpos[hand_id][0])
            if x_new <= hold + 1e-9:
                break
            # Plastic impact from MuJoCo's kinematics: torso momentum about the shoulder kept.
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_XBODY, torso_id, vel, 0)
            w_minus = -vel[1]  # rotation about −y is counter-clockwise in the plane
            v_s = (vel[3], vel[5])  # world-frame velocity of the torso frame's origin: the shoulder
            r = data.xipos[torso_id] - data.xpos[torso_id]
            r2 = r[0] ** 2 + r[2] ** 2
            omega = w_minus + m_t * (r[0] * v_s[1] - r[2] * v_s[0]) / (i_t + m_t * r2)
            alpha = math.atan2(math.sin(ps), math.cos(ps))
            theta = math.atan2(math.sin(th), math.cos(th))
            grabs.append((t_grab, x_new, alpha, theta, omega))
            hold, t0 = x_new, t_grab
            ts.append(t_grab)
            angles.append((-alpha, theta, alpha))
            grabbed = True
            break
        if not grabbed:
            break
    return MujocoRun(t=np.array(ts), angles=np.array(angles), grabs=grabs, steps=steps)
