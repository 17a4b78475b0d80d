"""Periodicity measures that read a gait through its torques' periodic orbit, not through its start.

The paper's measure P (`brachiate.periodicity`) is computed from the genome's own start s_0; at fixed
torques it measures how precisely that start sits on the torques' cycle (docs/periodicity.md). The
measures here read the gait instead, through the return map (`brachiate.return_map`):

- the period k ≤ `KMAX` at which the run is most periodic (`return_map.best_period`), and a periodic orbit
  of that period of the torques' return map: the fixed point nearest the start for k = 1
  (`return_map.fixed_points_of`), an orbit of P^k by Newton from the run's last grab state for k > 1
  (falling back to k = 1 where it does not converge); its multipliers, spectral radius and stability;
- whether the run follows that orbit within ε at every swing (`periodicity.follows_orbit`), and the
  paper's formula with each grab state's distance from the orbit (`periodicity.orbit_periodicity`);
- the run with its start projected onto the orbit (the orbit point nearest s_0): its P, distance,
  efficiency and swings. This one does not depend on how precisely the genome's start was placed, only
  on its torques (and on which of their orbits is nearest).

`read_gait` computes all of them for one genome; `read_gaits` for each row of a population.

The study's fourth periodicity measure (docs/study.md, "Periodicity variants"), batched over a population:

- `fixed_point_distances`: each genome's grab states s_1 … s_N against the fixed point s* of its torques'
  one-swing map (Newton, `return_map.project_starts`, from the genome's start and from its last grab state;
  the one nearer the grab states where both converge inside the start's bounds); the mean ‖s_j − s*‖ and
  the paper's formula with that distance, N / Σ_j ‖s_j − s*‖ (`periodicity.orbit_periodicity`). A genome
  with no fixed point inside the bounds is infinitely far from one and scores 0, as one that never grabs;
- `variants`: `periodicity.variants` batched (`return_map.run_grab_states`), with `fixed_point` beside
  the paper's, `steady` and `scaled`: every name of `MEASURES`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .body import Body, get_body
from .genome import GenomeBounds, split
from .genome import torques as torques_of
from .periodicity import STEADY_K, VARIANTS, follows_orbit, from_states, orbit_periodicity
from .return_map import (
    SwingFailed,
    best_period,
    fixed_points_of,
    grab_states,
    periodic_orbit,
    project_starts,
    run_grab_states,
)
from .simulation import Settings, as_genome, simulate

#: The study's fourth periodicity measure: the grab states' distance to the torques' fixed point.
FIXED_POINT = "fixed_point"
#: Every periodicity measure `brachiate study --measure` reads: the paper's, its variants, the fixed point's.
MEASURES = (*VARIANTS, FIXED_POINT)
#: The longest period looked for.
KMAX = 4
#: A run follows its orbit when every grab state lies within this distance of the orbit point of its phase.
FOLLOW_EPS = 1e-3


@dataclass(frozen=True)
class GaitReading:
    """What `read_gait` found for one genome (NaN where a value does not exist, e.g. without an orbit)."""

    paper: float  # the paper's P from the genome's start
    steady: float  # P over the last STEADY_K steps
    best_period: int  # the k ≤ KMAX at which the run is most periodic
    best_period_periodicity: float  # the lagged periodicity at that k
    orbit_converged: bool  # a periodic orbit of the torques was found
    orbit_period: int  # its period (0: none found)
    spectral_radius: float  # of its multipliers (of D(P^k))
    stable: bool  # every multiplier of modulus below 1
    start_distance: float  # ‖s_0 − the orbit point nearest it‖
    follows: bool  # the run's grab states all within FOLLOW_EPS of the orbit, in phase
    within: float  # the fraction of them that are
    deviation: float  # the largest distance of a grab state from its orbit point
    orbit_periodicity: float  # N / Σ dist(s_j, orbit)
    projected_periodicity: float  # P of the run from the projected start
    projected_distance: float
    projected_efficiency: float
    projected_swings: int
    projected_stop_reason: str

    def to_dict(self) -> dict:
        return asdict(self)


def with_start(genome, start) -> np.ndarray:
    """The genome with its start (α0, θ0, ω0) replaced by `start`, torques unchanged."""
    g = np.array(as_genome(genome), dtype=float)
    split(g).start[...] = np.asarray(start, dtype=float)
    return g


def _states(run, start) -> np.ndarray:
    rows = [np.asarray(start, float)] + [np.array([g.alpha, g.theta, g.omega]) for g in run.grabs]
    return np.vstack(rows)


def _orbit_points(x, k: int, torques, body, settings) -> np.ndarray:
    """o_0 = x, o_{i+1} = P(o_i): the k grab states of a period-k orbit through x, from one run of k − 1
    swings (`grab_states`: the same bits as k − 1 swings of P, each from the last grab state); SwingFailed
    if the run stops before."""
    x = np.asarray(x, float)
    if k == 1:
        return x[None, :]
    grabs = grab_states(x, torques, body=body, settings=settings, swings=k - 1)
    if len(grabs) < k - 1:
        raise SwingFailed(f"the run from the orbit's point stopped after {len(grabs)} of {k - 1} swings")
    return np.vstack([x, grabs])


def read_gait(genome, *, body: str | Body = "paper", settings: Settings | None = None, kmax: int = KMAX,
              eps: float = FOLLOW_EPS, steady_k: int = STEADY_K) -> GaitReading:
    """Every measure of this module for one genome (the module's docstring)."""
    body = get_body(body)
    settings = settings or Settings()
    g = as_genome(genome)
    s0 = split(g).start
    tq = torques_of(g)
    run = simulate(g, body=body, settings=settings)
    states = _states(run, s0)
    k, pk = best_period(states, kmax=kmax) if len(states) > 1 else (1, float("nan"))
    orbit, period = None, 0
    if k > 1 and len(states) > 1:
        fp = periodic_orbit(tq, states[-1], k, body=body, settings=settings)
        if fp.converged:
            try:
                orbit, period = _orbit_points(fp.state, k, tq, body, settings), k
            except SwingFailed:
                orbit = None
    if orbit is None:
        fp = fixed_points_of(g, body=body, settings=settings).nearest()[0]
        if fp.converged:
            orbit, period = fp.state[None, :], 1
    nan = float("nan")
    if orbit is None:
        return GaitReading(float(run.periodicity), from_states(states, "steady", k=steady_k), int(k), float(pk),
                           False, 0, nan, False, nan, False, 0.0, nan, nan, nan, nan, nan, 0, "")
    grabs = states[1:]
    f = follows_orbit(grabs, orbit, eps)
    near = int(np.argmin(np.linalg.norm(orbit - s0, axis=1)))
    proj = simulate(with_start(g, orbit[near]), body=body, settings=settings)
    return GaitReading(
        paper=float(run.periodicity),
        steady=from_states(states, "steady", k=steady_k),
        best_period=int(k),
        best_period_periodicity=float(pk),
        orbit_converged=True,
        orbit_period=period,
        spectral_radius=fp.spectral_radius,
        stable=fp.stable,
        start_distance=float(np.linalg.norm(orbit[near] - s0)),
        follows=f.follows if len(grabs) else False,
        within=f.within,
        deviation=f.deviation,
        orbit_periodicity=orbit_periodicity(grabs, orbit),
        projected_periodicity=float(proj.periodicity),
        projected_distance=float(proj.distance),
        projected_efficiency=float(proj.efficiency),
        projected_swings=int(proj.swings),
        projected_stop_reason=str(proj.stop_reason),
    )


def read_gaits(genomes, *, body: str | Body = "paper", settings: Settings | None = None, **kw) -> dict[str, np.ndarray]:
    """`read_gait` of each row of `genomes`, as one array a field."""
    rows = [read_gait(g, body=body, settings=settings, **kw).to_dict()
            for g in np.atleast_2d(np.asarray(genomes, dtype=float))]
    if not rows:
        return {f: np.zeros(0) for f in GaitReading.__dataclass_fields__}
    return {k: np.array([r[k] for r in rows], dtype=object if isinstance(rows[0][k], str) else None)
            for k in rows[0]}



# --- the study's fixed-point measure, batched -----------------------------------------------------------


@dataclass(frozen=True)
class FixedPointDistances:
    """Each genome's grab states against its torques' fixed point (`fixed_point_distances`)."""

    found: np.ndarray  # (N,) a fixed point inside the start's bounds was found
    states: np.ndarray  # (N, 3) s*; NaN where none was found
    swings: np.ndarray  # (N,) the run's grab states s_1 … s_N: N
    distance: np.ndarray  # (N,) mean ‖s_j − s*‖ over them; +inf without a fixed point, NaN without a grab
    periodicity: np.ndarray  # (N,) N / Σ_j ‖s_j − s*‖; 0 without a fixed point or a grab, +inf on it


def fixed_point_distances(genomes, *, body: str | Body = "paper", settings: Settings | None = None,
                          bounds: GenomeBounds | None = None, states: np.ndarray | None = None
                          ) -> FixedPointDistances:
    """The fixed point of each genome's torques nearest its run (the module's docstring), batched: Newton
    (`return_map.project_starts`) from the genome's start and from its last grab state; where both reach a
    fixed point inside `bounds`' start bounds (default `GenomeBounds()`), the one with the smaller mean
    distance to the grab states. `states`: the runs' `return_map.run_grab_states`, if already computed."""
    G = np.atleast_2d(np.asarray(genomes, dtype=float))
    n = len(G)
    if states is None:
        states = run_grab_states(G, body=body, settings=settings)
    grabs = states[:, 1:]
    swings = np.isfinite(grabs[:, :, 0]).sum(axis=1)
    best_state = np.full((n, 3), np.nan)
    best = np.full(n, np.inf)
    rows = np.flatnonzero(swings > 0)  # a genome that never grabs has no swing to start Newton from
    if rows.size:
        last = grabs[rows, swings[rows] - 1]
        for starts in (G[rows, :3], last):
            proj = project_starts(np.column_stack([starts, G[rows, 3:]]), body=body, settings=settings,
                                  bounds=bounds)
            x = proj.genomes[:, :3]
            mean = np.nanmean(np.linalg.norm(grabs[rows] - x[:, None, :], axis=2), axis=1)
            better = proj.moved & (mean < best[rows])
            best[rows[better]], best_state[rows[better]] = mean[better], x[better]
    found = np.isfinite(best)
    distance = np.where(swings > 0, best, np.nan)
    with np.errstate(divide="ignore"):
        periodicity = np.where(found, 1.0 / best, 0.0)  # N / Σ_j d_j = 1 / mean d_j
    return FixedPointDistances(found=found, states=best_state, swings=swings, distance=distance,
                               periodicity=periodicity)


def variants(genomes, *, body: str | Body = "paper", settings: Settings | None = None, k: int = STEADY_K,
             bounds: GenomeBounds | None = None, names=MEASURES) -> dict[str, np.ndarray]:
    """The periodicity of each genome (rows of `genomes`) by each measure of `names` (of `MEASURES`), its run
    computed once for all of them, batched (`return_map.run_grab_states`): `periodicity.variants`' numbers,
    and `fixed_point_distances`' periodicity as `fixed_point`."""
    unknown = [m for m in names if m not in MEASURES]
    if unknown:
        raise ValueError(f"unknown periodicity measure {unknown[0]!r} (allowed: {', '.join(MEASURES)})")
    G = np.atleast_2d(np.asarray(genomes, dtype=float))
    states = run_grab_states(G, body=body, settings=settings)
    out = {}
    for v in (m for m in names if m in VARIANTS):
        out[v] = np.array([from_states(s[np.isfinite(s[:, 0])], v, k=k) for s in states], dtype=float)
    if FIXED_POINT in names:
        out[FIXED_POINT] = fixed_point_distances(G, body=body, settings=settings, bounds=bounds,
                                                 states=states).periodicity
    return out
