"""A brachiator in another tool's format: the MuJoCo model (MJCF) of its body, with its genome's gait (docs/export.md).

`mjcf_of(genome, body=..., settings=...)` is the text of an MJCF file that
MuJoCo loads and its viewer shows (capsules for the arms and the torso, the
ceiling as a bar), built by `mujoco_model.mjcf`, the model the tests check
against ours. What it adds is the gait:

- the keyframe ``start``: the first swing's state from the genome's
  (α0, θ0, ω0), both motors at their first knot;
- the custom numeric ``brachiate_schedule``: the torque schedule of a swing,
  one row ``(t, τA, τB, dτA/dt, dτB/dt)`` a knot. Each motor is an
  ``integrator`` actuator whose activation is its torque (force = act) and
  whose control is the torque's slope (act˙ = ctrl); at the time of each row
  a replay sets ``act`` to the row's torques and ``ctrl`` to its slopes, which
  is the piecewise-linear torque of docs/model.md (Motors) at every RK4 stage;
- the step (``option timestep``), the genome (``brachiate_genome``), the knot
  spacing and the swing limit, so that nothing else is needed to replay it.

`write` puts it in a file (never one of a run folder's own, never over a
file unless asked). Writing the file needs no MuJoCo; `replay` (which reads nothing but the
compiled model) does.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..body import Body, get_body
from ..dynamics import N_KNOTS
from ..genome import split
from ..runs import atomic_write, run_owning
from ..simulation import Settings, as_genome
from . import mujoco_model


class ExportError(ValueError):
    """A file that `write` cannot or must not write: the message names it and why."""


#: The formats `brachiate export` writes.
FORMATS = ("mjcf",)
#: The custom numeric that holds the torque schedule, and its columns.
SCHEDULE = "brachiate_schedule"
SCHEDULE_COLUMNS = ("t", "torque_a", "torque_b", "slope_a", "slope_b")


def schedule(genome, settings: Settings) -> np.ndarray:
    """A swing's torque schedule, one row (t, τA, τB, dτA/dt, dτB/dt) per knot: on [t_k, t_k+1) the torque
    is τ + (t − t_k) dτ/dt; from the last knot on, zero (the last row)."""
    g = as_genome(genome)
    _, a, b = split(g)
    h = settings.knot_dt
    rows = [(k * h, a[k], b[k], (a[k + 1] - a[k]) / h, (b[k + 1] - b[k]) / h) for k in range(N_KNOTS - 1)]
    rows.append(((N_KNOTS - 1) * h, 0.0, 0.0, 0.0, 0.0))
    return np.array(rows, dtype=float)


def start_state(genome) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """MuJoCo's (qpos, qvel) at the first swing's start: relative joint angles (docs of `mujoco_model`)."""
    g = as_genome(genome)
    alpha, theta, omega = (float(x) for x in split(g).start)
    return (-alpha, theta + alpha, alpha - theta), (0.0, omega, -omega)


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def mjcf_of(genome, *, body: str | Body = "paper", settings: Settings | None = None) -> str:
    """The MJCF text of `genome`'s brachiator: the body, the step, the first swing's start and the torque
    schedule (the module docstring says how to replay it). GenomeError for a genome that is not 25 finite
    numbers, BodyError for an unknown body."""
    body = get_body(body)
    settings = settings or Settings()
    g = as_genome(genome)
    table = schedule(g, settings)
    qpos, qvel = start_state(g)
    first = table[0]
    extra = f"""
  <custom>
    <numeric name="brachiate_genome" size="{g.size}" data="{_numbers(g)}"/>
    <numeric name="brachiate_knot_dt" size="1" data="{settings.knot_dt!r}"/>
    <numeric name="brachiate_swing_time_max" size="1" data="{settings.swing_time_max!r}"/>
    <numeric name="{SCHEDULE}" size="{table.size}" data="{_numbers(table)}"/>
    <text name="brachiate_schedule_columns" data="{' '.join(SCHEDULE_COLUMNS)}"/>
  </custom>
  <keyframe>
    <key name="start" time="0" qpos="{_numbers(qpos)}" qvel="{_numbers(qvel)}"
         act="{_numbers(first[1:3])}" ctrl="{_numbers(first[3:5])}"/>
  </keyframe>"""
    reach = 2 * body.arm_length * settings.max_swings
    return mujoco_model.mjcf(body, timestep=settings.dt, ceiling=reach, extra=extra)


def write(path: str | Path, genome, *, body: str | Body = "paper", settings: Settings | None = None,
          force: bool = False) -> Path:
    """Write `genome`'s MJCF (`mjcf_of`) to `path`, atomically; the path. ExportError for a folder, a file of
    a run folder (only its run writes those), an existing file unless ``force``, or a place that cannot be
    written, before anything is written there."""
    text = mjcf_of(genome, body=body, settings=settings)
    path = Path(path)
    if path.is_dir():
        raise ExportError(f"{path}: is a folder (give --out a file name)")
    run = run_owning(path)
    if run is not None:
        raise ExportError(f"{path}: one of the files of the run folder {run}; only its run writes them "
                          "(choose another --out)")
    if (path.exists() or path.is_symlink()) and not force:
        raise ExportError(f"{path}: exists; give --force to replace it, or choose another --out")
    try:
        atomic_write(path, text.encode())
    except OSError as e:
        raise ExportError(f"{path}: cannot be written ({e.strerror or e})") from None
    return path


@dataclass(frozen=True)
class Replay:
    """A replayed swing: every step's end, in MuJoCo's terms and in the simulator's absolute angles."""

    t: np.ndarray  # [s] time of each sample, the start included
    qpos: np.ndarray  # (n, 3) MuJoCo's relative joint angles
    angles: np.ndarray  # (n, 3) absolute φs, θ, φf (docs/model.md, Coordinates)
    rates: np.ndarray  # (n, 3) their rates ωs, ωt, ωf
    free_hand_height: np.ndarray  # [m] the free hand's height above the ceiling's line (z = 0)


