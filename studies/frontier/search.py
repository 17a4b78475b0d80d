"""One part of the frontier: the capped ε-constraint search or the MAP-Elites illumination, for one
periodicity measure and one seed, and the confirmed best brachiator of every (band, cap) point."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

import brachiate
from brachiate.evolution.algorithms.epscma import eps_constraint_fitness
from brachiate.evolution.confirm import confirm
from brachiate.evolution.illumination import Grid, Illumination
from brachiate.evolution.problem import MEASURES
from brachiate.periodicity import from_states
from brachiate.return_map import best_period, last_grab_states, start_orbits

#: The periodicity measures a cap can apply to: the paper's (from the genome's start, over every swing), the
#: steady variant (the last 20 steps: the gait as it runs, not as it starts) and ``period``, the paper's
#: formula at the lag k <= 4 where the run is most periodic (`brachiate.return_map.best_period`), which
#: reads a period-2 gait as periodic where the paper's measure (k = 1) does not.
#: ``spectral_radius`` is no periodicity but the stability of the gait: ρ = max |μ| of the multipliers of the
#: torques' one-swing fixed point reached from the genome's start (`brachiate.return_map.start_orbits`),
#: NaN where none lies in the bounds (infeasible under any finite cap).
MEASURE_NAMES = ("paper", "steady", "period", "spectral_radius")
STABILITY = "spectral_radius"
POPSIZE = 24
SIGMA0 = 0.01
CONFIRM_BATCH = 8


def periodicity_of(X: np.ndarray, m: dict, measure: str, body, settings, bounds=None) -> np.ndarray:
    """The periodicity `measure` of each genome: the paper's from its measures, the others from its grab
    states (simulated again; a run without a swing has 0). For ``spectral_radius``, ρ of each genome whose
    run has at least half the swings (a shorter one is below every band the frontier uses: NaN, as is a
    genome without a fixed point in `bounds`): of the fixed point Newton reaches from the run's last grab
    state (the one the run ends near: a torque genome may have a stable and an unstable one side by side),
    else of the one it reaches from the genome's start."""
    if measure == "paper":
        return np.asarray(m["periodicity"], float)
    if measure == STABILITY:
        out = np.full(len(X), np.nan)
        rows = np.flatnonzero(np.asarray(m["swings"]) >= settings.max_swings // 2)
        if rows.size:  # the fixed point the run ends near, else the one its start leads to
            last = last_grab_states(X[rows], body=body, settings=settings)
            rho = start_orbits(X[rows], body=body, settings=settings, bounds=bounds, starts=last).spectral_radius
            miss = np.flatnonzero(np.isnan(rho))
            if miss.size:
                rho[miss] = start_orbits(X[rows[miss]], body=body, settings=settings, bounds=bounds).spectral_radius
            out[rows] = rho
        return out
    out = np.zeros(len(X))
    for i in np.flatnonzero(np.asarray(m["swings"]) > 0):
        r = brachiate.simulate(X[i], body=body, settings=settings)
        states = np.vstack([X[i, :3]] + [[g.alpha, g.theta, g.omega] for g in r.grabs])
        out[i] = from_states(states, "steady") if measure == "steady" else best_period(states, kmax=4)[1]
    return out


@dataclass
class Pool:
    """Everything one part simulated: genomes, measures and the capped measure's periodicity."""

    X: list = field(default_factory=list)
    m: list = field(default_factory=list)
    p: list = field(default_factory=list)

    def add(self, X, m, p) -> None:
        self.X.append(np.asarray(X, float))
        self.m.append({k: np.asarray(m[k]) for k in MEASURES})
        self.p.append(np.asarray(p, float))

    def arrays(self):
        return (np.vstack(self.X), {k: np.concatenate([q[k] for q in self.m]) for k in MEASURES},
                np.concatenate(self.p))


def _cma(x0, seed: int, sigma: float):
    import cma

    rng = np.random.default_rng(seed)
    opts = {"bounds": [0.0, 1.0], "popsize": POPSIZE, "seed": np.nan, "verbose": -9,
            "randn": lambda n, d: rng.standard_normal((n, d)), "tolfun": 1e-11, "tolx": 1e-9}
    return cma.CMAEvolutionStrategy(np.clip(x0, 0.0, 1.0), sigma, opts)


def fitness(d, e, p, band: float, cap: float, ceiling: float, measure: str = "paper") -> np.ndarray:
    """The capped ε-constraint objective (maximise η subject to D >= band × C and P <= cap; for the
    ``spectral_radius`` measure, ρ <= cap)."""
    if measure == STABILITY:
        return eps_constraint_fitness(("level", band), d, e, ceiling, spectral_radius=p, spectral_radius_cap=cap)
    return eps_constraint_fitness(("level", band), d, e, ceiling, periodicity=p, periodicity_cap=cap)


def within(p, cap: float) -> np.ndarray:
    """P <= cap; with no cap (+inf), every genome, NaN (no fixed point) included."""
    return np.ones(np.shape(p), dtype=bool) if not np.isfinite(cap) else np.asarray(p) <= cap


def eps_part(start, *, measure: str, bands, caps, seed: int, budget: int, body, settings, bounds,
             ceiling: float, log, sigma: float = SIGMA0) -> Pool:
    """For each band, caps from the loosest to the tightest: a CMA-ES run of `budget` simulations on the
    capped objective, each started from the pool's best for it (the first from the start genomes)."""
    pool = Pool()
    pool.add(*start)
    lo, hi = bounds.lower, bounds.upper
    span = np.where(hi > lo, hi - lo, 1.0)
    for bi, band in enumerate(bands):
        for ci, cap in enumerate(sorted(caps, reverse=True)):
            if not np.isfinite(cap):
                continue  # no cap: the reference front's best is in the pool already
            X, m, p = pool.arrays()
            f = fitness(m["distance"], m["efficiency"], p, band, cap, ceiling, measure)
            x0 = (X[int(np.argmin(f))] - lo) / span
            key = int(np.random.SeedSequence(seed, spawn_key=(bi, ci)).generate_state(1)[0])
            es, spent, t = _cma(x0, key, sigma), 0, time.perf_counter()
            while spent < budget:
                if es.stop():
                    key += 1
                    es = _cma(x0, key, sigma)
                U = np.asarray(es.ask())
                Xg = np.clip(lo + U * span, lo, hi)
                mg = brachiate.evaluate(Xg, body=body, settings=settings)
                pg = periodicity_of(Xg, mg, measure, body, settings, bounds)
                es.tell(list(U), list(fitness(mg["distance"], mg["efficiency"], pg, band, cap, ceiling, measure)))
                pool.add(Xg, mg, pg)
                spent += len(Xg)
            X, m, p = pool.arrays()
            ok = (m["distance"] >= band * ceiling) & within(p, cap)
            sym = "ρ" if measure == STABILITY else "P"
            log(f"    eps {measure} seed {seed}: D >= {band:g} C, {sym} <= {cap:g}: {spent} simulated in "
                f"{time.perf_counter() - t:.0f} s; best feasible η {m['efficiency'][ok].max() if ok.any() else 0:.4f}")
    return pool


def me_part(start, *, measure: str, seed: int, budget: int, body, settings, bounds, ceiling: float,
            grid: Grid, log) -> Pool:
    """MAP-Elites (`brachiate.evolution.illumination`) from the start genomes, for `budget` simulations."""
    cache: dict[bytes, float] = {}

    def evaluate(X):
        return brachiate.evaluate(X, body=body, settings=settings)

    def periodicity(X, m):
        p = periodicity_of(X, m, measure, body, settings)
        for x, v in zip(X, p, strict=True):
            cache[x.tobytes()] = v
        return p

    il = Illumination(evaluate, bounds, ceiling, start=(start[0], start[1]), seed=seed, grid=grid,
                      periodicity_of=periodicity, batch=POPSIZE)
    il.run(budget, log=log, every=40)
    X, m = il.evaluated()
    pool = Pool()
    pool.add(X, m, np.array([cache[x.tobytes()] for x in X]))
    log(f"    map-elites {measure} seed {seed}: {il.evaluations} simulated, {il.archive.stats.num_elites} cells")
    return pool, il.elites()


def confirmed_elites(elites, *, body, settings) -> dict:
    """The MAP-Elites archive's elites that hold at dt/4 (`brachiate.evolution.confirm.confirm`), with their
    measures and confirm columns: what `brachiate.analysis.fronts.write_front` stores (a reject is dropped)."""
    X, m = elites
    c = confirm(X, body, settings, measures=m)
    ok = np.asarray(c["confirmed"], bool)
    return {"X": X[ok], "measures": {k: np.asarray(m[k])[ok] for k in MEASURES},
            "confirmed": {k: np.asarray(v)[ok] for k, v in c.items()}, "rejected": int((~ok).sum())}


def best_points(pool: Pool, *, bands, caps, body, settings, ceiling: float) -> dict:
    """For every (band, cap): the most efficient genome of the pool with D >= band × C and P <= cap that
    holds at dt/4 (`brachiate.evolution.confirm.confirm`: the same swings, stop reason and distance);
    candidates are confirmed in order of efficiency, CONFIRM_BATCH at a time, and a reject is dropped for
    every point. Returns {(band, cap): row or None}."""
    X, m, p = pool.arrays()
    _, first = np.unique(X, axis=0, return_index=True)
    first.sort()
    X, m, p = X[first], {k: v[first] for k, v in m.items()}, p[first]
    status = np.zeros(len(X), dtype=np.int8)  # 0 unchecked, 1 confirmed, -1 rejected
    fine: dict[int, dict] = {}
    out = {}
    for band in bands:
        for cap in caps:
            ok = (m["distance"] >= band * ceiling) & within(p, cap)
            order = np.flatnonzero(ok)[np.argsort(-m["efficiency"][ok], kind="stable")]
            found = None
            while found is None:
                order = order[status[order] >= 0]
                if not order.size:
                    break
                if status[order[0]] == 1:
                    found = int(order[0])
                    break
                new = order[status[order] == 0][:CONFIRM_BATCH]
                c = confirm(X[new], body, settings, measures={k: v[new] for k, v in m.items()})
                for j, i in enumerate(new):
                    fine[int(i)] = {k: v[j] for k, v in c.items()}
                    status[i] = 1 if c["confirmed"][j] else -1
            out[(band, cap)] = None if found is None else {
                "genome": X[found], "measures": {k: v[found] for k, v in m.items()}, "capped": float(p[found]),
                "confirm": fine[found], "rejected": int((status < 0).sum())}
    return out
