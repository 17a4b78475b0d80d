"""Periodic gaits exactly: the swing return map, its fixed points, their Floquet multipliers and basins.

A swing starts in double support from s = (α, θ, ω) (docs/model.md, A swing and the grab) and, if it
ends with a grab, ends in the same kind of state s' at the next handhold:
with the torque genome fixed, a swing is a map P: s → s', and an exactly
periodic gait is a fixed point s* = P(s*). Its stability is that of the map:
the eigenvalues of the Jacobian DP(s*) (the gait's Floquet multipliers);
stable when all have modulus below 1.

- `swing`: one application of P, with the swing's distance and energy, and
  a flag when the swing fails (any stop but a grab).
- `fixed_point`: Newton's method on P(s) − s with a central-difference
  Jacobian and a backtracking line search; residual, iterations and status
  reported as they are.
- `basin`: starting states sampled around s*, counted as converging when
  their 60th grab state lies within a tolerance of s*.
- `continuation`: a fixed point followed while a body parameter changes.
- `passive_search`: fixed points of the zero-torque map from a grid of starts.
- `swing_map` and `project_starts`: the map and Newton batched over a population, in the CPU lanes: each
  genome's start moved onto its torques' fixed point (when one lies inside the bounds), and the RK4 steps
  that cost, for the optimisers that search the torques alone (docs/optimisers.md, "The start from the orbit");
  `run_grab_states`: every genome's run as its grab states, by the map iterated, batched.

The map is evaluated by `brachiate.simulate` with one swing, so every grab is
located inside the RK4 step and P is smooth to near rounding (docs/periodic.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numba
import numpy as np
from numba import njit

from . import dynamics as dyn
from . import lanes
from .body import Body, get_body
from .genome import GenomeBounds, split
from .genome import torques as torques_of
from .periodicity import lagged_periodicity
from .simulation import Settings, as_genome, as_population, simulate


@dataclass(frozen=True)
class Swing:
    """One application of the return map."""

    ok: bool
    state: np.ndarray  # s' = (α, θ, ω⁺) at the grab; NaN if the swing failed
    distance: float  # [m] from the support hand to the new handhold
    energy: float  # [J] motor energy of the swing
    duration: float  # [s]
    stop_reason: str


def swing(s, torques, *, body: str | Body = "paper", settings: Settings | None = None) -> Swing:
    """P(s): one swing from state `s` = (α, θ, ω) under `torques` (22 values: A0…A10, B0…B10)."""
    settings = dataclasses.replace(settings or Settings(), max_swings=1)
    genome = np.concatenate([np.asarray(s, dtype=float), np.asarray(torques, dtype=float)])
    r = simulate(as_genome(genome), body=body, settings=settings)
    if r.swings != 1:
        return Swing(False, np.full(3, np.nan), float("nan"), r.energy_total, r.sim_time, r.stop_reason)
    g = r.grabs[0]
    return Swing(True, np.array([g.alpha, g.theta, g.omega]), g.x, r.energy, g.t, "grab")


class SwingFailed(Exception):
    pass


def _map(s, torques, body, settings) -> np.ndarray:
    out = swing(s, torques, body=body, settings=settings)
    if not out.ok:
        raise SwingFailed(out.stop_reason)
    return out.state


def jacobian(s, torques, *, body="paper", settings=None, step: float = 1e-6) -> np.ndarray:
    """DP(s) by central differences (step relative to each coordinate's scale, at least `step`)."""
    s = np.asarray(s, dtype=float)
    J = np.empty((3, 3))
    for j in range(3):
        h = step * max(1.0, abs(s[j]))
        e = np.zeros(3)
        e[j] = h
        J[:, j] = (_map(s + e, torques, body, settings) - _map(s - e, torques, body, settings)) / (2 * h)
    return J


@dataclass(frozen=True)
class FixedPoint:
    """What Newton's method found, reported as it is."""

    converged: bool
    state: np.ndarray
    residual: float  # ‖P(s) − s‖₂ at `state`
    iterations: int
    status: str  # "converged", "swing failed", "no progress", "max iterations"
    jacobian: np.ndarray = field(repr=False)
    multipliers: np.ndarray  # eigenvalues of DP(s*), by decreasing modulus
    distance_per_swing: float
    energy_per_swing: float
    swing_duration: float

    @property
    def stable(self) -> bool:
        return bool(self.converged and np.all(np.abs(self.multipliers) < 1.0))

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.multipliers))) if self.multipliers.size else float("nan")

    @property
    def efficiency(self) -> float:
        """Distance over energy of one swing of the periodic gait [m/J] (+inf at zero energy)."""
        if self.energy_per_swing > 0:
            return self.distance_per_swing / self.energy_per_swing
        return math.inf if self.distance_per_swing > 0 else 0.0

    def to_dict(self) -> dict:
        return {
            "converged": self.converged,
            "status": self.status,
            "fixed_point": [float(x) for x in self.state],
            "residual": self.residual,
            "iterations": self.iterations,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
            "spectral_radius": self.spectral_radius,
            "rotation_deg": rotation_per_swing(self.multipliers),
            "stable": self.stable,
            "distance_per_swing": self.distance_per_swing,
            "energy_per_swing": self.energy_per_swing,
            "efficiency": self.efficiency,
            "swing_duration": self.swing_duration,
        }


