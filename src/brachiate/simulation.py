"""One brachiator from genome to result, and whole populations (docs/model.md: a swing and the grab, stops, measures).

`simulate` runs one genome and returns a frozen `Result` with the measures of
docs/model.md (Measures), the stop reason, every grab and, with ``record=True``, a trajectory
sampled for drawing. `evaluate` runs an (N, 25) population in parallel and
returns the same measures as arrays, under the names of the
``brachiate simulate --json`` contract.

The physics is in `brachiate.dynamics`; this module only validates input,
lays out the numbers the kernel needs and names what comes back.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers
from dataclasses import dataclass, field

import numba
import numpy as np

from . import dynamics as dyn
from . import lanes
from .body import Body, get_body

GENOME_SIZE = dyn.GENOME_SIZE
STOP_REASONS = dyn.STOP_NAMES


@dataclass(frozen=True)
class Measure:
    """One measure of a brachiator (docs/model.md, Measures), declared once in `MEASURES`.

    ``name`` is its name everywhere: a key of `evaluate`'s result, a field of `Result`, an attribute of
    a pymoo individual, a column of individuals.parquet; ``unit`` is "" for a count or a name. ``row`` is
    the field of the kernels' result row it is read from (`dynamics.RESULT_ROW`), or None for one computed
    from those (`_derived`).
    ``dtype`` is its NumPy type (``"str"``: strings); ``contract``: one of ``simulate --json``'s keys
    (`Result.measures`) and of the CLI's table (as ``label``); ``stored``: kept by a run, on every
    individual and as a column of individuals.parquet (`evolution.problem.MEASURES`,
    `evolution.tables.INDIVIDUAL_SCHEMA`).
    """

    name: str
    unit: str
    doc: str
    dtype: str = "float64"
    row: str | None = None
    label: str = ""
    contract: bool = True
    stored: bool = True


#: Every measure, in the order of the contract, of the tables and of the CLI's table. A new measure is one
#: entry here (with its row field in `dynamics.RESULT_ROW`, or its formula in `_derived`) and a field of
#: `Result`; tests/test_layout.py checks that every place agrees.
MEASURES: tuple[Measure, ...] = (
    Measure("distance", "m", "the last handhold's x minus the first's", row="distance", label="distance"),
    Measure("energy", "J", "motor energy to the last forward grab", row="energy", label="energy (to last grab)"),
    Measure("energy_total", "J", "motor energy over the whole run", row="energy_total", label="energy (whole run)"),
    Measure("efficiency", "m/J", "distance / energy", label="efficiency"),
    Measure("periodicity", "1/|Δs|", "the paper's periodicity of the grab states", row="periodicity",
            label="periodicity"),
    Measure("cost_of_transport", "1", "energy / (total mass × g × distance)", label="cost of transport"),
    Measure("swings", "", "forward grabs made", "int32", row="swings", label="swings"),
    Measure("stop_reason", "", "why the run stopped (STOP_REASONS)", "str", label="stop reason"),
    Measure("sim_time", "s", "simulated time at the stop", row="sim_time", label="simulated time"),
    Measure("stop_code", "", "the stop reason's index in STOP_REASONS", "int64", row="stop", contract=False,
            stored=False),
    Measure("steps", "", "RK4 steps taken, root-finding steps included", "int64", row="steps", contract=False,
            stored=False),
)

#: The default integration step [s]. Chosen by the convergence study in
#: ``studies/convergence`` (docs/convergence.md): at this step the
#: distance of 60-swing brachiators agrees with a 16x finer step to 1e-8
#: relative and the energy to 1e-6 (worst seen: 3.6e-9 and 2.7e-9).
DEFAULT_DT = 2e-3


class GenomeError(ValueError):
    """A genome that is not 25 finite numbers."""


class SettingsError(ValueError):
    """A simulation setting out of its range."""


#: The allowed ranges of the settings (docs/evolution.md, "Settings and presets"). Outside them a run can
#: only hang, overflow its step counters or allocate without end: dt 1e-6 s keeps a swing under 6e7
#: steps (far below 2^31), and 10^4 swings of 2 s are a run of 5.6 hours simulated.
DT_RANGE = (1e-6, 0.05)  # [s]; the default 0.002 s is converged to 1e-8 (docs/convergence.md)
TIME_MAX = 60.0  # [s], the longest swing_time_max and knot_dt
MAX_SWINGS_MAX = 10_000


@dataclass(frozen=True)
class Settings:
    """How a run is simulated and when it stops (docs/model.md, Motors and Stops)."""

    dt: float = field(default=DEFAULT_DT,
                      metadata={"unit": "s", "doc": "RK4 step; must divide knot_dt and swing_time_max"})
    swing_time_max: float = field(default=2.0, metadata={"unit": "s", "doc": "a longer swing stops the run (timeout)"})
    max_swings: int = field(default=60, metadata={"unit": "1", "doc": "swings after which the run is complete"})
    knot_dt: float = field(default=0.15, metadata={"unit": "s", "doc": "spacing of the 11 torque knots"})
    backward_tol: float = field(
        default=1e-9, metadata={"unit": "m", "doc": "a grab must land more than this ahead of the handhold"}
    )
    inversion_stop: bool = field(default=True, metadata={
        "unit": "", "doc": "a torso turned over (cos θ < 0) stops the run (inverted); false: it may turn over"})

    def __post_init__(self) -> None:
        for name in ("dt", "swing_time_max", "knot_dt", "backward_tol"):
            v = getattr(self, name)  # NumPy's numbers too (np.float32(0.002)), booleans not
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise SettingsError(f"{name} must be a finite number, got {v!r}")
            # a float32 is taken as the decimal it prints as: np.float32(0.002) is 0.002, not 0.00200000009
            object.__setattr__(self, name, float(str(v)) if isinstance(v, np.floating) and v.itemsize < 8 else float(v))
        if isinstance(self.inversion_stop, np.bool_):
            object.__setattr__(self, "inversion_stop", bool(self.inversion_stop))
        if not isinstance(self.inversion_stop, bool):
            raise SettingsError(f"inversion_stop must be true or false, got {self.inversion_stop!r}")
        if isinstance(self.max_swings, numbers.Integral) and not isinstance(self.max_swings, (bool, np.bool_)):
            object.__setattr__(self, "max_swings", int(self.max_swings))  # np.int64(60) too
        if self.dt <= 0 or self.knot_dt <= 0 or self.swing_time_max <= 0 or self.backward_tol < 0:
            raise SettingsError("dt, knot_dt and swing_time_max must be positive, backward_tol not negative")
        lo, hi = DT_RANGE
        if not lo <= self.dt <= hi:
            raise SettingsError(f"dt must lie within [{lo:g}, {hi:g}] s, got {self.dt:g}")
        for name in ("swing_time_max", "knot_dt"):
            if getattr(self, name) > TIME_MAX:
                raise SettingsError(f"{name} must lie within (0, {TIME_MAX:g}] s, got {getattr(self, name):g}")
        if isinstance(self.max_swings, bool) or not isinstance(self.max_swings, int) or self.max_swings < 1:
            raise SettingsError(f"max_swings must be a positive integer, got {self.max_swings!r}")
        if self.max_swings > MAX_SWINGS_MAX:
            raise SettingsError(f"max_swings must lie within [1, {MAX_SWINGS_MAX}], got {self.max_swings}")
        for name in ("knot_dt", "swing_time_max"):
            ratio = getattr(self, name) / self.dt
            if abs(ratio - round(ratio)) > 1e-9 * ratio:
                raise SettingsError(
                    f"dt = {self.dt} s must divide {name} = {getattr(self, name)} s, so that no step straddles "
                    "a torque kink or the swing limit (docs/model.md, Motors)"
                )

    @property
    def steps_per_knot(self) -> int:
        return round(self.knot_dt / self.dt)

    @property
    def steps_max(self) -> int:
        return round(self.swing_time_max / self.dt)

    def vector(self, record_every: int = 0) -> np.ndarray:
        s = np.zeros(dyn.S_SIZE)
        s[dyn.S.DT] = self.dt
        s[dyn.S.STEPS_PER_KNOT] = self.steps_per_knot
        s[dyn.S.STEPS_MAX] = self.steps_max
        s[dyn.S.MAX_SWINGS] = self.max_swings
        s[dyn.S.RECORD_EVERY] = record_every
        s[dyn.S.BACKWARD_TOL] = self.backward_tol
        s[dyn.S.INVERSION_STOP] = 1.0 if self.inversion_stop else 0.0
        return s

    def to_dict(self) -> dict:
        """The settings by name; inversion_stop only where it is off, so that what a run writes at the default
        (config.toml, best.json, a front's metadata) stays as it was before the setting."""
        out = dataclasses.asdict(self)
        if self.inversion_stop:
            del out["inversion_stop"]
        return out


@dataclass(frozen=True)
class Grab:
    """One forward grab: the state (α, θ, ω⁺) that starts the next swing."""

    t: float  # [s] since the run's start
    x: float  # [m] the new handhold
    alpha: float  # [rad] half-angle between the arms
    theta: float  # [rad] torso angle, wrapped to (−π, π]
    omega: float  # [rad/s] torso rate after the impact


@dataclass(frozen=True)
class Trajectory:
    """States sampled for drawing; angles and rates as in docs/model.md (Coordinates), ``hold`` the support hand's x.

    ``swing`` is the number of grabs before the sample: the support arm is
    the arm that started as the front arm when it is even.
    """

    t: np.ndarray
    hold: np.ndarray
    phi_s: np.ndarray
    theta: np.ndarray
    phi_f: np.ndarray
    omega_s: np.ndarray
    omega_t: np.ndarray
    omega_f: np.ndarray
    energy: np.ndarray
    swing: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Result:
    """What one brachiator did (docs/model.md, Measures). Units: m, J, m/J, s."""

    distance: float
    energy: float
    energy_total: float
    efficiency: float
    periodicity: float
    cost_of_transport: float
    swings: int
    stop_reason: str
    sim_time: float
    grabs: tuple[Grab, ...]
    swing_durations: tuple[float, ...]
    steps: int
    genome: tuple[float, ...]
    body: Body
    settings: Settings
    trajectory: Trajectory | None = None

    def measures(self) -> dict:
        """The measures of the ``simulate --json`` contract (`MEASURES`), as Python numbers, and the grabs."""
        return {**{m.name: getattr(self, m.name) for m in MEASURES if m.contract},
                "grabs": [dataclasses.asdict(g) for g in self.grabs]}


#: The measures that are fields of `Result` (all but ``stop_code``, which its ``stop_reason`` names).
RESULT_MEASURES = tuple(m.name for m in MEASURES if m.name in {f.name for f in dataclasses.fields(Result)})


def efficiency_of(distance, energy):
    """η = D / E; +inf where D > 0 and E = 0; 0 where D = 0 (docs/model.md, Measures). Works on arrays."""
    d = np.asarray(distance, dtype=float)
    e = np.asarray(energy, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        eta = np.where(d > 0, np.where(e > 0, d / np.where(e > 0, e, 1.0), np.inf), 0.0)
    return eta if eta.ndim else float(eta)


def cost_of_transport_of(distance, energy, total_mass, gravity):
    """E / (M g D); +inf where D = 0 (docs/model.md, Measures). Works on arrays."""
    d = np.asarray(distance, dtype=float)
    e = np.asarray(energy, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        cot = np.where(d > 0, e / (total_mass * gravity * np.where(d > 0, d, 1.0)), np.inf)
    return cot if cot.ndim else float(cot)


def _real_array(values, what: str) -> np.ndarray:
    """`values` as a float64 array if they are all real numbers (no strings, booleans or complex numbers,
    which a float conversion would accept or drop silently), writable and contiguous (a read-only array
    would cost numba a compile of its own)."""
    if not isinstance(values, np.ndarray) and not _all_real(values):  # a list: [True, 0.5, …] would become 1.0
        if isinstance(values, (list, tuple)):
            i = next(i for i, v in enumerate(values) if not _all_real(v))
            raise GenomeError(f"{what}[{i}] is not a number ({_clip(repr(values[i]))}): {what} holds real numbers "
                              "only (no strings, booleans or complex numbers)")
        raise GenomeError(f"{what} must hold real numbers only (no strings, booleans or complex numbers)")
    if isinstance(values, (list, tuple)):
        for i, v in enumerate(values):
            if isinstance(v, int) and not isinstance(v, float):
                try:
                    float(v)
                except OverflowError:  # an integer beyond the largest float, 1.8e308
                    raise GenomeError(f"{what}[{i}] is too large for a float ({_clip(str(v))})") from None
    raw = np.asarray(values)
    if raw.dtype.kind == "O":
        flat = raw.ravel()
        if not all(isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) for v in flat):
            raise GenomeError(f"{what} must hold real numbers only (no strings, booleans or complex numbers)")
    elif raw.dtype.kind not in "iuf":
        kind = {"U": "strings", "S": "strings", "b": "booleans", "c": "complex numbers"}.get(raw.dtype.kind,
                                                                                           str(raw.dtype))
        raise GenomeError(f"{what} must hold real numbers, got {kind}")
    try:
        out = np.array(raw, dtype=np.float64, order="C", copy=None)
    except (TypeError, ValueError, OverflowError):
        raise GenomeError(f"{what} must hold real numbers that fit a float") from None
    return out if out.flags.writeable else out.copy()


def _clip(text: str, n: int = 40) -> str:
    """`text`, cut to `n` characters with an ellipsis: a message stays one short line."""
    return text if len(text) <= n else text[: n - 1] + "…"


def _all_real(values) -> bool:
    if isinstance(values, (list, tuple)):
        return all(_all_real(v) for v in values)
    if isinstance(values, np.ndarray):
        return values.dtype.kind in "iuf"
    return isinstance(values, numbers.Real) and not isinstance(values, (bool, np.bool_))


def _finite(values, what: str, ndim: int, kind: str, shape: str) -> np.ndarray:
    """`values` as a contiguous float64 array of `ndim` dimensions whose last is GENOME_SIZE, all finite, or
    GenomeError naming `what` and the `kind` of thing it must be, the `shape` it must have, or its first
    entry that is not finite."""
    try:
        a = _real_array(values, what)
    except (TypeError, ValueError) as e:
        if isinstance(e, GenomeError):
            raise
        raise GenomeError(f"{what} must be {kind}") from None
    if a.ndim != ndim or a.shape[-1] != GENOME_SIZE:
        raise GenomeError(f"{what} must have {shape} {a.shape}")
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        where = ", ".join(str(i) for i in bad[0])
        raise GenomeError(f"{what}[{where}] is not finite ({a[tuple(bad[0])]})")
    return np.ascontiguousarray(a)


def as_genome(genome) -> np.ndarray:
    """A genome as a float64 array of 25 finite numbers, or GenomeError saying what is wrong."""
    return _finite(genome, "genome", 1, f"a list of {GENOME_SIZE} numbers",
                   f"{GENOME_SIZE} numbers (α0, θ0, ω0, A0…A10, B0…B10), got shape")


DEVICES = ("cpu", "cuda")


def check_device(device: str, *, needs_gpu: bool = True) -> None:
    """SettingsError unless `device` is one of DEVICES and, for "cuda" (when `needs_gpu`), a GPU is there."""
    if device not in DEVICES:
        raise SettingsError(f"device must be one of {', '.join(DEVICES)}, got {device!r}")
    if device == "cuda" and needs_gpu:
        from . import gpu

        if not gpu.available():
            raise SettingsError("device cuda: no CUDA GPU found (numba-cuda sees none)")


def as_population(population) -> np.ndarray:
    """A population as an (N, 25) float64 array of finite numbers, or GenomeError saying what is wrong."""
    return _finite(population, "population", 2, f"an (N, {GENOME_SIZE}) array of numbers",
                   f"shape (N, {GENOME_SIZE}), got")


def _settings(settings: Settings | None, dt: float | None) -> Settings:
    settings = settings or Settings()
    if dt is not None:
        settings = dataclasses.replace(settings, dt=dt)
    return settings


def simulate(
    genome,
    *,
    body: str | Body = "paper",
    dt: float | None = None,
    settings: Settings | None = None,
    record: bool = False,
    record_every: int = 20,
) -> Result:
    """Simulate one brachiator from its genome until it stops.

    Parameters
    ----------
    genome: 25 finite numbers (α0, θ0, ω0, A0…A10, B0…B10), docs/model.md, Genome.
    body: a preset name (``"paper"``, ``"gibbon"``) or a `Body`.
    dt: the RK4 step [s], overriding ``settings.dt``.
    record: also return a `Trajectory`, sampled every ``record_every`` steps
        and at every grab and stop.
    """
    g = as_genome(genome)
    body = get_body(body)
    settings = _settings(settings, dt)
    if record and (not isinstance(record_every, int) or record_every < 1):
        raise SettingsError(f"record_every must be a positive integer, got {record_every!r}")
    k = dyn.model_constants(body)
    s = settings.vector(record_every if record else 0)
    result = np.zeros(dyn.R_SIZE)
    grabs = np.zeros((settings.max_swings, dyn.G_SIZE))
    if record:
        per_swing = settings.steps_max // record_every + 3
        traj = np.zeros((settings.max_swings * per_swing + 2, dyn.T_SIZE))
    else:
        traj = np.zeros((0, dyn.T_SIZE))
    lanes.run_brachiator(g, k, s, result, grabs, traj, np.zeros(lanes.WORK_SIZE))
    return _result(g, body, settings, result, grabs, traj if record else None)


def _result(g, body, settings, r, grabs, traj) -> Result:
    swings = int(r[dyn.R.SWINGS])
    grab_list = tuple(Grab(*map(float, row)) for row in grabs[:swings])
    times = [0.0] + [gr.t for gr in grab_list]
    trajectory = None
    if traj is not None:
        rows = traj[: int(r[dyn.R.TRAJ_ROWS])]
        trajectory = Trajectory(
            t=rows[:, dyn.T.T].copy(),
            hold=rows[:, dyn.T.HOLD].copy(),
            phi_s=rows[:, dyn.T.PHI_S].copy(),
            theta=rows[:, dyn.T.THETA].copy(),
            phi_f=rows[:, dyn.T.PHI_F].copy(),
            omega_s=rows[:, dyn.T.W_S].copy(),
            omega_t=rows[:, dyn.T.W_T].copy(),
            omega_f=rows[:, dyn.T.W_F].copy(),
            energy=rows[:, dyn.T.ENERGY].copy(),
            swing=rows[:, dyn.T.SWING].astype(np.int64),
        )
    row = _measures(r[None, :], body)
    return Result(
        **{name: row[name][0].item() if isinstance(row[name][0], np.generic) else row[name][0]
           for name in RESULT_MEASURES},
        grabs=grab_list,
        swing_durations=tuple(b - a for a, b in itertools.pairwise(times)),
        genome=tuple(map(float, g)),
        body=body,
        settings=settings,
        trajectory=trajectory,
    )


def evaluate(
    population,
    *,
    body: str | Body = "paper",
    dt: float | None = None,
    settings: Settings | None = None,
    device: str = "cpu",
) -> dict[str, np.ndarray]:
    """Simulate every row of an (N, 25) population, in parallel over the CPU's threads (or on a GPU).

    Returns arrays of length N by the names of the ``simulate --json``
    contract: ``distance``, ``energy``, ``energy_total``, ``efficiency``,
    ``periodicity``, ``cost_of_transport``, ``swings``, ``stop_reason``
    (strings), ``sim_time``; and ``stop_code`` (index into STOP_REASONS) and
    ``steps`` (RK4 steps taken). The results do not depend on the number of
    threads or their schedule. ``device="cuda"`` runs one GPU thread per
    brachiator (brachiate.gpu): the same results to ~1e-9 relative.
    """
    p = as_population(population)
    body = get_body(body)
    settings = _settings(settings, dt)
    k = dyn.model_constants(body)
    s = settings.vector(0)
    check_device(device, needs_gpu=p.shape[0] > 0)
    r = np.zeros((p.shape[0], dyn.R_SIZE))
    if p.shape[0] and device == "cuda":
        from . import gpu

        r = gpu.run_population(p, k, s)
    elif p.shape[0]:
        lanes.run_population(p, k, s, r, numba.get_num_threads())
    return _measures(r, body)


def _derived(name: str, m: dict[str, np.ndarray], body: Body) -> np.ndarray:
    """A measure computed from those read from the result row (a `Measure` without a ``row``)."""
    if name == "efficiency":
        return efficiency_of(m["distance"], m["energy"])
    if name == "cost_of_transport":
        return cost_of_transport_of(m["distance"], m["energy"], body.total_mass, body.gravity)
    if name == "stop_reason":
        return np.array(STOP_REASONS, dtype=object)[m["stop_code"]]
    raise KeyError(f"measure {name!r} has neither a row field nor a formula in _derived")


def _measures(r: np.ndarray, body: Body, measures: tuple[Measure, ...] = MEASURES) -> dict[str, np.ndarray]:
    """The `measures` of the kernels' result rows `r`, by name, in their declared order."""
    read = {m.name: r[:, dyn.R[m.row.upper()]].astype(m.dtype if m.dtype != "int32" else "int64")
            for m in measures if m.row is not None}  # integers as int64 in memory; int32 is their column's
    return {m.name: read[m.name] if m.row is not None else _derived(m.name, read, body) for m in measures}
