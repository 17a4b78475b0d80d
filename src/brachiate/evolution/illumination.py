"""MAP-Elites illumination of the (periodicity, distance) plane, on pyribs (`ribs`, the ``study`` extra).

The grid's two descriptors are log10 P (P a periodicity measure: the paper's, from `brachiate.evaluate`,
by default) and D / C (C the distance ceiling, 2 L × max_swings); each cell keeps the genome of highest
normalised efficiency u = η / (η + 1 m/J) (`problem.normalise`; +inf η is 1) found in it. The genomes
live in the unit cube mapped onto the search bounds, as in the ε-constraint searches, and the emitters
are pyribs' Iso+LineDD emitters (`ribs.emitters.IsoLineEmitter`) on a `ribs.archives.GridArchive`.

- `Grid`: the descriptors' ranges and cells, checked (`DescriptorError` names a value out of range);
- `Illumination`: the archive, started from given genomes (members of a reference front, say), run for a
  budget of simulations; `elites()` gives the archive's genomes and measures in the columns of
  `brachiate.analysis.archive.Archive` (the measures of `brachiate.evaluate`), which the studies confirm
  at dt/4 and write with `brachiate.analysis.fronts.write_front`; `evaluated()` everything simulated.

Same seed, same start and same budget: the same elites (every draw comes from generators seeded from
`numpy.random.SeedSequence(seed)`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..genome import GenomeBounds
from .problem import normalise

#: The descriptors, in the grid's order.
DESCRIPTORS = ("log10_periodicity", "distance_fraction")


class DescriptorError(ValueError):
    """A descriptor range or grid size out of range; the message names the value and its range."""


@dataclass(frozen=True)
class Grid:
    """The grid: log10 P over `log_periodicity`, D / C over `distance`, `cells` cells along each."""

    log_periodicity: tuple[float, float] = (0.0, 4.0)
    distance: tuple[float, float] = (0.0, 1.0)
    cells: tuple[int, int] = (16, 20)

    def __post_init__(self) -> None:
        lo, hi = (float(v) for v in self.log_periodicity)
        if not (math.isfinite(lo) and math.isfinite(hi) and -3.0 <= lo < hi <= 12.0):
            raise DescriptorError(f"log10 periodicity range {self.log_periodicity!r} is out of range: "
                                  "it must be two finite numbers lo < hi within [-3, 12]")
        lo, hi = (float(v) for v in self.distance)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi <= 1.0):
            raise DescriptorError(f"distance range {self.distance!r} (fractions of the ceiling) is out of range: "
                                  "it must be two numbers 0 <= lo < hi <= 1")
        for c in self.cells:
            if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or not 1 <= c <= 1000:
                raise DescriptorError(f"grid cells {self.cells!r} is out of range: each an integer in [1, 1000]")

    def descriptors(self, periodicity, distance, ceiling: float) -> np.ndarray:
        """(log10 P, D / C) of each genome, clipped into the grid (P = 0 or +inf lands on an edge)."""
        p = np.asarray(periodicity, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            lp = np.log10(np.where(np.isnan(p), 0.0, p))
        lp = np.clip(np.nan_to_num(lp, nan=self.log_periodicity[0], posinf=self.log_periodicity[1],
                                   neginf=self.log_periodicity[0]), *self.log_periodicity)
        d = np.clip(np.nan_to_num(np.asarray(distance, float) / ceiling), *self.distance)
        return np.column_stack([lp, d])


class Illumination:
    """MAP-Elites on pyribs: a GridArchive of (log10 P, D / C) cells, Iso+LineDD emitters, budgeted in
    simulations.

    `evaluate(X)` simulates genomes (rows) and returns the measures of `brachiate.evaluate`;
    `periodicity_of(X, measures)` gives the periodicity each descriptor reads (default: the paper's,
    ``measures["periodicity"]``). `start` = (genomes, their measures) seeds the archive.
    """

    def __init__(self, evaluate: Callable[[np.ndarray], dict], bounds: GenomeBounds, ceiling: float, *,
                 start: tuple[np.ndarray, dict], seed: int, grid: Grid | None = None, emitters: int = 2,
                 batch: int = 24, iso_sigma: float = 0.005, line_sigma: float = 0.2,
                 periodicity_of: Callable[[np.ndarray, dict], np.ndarray] | None = None) -> None:
        from ribs.archives import GridArchive
        from ribs.emitters import IsoLineEmitter
        from ribs.schedulers import Scheduler

        self.evaluate_fn, self.bounds, self.ceiling = evaluate, bounds, float(ceiling)
        self.grid = grid or Grid()
        self.periodicity_of = periodicity_of or (lambda X, m: np.asarray(m["periodicity"], float))
        lo, hi = np.asarray(bounds.lower, float), np.asarray(bounds.upper, float)
        self._lo, self._span = lo, np.where(hi > lo, hi - lo, 1.0)
        seeds = np.random.SeedSequence(seed).generate_state(emitters + 1)
        self.archive = GridArchive(solution_dim=len(lo), dims=list(self.grid.cells),
                                   ranges=[self.grid.log_periodicity, self.grid.distance], seed=int(seeds[0]),
                                   extra_fields={"row": ((), np.int64)})
        X0, m0 = start
        X0 = np.atleast_2d(np.asarray(X0, dtype=float))
        if not len(X0):
            raise ValueError("an illumination starts from at least one genome")
        if not ((X0 >= lo) & (X0 <= hi)).all():
            raise ValueError("a start genome lies outside the search bounds")
        self._X, self._m, self._rows = [], [], 0
        self._add(X0, m0)
        self.evaluations = 0
        self.emitters = [IsoLineEmitter(self.archive, iso_sigma=iso_sigma, line_sigma=line_sigma,
                                        x0=self.to_unit(X0[0]), bounds=[(0.0, 1.0)] * len(lo), batch_size=batch,
                                        seed=int(s)) for s in seeds[1:]]
        self.scheduler = Scheduler(self.archive, self.emitters)

    def to_unit(self, X) -> np.ndarray:
        return (np.asarray(X, float) - self._lo) / self._span

    def to_genome(self, U) -> np.ndarray:
        return np.clip(self._lo + np.asarray(U, float) * self._span, self.bounds.lower, self.bounds.upper)

    def _score(self, X, m) -> tuple[np.ndarray, np.ndarray]:
        u = np.nan_to_num(normalise(np.asarray(m["distance"], float), m["efficiency"], self.ceiling)[:, 1])
        desc = self.grid.descriptors(self.periodicity_of(X, m), m["distance"], self.ceiling)
        return u, desc

    def _keep(self, X, m) -> np.ndarray:
        """Keep what was simulated; the rows' indices in `evaluated()`."""
        self._X.append(np.asarray(X, float))
        self._m.append({k: np.asarray(v) for k, v in m.items()})
        rows = np.arange(self._rows, self._rows + len(X), dtype=np.int64)
        self._rows += len(X)
        return rows

    def _add(self, X, m) -> None:
        rows = self._keep(X, m)
        u, desc = self._score(X, m)
        self.archive.add(self.to_unit(X), u, desc, row=rows)

    def step(self) -> int:
        """One round: every emitter asks, the genomes are simulated together, the archive is told."""
        U = np.clip(self.scheduler.ask(), 0.0, 1.0)
        X = self.to_genome(U)
        m = self.evaluate_fn(X)
        self.evaluations += len(X)
        rows = self._keep(X, m)
        u, desc = self._score(X, m)
        self.scheduler.tell(u, desc, row=rows)
        return len(X)

    def run(self, budget: int, log: Callable[[str], None] | None = None, every: int = 50) -> None:
        """Rounds until `budget` simulations are spent (the last round may go over by less than a round)."""
        rounds = 0
        while self.evaluations < budget:
            self.step()
            rounds += 1
            if log is not None and rounds % every == 0:
                st = self.archive.stats
                log(f"    map-elites: {self.evaluations} simulated, {st.num_elites} cells, best u {st.obj_max:.4f}")

    def evaluated(self) -> tuple[np.ndarray, dict]:
        """Every genome simulated (the start first), with its measures, in the order simulated."""
        keys = self._m[0].keys()
        return np.vstack(self._X), {k: np.concatenate([p[k] for p in self._m]) for k in keys}

    def elites(self) -> tuple[np.ndarray, dict]:
        """The archive's elites (genomes, their measures as simulated), one a cell, ordered by cell index."""
        data = self.archive.data()
        rows = np.asarray(data["row"], dtype=np.int64)[np.argsort(data["index"], kind="stable")]
        X, m = self.evaluated()
        return X[rows], {k: v[rows] for k, v in m.items()}