def rotation_per_swing(multipliers) -> float:
    """How far a perturbation turns about s* each swing [degrees]: the argument of the complex multiplier
    of largest modulus (0 when the leading multipliers are real: it decays or grows without turning)."""
    m = np.asarray(multipliers, dtype=complex)
    complex_ = m[np.abs(m.imag) > 1e-12]
    if complex_.size == 0:
        return 0.0
    return float(abs(np.degrees(np.angle(complex_[np.argmax(np.abs(complex_))]))))


def best_period(states, *, kmax: int = 6) -> tuple[int, float]:
    """The period k ≤ kmax at which the run is most periodic, and its `lagged_periodicity` (the smallest
    such k on ties): the periodicity of a period-3 gait is its k = 3 value, not the paper's k = 1."""
    best = (1, lagged_periodicity(states, 1))
    for k in range(2, kmax + 1):
        p = lagged_periodicity(states, k)
        if p > best[1] or (math.isnan(best[1]) and not math.isnan(p)):  # nan compares False: skipped
            best = (k, p)
    return best


def periodic_orbit(torques, start, k: int, *, body: str | Body = "paper", settings: Settings | None = None,
                   tol: float = 1e-10, max_iter: int = 30) -> FixedPoint:
    """A periodic orbit of period k: a fixed point of P^k (k swings) by Newton from `start`. Its
    multipliers are those of D(P^k), its distance, energy and duration those of the k swings together."""
    body = get_body(body)
    torques = np.asarray(torques, dtype=float)

    def Pk(x):
        for _ in range(k):
            x = _map(x, torques, body, settings)
        return x

    def J(x, h=1e-6):
        out = np.empty((3, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = h * max(1.0, abs(x[j]))
            out[:, j] = (Pk(x + e) - Pk(x - e)) / (2 * e[j])
        return out

    x, norm, it, status = newton(lambda y: Pk(y) - y, lambda y: J(y) - np.eye(3), start, tol=tol, max_iter=max_iter)
    if status != "converged":
        nan3 = np.full(3, np.nan)
        return FixedPoint(False, x, norm, it, status, np.full((3, 3), np.nan), nan3.astype(complex), math.nan,
                          math.nan, math.nan)
    Jm = J(x)
    mult = np.linalg.eigvals(Jm)
    mult = mult[np.argsort(-np.abs(mult), kind="stable")]
    dist = energy = duration = 0.0
    y = x
    for _ in range(k):
        sw = swing(y, torques, body=body, settings=settings)
        dist, energy, duration, y = dist + sw.distance, energy + sw.energy, duration + sw.duration, sw.state
    return FixedPoint(True, x, norm, it, status, Jm, mult, dist, energy, duration)


def newton(F, J, x0, *, tol: float = 1e-11, max_iter: int = 40):
    """Newton's method with backtracking for F(x) = 0; F and J may raise SwingFailed.

    Returns (x, ‖F(x)‖, iterations, status). Generic: the tests run it on
    maps with analytically known fixed points.
    """
    x = np.asarray(x0, dtype=float)
    try:
        f = F(x)
    except SwingFailed:
        return x, float("inf"), 0, "swing failed"
    norm = float(np.linalg.norm(f))
    for it in range(1, max_iter + 1):
        if norm <= tol:
            return x, norm, it - 1, "converged"
        try:
            step = np.linalg.solve(J(x), -f)
        except (SwingFailed, np.linalg.LinAlgError):
            return x, norm, it, "swing failed"
        lam = 1.0
        for _ in range(30):
            try:
                x_new = x + lam * step
                f_new = F(x_new)
                n_new = float(np.linalg.norm(f_new))
                if n_new < norm or n_new <= tol:
                    break
            except SwingFailed:
                pass
            lam *= 0.5
        else:
            return x, norm, it, "no progress"
        x, f, norm = x_new, f_new, n_new
    return x, norm, max_iter, "converged" if norm <= tol else "max iterations"


def fixed_point(
    torques,
    start,
    *,
    body: str | Body = "paper",
    settings: Settings | None = None,
    tol: float = 1e-11,
    max_iter: int = 40,
) -> FixedPoint:
    """The fixed point of the return map nearest `start` that Newton's method reaches."""
    body = get_body(body)
    torques = np.asarray(torques, dtype=float)

    def F(s):
        return _map(s, torques, body, settings) - s

    def J(s):
        return jacobian(s, torques, body=body, settings=settings) - np.eye(3)

    x, norm, it, status = newton(F, J, start, tol=tol, max_iter=max_iter)
    converged = status == "converged"
    nan3 = np.full(3, np.nan)
    if converged:
        Jm = jacobian(x, torques, body=body, settings=settings)
        mult = np.linalg.eigvals(Jm)
        mult = mult[np.argsort(-np.abs(mult), kind="stable")]
        sw = swing(x, torques, body=body, settings=settings)
        return FixedPoint(True, x, norm, it, status, Jm, mult, sw.distance, sw.energy, sw.duration)
    return FixedPoint(False, x, norm, it, status, np.full((3, 3), np.nan), nan3.astype(complex), math.nan,
                      math.nan, math.nan)


@dataclass(frozen=True)
class GaitSearch:
    """The fixed points Newton found for one genome's torques, with the run they were started from."""

    start: np.ndarray  # the genome's own (α0, θ0, ω0)
    found: list  # (FixedPoint, swing index of the start that found it), distinct and converged
    states: np.ndarray  # the genome's run: grab states, one row a swing
    failures: list  # the FixedPoints of the starts where Newton failed

    def nearest(self):
        """(the fixed point nearest the genome's start, the Newton start used, its swing index: 0 = the genome's).

        Without any converged fixed point: the failed attempt with the smallest residual.
        """
        if self.found:
            fp, k = min(self.found, key=lambda fk: np.linalg.norm(fk[0].state - self.start))
            return fp, (self.start if k == 0 else self.states[k - 1]), k
        return min(self.failures, key=lambda f: f.residual), self.start, 0

    def to_dict(self, genome, *, body: Body, settings: Settings | None = None, basin_samples: int = 0,
                continue_to: float | None = None, steps: int = 40) -> dict:
        """What `brachiate periodic --json` prints: the nearest fixed point, the others, whether the run
        settles on it, and (if asked and it converged) its basin and its continuation in arm length."""
        fp, start, start_swing = self.nearest()
        doc = fp.to_dict()
        doc["others"] = [{**f.to_dict(), "start_distance": float(np.linalg.norm(self.start - f.state))}
                         for f, _ in self.found if f is not fp]
        doc["run_settles_on_it"] = self.settled() is fp
        doc["start_distance"] = float(np.linalg.norm(self.start - fp.state)) if fp.converged else None
        doc["newton_start"] = [float(x) for x in start]
        doc["newton_start_swing"] = start_swing
        torques = torques_of(np.asarray(genome, float))
        if fp.converged and basin_samples:
            doc["basin"] = basin(fp, torques, body=body, settings=settings, samples=basin_samples)
        if fp.converged and continue_to is not None:
            doc["continuation"] = continuation(torques, fp.state, body=body, settings=settings, to=continue_to,
                                               steps=steps)
        return doc

    def settled(self, near: float = 1e-2):
        """The fixed point the genome's run settles on (nearest its last grab state, within `near`), or None."""
        if not self.found or len(self.states) == 0:
            return None
        fp, _ = min(self.found, key=lambda fk: np.linalg.norm(fk[0].state - self.states[-1]))
        return fp if np.linalg.norm(fp.state - self.states[-1]) < near else None


def fixed_points_of(genome, *, body="paper", settings: Settings | None = None, tol: float = 1e-11) -> GaitSearch:
    """Fixed points for a genome's torques, by Newton from its start and from its run's grab states.

    Starts: the genome's own (α0, θ0, ω0), then the grab states after swings
    1, 2, 4, 8, 16, 32 and the last.
    """
    g = as_genome(genome)
    torques = torques_of(g)
    run = simulate(g, body=body, settings=settings)
    states = np.array([[gr.alpha, gr.theta, gr.omega] for gr in run.grabs]).reshape(-1, 3)
    starts = [(0, split(g).start)]
    for k in sorted({1, 2, 4, 8, 16, 32, len(states)}):
        if 1 <= k <= len(states):
            starts.append((k, states[k - 1]))
    found: list[tuple[FixedPoint, int]] = []
    failures: list[FixedPoint] = []
    for k, s in starts:
        if any(np.linalg.norm(s - f.state) < 1e-9 for f, _ in found):
            continue
        fp = fixed_point(torques, s, body=body, settings=settings, tol=tol)
        if not fp.converged:
            failures.append(fp)
        elif all(np.linalg.norm(fp.state - f.state) > 1e-7 for f, _ in found):
            found.append((fp, k))
    return GaitSearch(start=split(g).start.copy(), found=found, states=states, failures=failures)


def nearest_fixed_point(genome, *, body="paper", settings: Settings | None = None, tol: float = 1e-11):
    """`fixed_points_of(genome).nearest()`: (FixedPoint, Newton start, its swing index)."""
    return fixed_points_of(genome, body=body, settings=settings, tol=tol).nearest()


def gait_fixed_point(genome, *, body="paper", settings: Settings | None = None, near: float = 1e-2):
    """`fixed_points_of(genome).settled(near)`: the fixed point the genome's run settles on, or None."""
    return fixed_points_of(genome, body=body, settings=settings).settled(near)


def grab_states(s, torques, *, body="paper", settings: Settings | None = None, swings: int = 60) -> np.ndarray:
    """The grab states of up to `swings` swings from `s` (fewer rows if the run stops)."""
    settings = dataclasses.replace(settings or Settings(), max_swings=swings)
    r = simulate(np.concatenate([np.asarray(s, float), np.asarray(torques, float)]), body=body, settings=settings)
    return np.array([[g.alpha, g.theta, g.omega] for g in r.grabs]).reshape(-1, 3)


def basin(
    fp: FixedPoint,
    torques,
    *,
    body="paper",
    settings: Settings | None = None,
    samples: int = 100,
    radius=(0.05, 0.05, 0.2),
    swings: int = 60,
    tol: float = 1e-3,
    seed: int = 0,
) -> dict:
    """The fraction of starts sampled uniformly in s* ± radius whose 60th grab state is within `tol` of s*.

    A start counts as converging when its run completes the 60 swings and
    ends within `tol` (‖Δs‖) of s*: from the box's edge a gait whose largest
    multiplier is 0.9 comes to ~2e-4 in 60 swings.
    """
    rng = np.random.default_rng(seed)
    r = np.asarray(radius, dtype=float)
    starts = fp.state + rng.uniform(-1.0, 1.0, size=(samples, 3)) * r
    converged = 0
    for s in starts:
        states = grab_states(s, torques, body=body, settings=settings, swings=swings)
        if len(states) == swings and np.linalg.norm(states[-1] - fp.state) < tol:
            converged += 1
    return {"samples": samples, "converged": converged, "fraction": converged / samples,
            "radius": [float(x) for x in r], "swings": swings, "tol": tol, "seed": seed}


def continuation(
    torques,
    start,
    *,
    body: str | Body = "paper",
    settings: Settings | None = None,
    parameter: str = "arm_length",
    to: float = 0.92,
    steps: int = 40,
    halvings: int = 6,
) -> list[dict]:
    """Follow the fixed point from `start` while `parameter` of the body goes to `to`.

    Steps of (to − from)/steps; each starts Newton from the last fixed point,
    and a step whose Newton fails is halved, up to `halvings` times. The list
    ends with the first failed entry where the fixed point is lost even at the
    smallest step; each converged entry says whether it is stable.
    """
    body = get_body(body)
    v0 = float(getattr(body, parameter))
    h0 = (to - v0) / steps
    fp = fixed_point(torques, start, body=body, settings=settings)
    out = [{parameter: v0, **fp.to_dict()}]
    if not fp.converged:
        return out
    v, s, h = v0, fp.state, h0
    while (to - v) * np.sign(h0) > 1e-12:
        h = h if abs(h) <= abs(to - v) else to - v
        b = dataclasses.replace(body, **{parameter: v + h})
        fp = fixed_point(torques, s, body=b, settings=settings)
        if fp.converged:
            v, s = v + h, fp.state
            out.append({parameter: v, **fp.to_dict()})
            h = h0 if abs(h) * 2 > abs(h0) else 2 * h
            continue
        if abs(h) < abs(h0) / 2**halvings:
            out.append({parameter: v + h, **fp.to_dict()})
            break
        h /= 2
    return out


#: The grid of starts that `passive_search` tries by default (α, θ, ω).
PASSIVE_ALPHAS = np.linspace(0.1, 1.5, 8)
PASSIVE_THETAS = np.linspace(-0.5, 0.5, 5)
PASSIVE_OMEGAS = np.linspace(-2.0, 2.0, 9)


def passive_grid(spec: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The starts of `passive_search` along α, θ and ω from ``"AxTxW"`` (counts, each 1 to 100, over the
    default grid's ranges; a count of 1 is the range's middle). A malformed spec raises ValueError."""
    counts = spec.lower().split("x")
    if len(counts) != 3 or not all(c.isdigit() and 1 <= int(c) <= 100 for c in counts):
        raise ValueError(f"must be three whole numbers from 1 to 100 joined by x (starts along α, θ and ω), "
                         f"like 8x5x9; got {spec!r}")
    return tuple(np.linspace(a[0], a[-1], int(c)) if int(c) > 1 else np.array([(a[0] + a[-1]) / 2])
                 for a, c in zip((PASSIVE_ALPHAS, PASSIVE_THETAS, PASSIVE_OMEGAS), counts, strict=True))


def passive_search(
    *,
    body: str | Body = "paper",
    settings: Settings | None = None,
    alphas=PASSIVE_ALPHAS,
    thetas=PASSIVE_THETAS,
    omegas=PASSIVE_OMEGAS,
    tol: float = 1e-10,
) -> dict:
    """Fixed points of the zero-torque return map, by Newton from every start of a grid.

    Returns how many starts there were, how many made a swing at all, how many
    converged, and the distinct fixed points found (to 1e-6).
    """
    from scipy.optimize import least_squares

    torques = np.zeros(22)
    found: list[FixedPoint] = []
    swung = converged = 0
    closest = (math.inf, None)
    starts = [(a, t, w) for a in alphas for t in thetas for w in omegas]

    def residual(s):
        out = swing(s, torques, body=body, settings=settings)
        return out.state - s if out.ok else np.full(3, 10.0)  # a failed swing is far from any fixed point

    for s in starts:
        if not swing(s, torques, body=body, settings=settings).ok:
            continue
        swung += 1
        fp = fixed_point(torques, s, body=body, settings=settings, tol=tol, max_iter=30)
        if not fp.converged:
            # Newton stalled: minimise the residual instead, to see how close a fixed point comes
            ls = least_squares(residual, np.asarray(s, float), bounds=([1e-3, -np.pi / 2, -20], [np.pi / 2 - 1e-3,
                               np.pi / 2, 20]), x_scale=[0.1, 0.1, 1.0], diff_step=1e-7, max_nfev=200)
            r = float(np.linalg.norm(ls.fun))
            if r < closest[0]:
                closest = (r, ls.x)
            if r > 1e-6:
                continue
            fp = fixed_point(torques, ls.x, body=body, settings=settings, tol=tol, max_iter=30)
            if not fp.converged:
                continue
        converged += 1
        if fp.residual < closest[0]:
            closest = (fp.residual, fp.state)
        if all(np.linalg.norm(fp.state - f.state) > 1e-6 for f in found):
            found.append(fp)
    return {"body": get_body(body).to_dict(), "starts": len(starts), "swung": swung, "converged": converged,
            "fixed_points": [f.to_dict() for f in found], "smallest_residual": closest[0],
            "smallest_residual_at": None if closest[1] is None else [float(x) for x in closest[1]]}


def evolved_gaits(run, *, top: int = 10, kmax: int = 6) -> list[dict]:
    """For the `top` longest distinct brachiators of a run's last generation: the gait each is near.

    Each row: the brachiator's distance, swings and the paper's periodicity;
    the fixed point nearest its start, whether or not its run has reached it
    (its residual, multipliers, rotation per swing, stability) and how far
    the run's last grab state is from it; the period k ≤ `kmax` at which the
    run is most periodic, with that periodicity; and, for k > 1, the periodic
    orbit of that period found from the run's last state.
    """
    from .genome import GENE_NAMES

    g = run.generation(-1)
    order = np.argsort(-g["distance"], kind="stable")
    rows, seen = [], set()
    body, settings = run.config.body, run.config.simulation
    for i in order:
        genome = np.array([g[n][i] for n in GENE_NAMES], dtype=float)
        key = genome.tobytes()
        if key in seen or g["distance"][i] <= 0:
            continue
        seen.add(key)
        search = fixed_points_of(genome, body=body, settings=settings)
        fp = search.nearest()[0]
        d = fp.to_dict()
        start = split(genome).start
        states = np.vstack([start, search.states]) if len(search.states) else start[None]
        k, pk = best_period(states, kmax=kmax)
        row = {
            "run": run.name,
            "index": int(g["index"][i]),
            "distance": float(g["distance"][i]),
            "swings": int(g["swings"][i]),
            "periodicity": float(g["periodicity"][i]),
            "converged": d["converged"],
            "fixed_point": d["fixed_point"],
            "residual": d["residual"],
            "multipliers": d["multipliers"],
            "spectral_radius": d["spectral_radius"],
            "rotation_deg": d["rotation_deg"],
            "stable": d["stable"],
            "gait_distance_per_swing": d["distance_per_swing"],
            "gait_efficiency": d["efficiency"],
            "start_distance": float(np.linalg.norm(start - fp.state)) if fp.converged else float("nan"),
            "last_state_distance": (float(np.linalg.norm(states[-1] - fp.state)) if fp.converged and len(states) > 1
                                    else float("nan")),
            "settled": search.settled() is fp if fp.converged else False,
            "best_period": k,
            "periodicity_best_period": pk,
            "orbit_period": None,
            "orbit_state": None,
            "orbit_spectral_radius": float("nan"),
        }
        if k > 1 and len(states) > 1:
            orbit = periodic_orbit(torques_of(genome), states[-1], k, body=body, settings=settings)
            if orbit.converged:
                row.update(orbit_period=k, orbit_state=[float(x) for x in orbit.state],
                           orbit_spectral_radius=orbit.spectral_radius)
        rows.append(row)
        if len(rows) == top:
            break
    return rows


# --- the map and Newton's method batched over a population, in the CPU lanes -----------------------------------


@njit(cache=True, nogil=True, error_model="numpy")
def _swing_lanes(genomes, k, s, results, states, first, every, z, rows, grab, no_traj):
    """`lanes.run_lanes` for one-swing runs (s's max_swings = 1) that also keeps each row's grab: its state
    (α, θ, ω⁺) into `states` (left as it is where the swing fails). `grab` is one (1, G_SIZE) row of work
    space: a lane's grab writes it, and finishes the lane, within the slow step that finds it."""
    c, L, dt, du, spk, steps_max, inv = lanes._loop_constants(k, s)
    stride = np.int64(lanes.LANES)
    n_rows = genomes.shape[0]
    every = np.int64(every)
    nxt = np.int64(first)
    active = np.int64(0)
    while True:
        while active < lanes.LANES and nxt < n_rows:
            i = nxt
            nxt += every
            lanes.init_lane(z, active, stride, genomes[i], k, s, no_traj, results[i])
            if z[lanes.Z.LIVE * lanes.LANES + active] != 0.0:
                rows[active] = i
                active += 1
        if active == 0:
            return
        lanes.vector_step(z, active, c, L, dt, du, spk, steps_max, inv)
        for j in range(active):
            if z[lanes.Z.FLAG * lanes.LANES + j] != 0.0:
                i = rows[j]
                grab[0, 0] = np.nan
                lanes.slow_step(z, j, stride, genomes[i], k, s, grab, no_traj, results[i])
                if grab[0, 0] == grab[0, 0]:
                    states[i, 0] = grab[0, 2]
                    states[i, 1] = grab[0, 3]
                    states[i, 2] = grab[0, 4]
        j = 0
        while j < active:
            if z[lanes.Z.LIVE * lanes.LANES + j] != 0.0:
                j += 1
                continue
            active -= 1
            if j < active:
                for f in range(lanes.Z_SIZE):
                    z[f * lanes.LANES + j] = z[f * lanes.LANES + active]
                rows[j] = rows[active]


@dataclass(frozen=True)
class Swings:
    """One application of the return map to every row of a population (`swing_map`)."""

    ok: np.ndarray  # (N,) the swing ended with a grab
    states: np.ndarray  # (N, 3) s' = (α, θ, ω⁺) at the grab; NaN where the swing failed
    steps: np.ndarray  # (N,) RK4 steps each swing took, root-finding included
    distance: np.ndarray  # (N,) [m]
    energy: np.ndarray  # (N,) [J] motor energy to the grab


def swing_map(starts, torques, *, body: str | Body = "paper", settings: Settings | None = None) -> Swings:
    """P(s) for every row: one swing from each start (N, 3) under its torques (N, 22), in the CPU lanes on
    this machine's threads; the same numbers as `swing`, row by row (each lane's arithmetic is its own)."""
    settings = dataclasses.replace(settings or Settings(), max_swings=1)
    genomes = as_population(np.column_stack([np.asarray(starts, float).reshape(-1, 3),
                                             np.asarray(torques, float).reshape(-1, 22)]))
    n = genomes.shape[0]
    results = np.zeros((n, dyn.R_SIZE))
    states = np.full((n, 3), np.nan)
    if n:
        lanes.warm_up()
        k, s = dyn.model_constants(get_body(body)), settings.vector(0)
        groups = max(1, min(numba.get_num_threads(), n // lanes.LANES + 1))

        def rows_of(first: int) -> None:
            _swing_lanes(genomes, k, s, results, states, first, groups, np.zeros(lanes.WORK_SIZE),
                         np.zeros(lanes.LANES, dtype=np.int64), np.zeros((1, dyn.G_SIZE)), np.zeros((0, dyn.T_SIZE)))

        if groups == 1:
            rows_of(0)
        else:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(max_workers=groups) as pool:
                for done in [pool.submit(rows_of, j) for j in range(groups)]:
                    done.result()
    ok = results[:, dyn.R_STOP].astype(np.int64) == dyn.STOP_COMPLETE
    states[~ok] = np.nan
    return Swings(ok=ok, states=states, steps=results[:, dyn.R_STEPS].astype(np.int64),
                  distance=results[:, dyn.R_DISTANCE].copy(), energy=results[:, dyn.R_ENERGY].copy())


@dataclass(frozen=True)
class Projection:
    """Each genome's start moved onto its torques' fixed point (`project_starts`)."""

    genomes: np.ndarray  # (N, 25): the start replaced by the fixed point where `moved`, else as given
    moved: np.ndarray  # (N,) a fixed point inside the start's bounds was found, residual <= tol
    residual: np.ndarray  # (N,) ‖P(s) − s‖₂ at the last iterate (inf where its swing failed)
    iterations: np.ndarray  # (N,) Newton iterations taken
    swings: np.ndarray  # (N,) one-swing maps evaluated for the genome
    steps: np.ndarray  # (N,) their RK4 steps, all of them

    @property
    def total_steps(self) -> int:
        return int(self.steps.sum())


def _central_points(x, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The 6 points a row of `x` (m, 3) around which central differences take DP: x ± h e_j, h relative to
    |x| as in `jacobian`; (points (6 m, 3), in the order +e0, −e0, +e1, …, and h (m, 3))."""
    h = step * np.maximum(1.0, np.abs(x))
    pts = np.repeat(x, 6, axis=0).reshape(-1, 6, 3)
    for j in range(3):
        pts[:, 2 * j, j] += h[:, j]
        pts[:, 2 * j + 1, j] -= h[:, j]
    return pts.reshape(-1, 3), h


def _central_jacobian(Y, h) -> np.ndarray:
    """DP of each row (m, 3, 3) from the map's values `Y` (6 m, 3) at `_central_points`."""
    Y = Y.reshape(-1, 6, 3)
    return np.stack([(Y[:, 2 * j] - Y[:, 2 * j + 1]) / (2 * h[:, j:j + 1]) for j in range(3)], axis=2)


def project_starts(genomes, *, body: str | Body = "paper", settings: Settings | None = None,
                   bounds: GenomeBounds | None = None, tol: float = 1e-11, max_iter: int = 8,
                   step: float = 1e-6, halvings: int = 3, period: int = 1) -> Projection:
    """Newton's method on P(s) − s for every genome at once, from its own start, under its own torques; with
    `period` k > 1, on P^k(s) − s (k swings a map: a start on a period-k orbit, e.g. a two-swing gait).

    Each iteration evaluates the map at the iterate and at ± `step` (relative, as `jacobian`) along each
    coordinate: 7 swings a genome, batched (`swing_map`); a Newton step that does not lower the residual is
    halved, up to `halvings` times, else that genome stops ("no progress"). A genome whose iterate reaches
    `tol` inside the bounds of the start (`GenomeBounds` α0, θ0, ω0) is given it as its start; every other
    genome keeps its own. Every swing's steps are counted (`Projection.steps`), the failed ones too.
    """
    G = as_population(genomes).copy()
    bounds = bounds or GenomeBounds()
    n = len(G)
    T = G[:, 3:]
    x = G[:, :3].copy()
    steps = np.zeros(n, dtype=np.int64)
    swings = np.zeros(n, dtype=np.int64)
    iterations = np.zeros(n, dtype=np.int64)

    if isinstance(period, bool) or not isinstance(period, (int, np.integer)) or period < 1:
        raise ValueError(f"period must be an integer >= 1, got {period!r}")

    def P(rows, points, reps=1):
        torques = np.repeat(T[rows], reps, axis=0) if reps > 1 else T[rows]
        out = swing_map(points, torques, body=body, settings=settings)
        y, used, done = out.states, out.steps, np.ones(len(points), dtype=np.int64)
        for _ in range(period - 1):  # P^k: the swings after the first, from each grab that was reached
            live = np.flatnonzero(np.isfinite(y).all(axis=1))
            nxt = swing_map(y[live], torques[live], body=body, settings=settings)
            y = y.copy()
            y[live] = nxt.states
            used = used.copy()
            used[live] += nxt.steps
            done[live] += 1
        np.add.at(steps, rows, used.reshape(-1, reps).sum(axis=1))
        np.add.at(swings, rows, done.reshape(-1, reps).sum(axis=1))
        return y

    f = P(np.arange(n), x) - x
    norm = np.linalg.norm(f, axis=1)
    norm[~np.isfinite(norm)] = np.inf
    live = np.isfinite(norm) & (norm > tol)
    eye = np.eye(3)
    for _ in range(max_iter):
        rows = np.flatnonzero(live)
        if not rows.size:
            break
        iterations[rows] += 1
        pts, h = _central_points(x[rows], step)
        J = _central_jacobian(P(rows, pts, reps=6), h) - eye
        good = np.isfinite(J).all(axis=(1, 2))
        d = np.zeros((rows.size, 3))
        for r in np.flatnonzero(good):
            try:
                d[r] = np.linalg.solve(J[r], -f[rows[r]])
            except np.linalg.LinAlgError:
                good[r] = False
        live[rows[~good]] = False
        rows, d = rows[good], d[good]
        lam = np.ones(rows.size)
        waiting = np.ones(rows.size, dtype=bool)
        for _ in range(halvings + 1):
            w = np.flatnonzero(waiting)
            if not w.size:
                break
            cand = x[rows[w]] + lam[w, None] * d[w]
            fc = P(rows[w], cand) - cand
            nc = np.linalg.norm(fc, axis=1)
            better = np.isfinite(nc) & (nc < norm[rows[w]])
            acc = w[better]
            x[rows[acc]], f[rows[acc]], norm[rows[acc]] = cand[better], fc[better], nc[better]
            waiting[acc] = False
            lam[w[~better]] *= 0.5
        live[rows[waiting]] = False  # no progress
        live &= norm > tol
    lo, hi = bounds.lower[:3], bounds.upper[:3]
    moved = (norm <= tol) & np.all((x >= lo) & (x <= hi), axis=1)
    G[moved, :3] = x[moved]
    return Projection(genomes=G, moved=moved, residual=norm, iterations=iterations, swings=swings, steps=steps)


@dataclass(frozen=True)
class StartOrbits:
    """Each genome's fixed point reached by Newton from its own start, and its multipliers (`start_orbits`)."""

    found: np.ndarray  # (N,) a fixed point inside the start's bounds was found (`Projection.moved`)
    states: np.ndarray  # (N, 3) s*; NaN where none was found
    multipliers: np.ndarray  # (N, 3) complex eigenvalues of DP(s*), by decreasing modulus; NaN where none
    spectral_radius: np.ndarray  # (N,) max |μ|; NaN where no fixed point was found or its Jacobian failed


def start_orbits(genomes, *, body: str | Body = "paper", settings: Settings | None = None,
                 bounds: GenomeBounds | None = None, starts=None, tol: float = 1e-11, max_iter: int = 8,
                 step: float = 1e-6) -> StartOrbits:
    """The one-swing map's fixed point of every genome's torques, reached by Newton from its own start, or
    from `starts` (N, 3) where given (`project_starts`, batched), and its Floquet multipliers: the
    eigenvalues of DP(s*) by central differences at `step` (relative, as `jacobian`), its 6 swings a genome
    batched in `swing_map`. A genome without a fixed point inside the bounds of the start, or whose Jacobian
    needs a failed swing, has NaN: no stability to read."""
    G = as_population(genomes)
    if starts is not None:
        G = np.column_stack([np.asarray(starts, float).reshape(-1, 3), G[:, 3:]])
    proj = project_starts(G, body=body, settings=settings, bounds=bounds, tol=tol, max_iter=max_iter,
                          step=step)
    n = len(proj.genomes)
    states = np.full((n, 3), np.nan)
    mult = np.full((n, 3), np.nan, dtype=complex)
    rows = np.flatnonzero(proj.moved)
    if rows.size:
        x = proj.genomes[rows, :3]
        pts, h = _central_points(x, step)
        J = _central_jacobian(swing_map(pts, np.repeat(proj.genomes[rows, 3:], 6, axis=0), body=body,
                                        settings=settings).states, h)
        good = np.isfinite(J).all(axis=(1, 2))
        ev = np.linalg.eigvals(np.where(good[:, None, None], J, 0.0))
        ev = np.take_along_axis(ev, np.argsort(-np.abs(ev), axis=1, kind="stable"), axis=1)
        states[rows[good]] = x[good]
        mult[rows[good]] = ev[good]
    rho = np.max(np.abs(mult), axis=1)
    return StartOrbits(found=np.isfinite(rho), states=states, multipliers=mult, spectral_radius=rho)


def run_grab_states(genomes, *, body: str | Body = "paper", settings: Settings | None = None) -> np.ndarray:
    """Each genome's run as its states: (N, max_swings + 1, 3), row 0 its start (α0, θ0, ω0), row j its grab
    state (α, θ, ω⁺) after swing j, NaN after the run stops. The map iterated in `swing_map` (batched), each
    swing from the last grab state: the same bits as `simulate`'s grabs, genome by genome."""
    G = as_population(genomes)
    settings = settings or Settings()
    out = np.full((len(G), settings.max_swings + 1, 3), np.nan)
    out[:, 0] = G[:, :3]
    x = G[:, :3].copy()
    live = np.ones(len(G), dtype=bool)
    for j in range(1, settings.max_swings + 1):
        rows = np.flatnonzero(live)
        if not rows.size:
            break
        step = swing_map(x[rows], G[rows, 3:], body=body, settings=settings)
        x[rows[step.ok]] = out[rows[step.ok], j] = step.states[step.ok]
        live[rows[~step.ok]] = False
    return out


def last_grab_states(genomes, *, body: str | Body = "paper", settings: Settings | None = None) -> np.ndarray:
    """Each genome's last grab state (α, θ, ω⁺) of up to ``settings.max_swings`` swings from its start
    (`run_grab_states`); its start where the first swing fails."""
    states = run_grab_states(genomes, body=body, settings=settings)
    last = np.isfinite(states[:, :, 0]).sum(axis=1) - 1
    return states[np.arange(len(states)), last].copy()