def replay(model, data=None, *, duration: float | None = None) -> Replay:
    """Drive a model written by `mjcf_of` as the file says: from keyframe ``start``, at each row's time of
    ``brachiate_schedule`` set ``act`` and ``ctrl`` to it, step at ``option timestep``. For ``duration``
    (default: the file's swing limit) [s]; the grab, which ends the swing, is the simulator's
    (docs/model.md, "A swing and the grab"), not MuJoCo's: the free hand's height is returned to find it."""
    import mujoco

    if data is None:
        data = mujoco.MjData(model)

    def numeric(name: str) -> np.ndarray:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
        if i < 0:
            raise ValueError(f"the model holds no custom numeric {name!r}: not written by brachiate export")
        adr, size = model.numeric_adr[i], model.numeric_size[i]
        return np.array(model.numeric_data[adr : adr + size])

    table = numeric(SCHEDULE).reshape(-1, len(SCHEDULE_COLUMNS))
    duration = float(numeric("brachiate_swing_time_max")[0]) if duration is None else duration
    dt = model.opt.timestep
    steps = round(duration / dt)
    at_step = {round(row[0] / dt): row for row in table}  # the rows' times are whole steps (dt divides knot_dt)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "start"))
    mujoco.mj_forward(model, data)
    hand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "free_hand")
    t, qpos, qvel, height = [0.0], [data.qpos.copy()], [data.qvel.copy()], [float(data.site_xpos[hand][2])]
    for n in range(steps):
        if n in at_step:
            row = at_step[n]
            data.act[:] = row[1:3]
            data.ctrl[:] = row[3:5]
        mujoco.mj_step(model, data)
        t.append((n + 1) * dt)
        qpos.append(data.qpos.copy())
        qvel.append(data.qvel.copy())
        height.append(float(data.site_xpos[hand][2]))
    q, v = np.array(qpos), np.array(qvel)
    return Replay(t=np.array(t), qpos=q, angles=np.cumsum(q, axis=1), rates=np.cumsum(v, axis=1),
                  free_hand_height=np.array(height))
