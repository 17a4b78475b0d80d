"""The brachiation problem as a pymoo `Problem`, so any pymoo algorithm can run on it.

Variables: the 25 genes within `GenomeBounds`. Objectives, minimised as pymoo
wants: ``-distance`` [m] and ``-efficiency`` [m/J]. Evaluation is vectorised:
one call of `brachiate.evaluate` for the whole population, in parallel.

An efficiency of +inf (positive distance at zero energy, docs/model.md, Measures) cannot
enter pymoo's crowding distance; it is passed as ``efficiency_inf`` (1e6 m/J
by default), above any efficiency a moving brachiator reaches, which keeps
every dominance relation. The measures themselves are kept, unchanged, as
individual attributes (``distance``, ``efficiency``, ``stop_reason``, …).

Example::

    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize
    import brachiate

    res = minimize(brachiate.BrachiationProblem(), NSGA2(pop_size=100), ("n_gen", 53), seed=1)
    res.pop.get("distance")
"""

from __future__ import annotations

import hashlib

import numpy as np
from pymoo.core.problem import Problem

from ..body import Body, get_body
from ..genome import GENOME_SIZE, GenomeBounds
from ..simulation import MEASURES as SIMULATION_MEASURES
from ..simulation import Settings, efficiency_of, evaluate

#: How many simulated genomes `BrachiationProblem.measure` remembers before it starts over (a few hundred
#: bytes each).
MEMO_ROWS = 200_000

#: The measures stored on every pymoo individual and kept by a run, by their contract names: those that
#: `simulation.MEASURES` declares ``stored``.
MEASURES = tuple(m.name for m in SIMULATION_MEASURES if m.stored)
#: What each simulation cost, beside its measures: its RK4 steps, root-finding included (individuals.parquet's
#: ``steps``; the step budget, `config.Budget`). Individuals carry both (`CARRIED`).
COSTS = ("steps",)
CARRIED = MEASURES + COSTS


def selected_efficiency(m: dict[str, np.ndarray], energy: str = "paper") -> np.ndarray:
    """The efficiency that selection uses: the measure itself (``paper``: distance over the energy to the
    last forward grab), or distance over the whole run's energy (``total``), with the same rules for 0 and inf."""
    if energy == "paper":
        return np.asarray(m["efficiency"], float)
    return np.asarray(efficiency_of(m["distance"], m["energy_total"]), float)


#: The efficiency at which the normalised objective is 1/2 [m/J] (docs/optimisers.md).
ETA0 = 1.0


def normalise(distance, efficiency, ceiling: float, *, eta0: float = ETA0) -> np.ndarray:
    """(D / ceiling, η / (η + η0)) as rows, +inf efficiency -> 1: the unit square that no front saturates
    (docs/optimisers.md; `brachiate.analysis.indicators` measures fronts on it, with its input checks)."""
    d = np.asarray(distance, float)
    e = np.asarray(efficiency, float)
    with np.errstate(invalid="ignore"):  # inf / inf, replaced by 1
        u = np.where(np.isposinf(e), 1.0, e / (e + eta0))
    return np.column_stack([d / ceiling, u])


class BrachiationProblem(Problem):
    """Maximise distance and efficiency of a brachiator over its 25 genes (docs/model.md, Measures and Evolution)."""

    def __init__(
        self,
        *,
        body: str | Body = "paper",
        settings: Settings | None = None,
        bounds: GenomeBounds | None = None,
        efficiency_inf: float = 1e6,
        energy: str = "paper",
        normalised: bool = False,
        evaluator=None,
    ) -> None:
        self.body = get_body(body)
        self.settings = settings or Settings()
        self.genome_bounds = bounds or GenomeBounds()
        self.efficiency_inf = float(efficiency_inf)
        if energy not in ("paper", "total"):
            raise ValueError(f"energy must be 'paper' or 'total', got {energy!r}")
        self.energy = energy
        self.normalised = bool(normalised)
        self.evaluations = 0
        #: The work the run has done: the genomes simulated for the first time in the run (`distinct`; one
        #: simulated before is looked up, or simulated again to the same bits, and not counted) and the RK4
        #: steps of their simulations, with those of whatever else an algorithm integrates (it adds its own)
        self.steps = 0
        self.distinct = 0
        self._seen: set[bytes] = set()  # digests of every genome measured (`distinct`)
        self._memo: dict[bytes, tuple[dict[str, np.ndarray], int]] = {}  # genome bytes -> (measures, row)
        # where the simulations run: `evaluate` here, or e.g. brachiate.cluster.DaskEvaluator
        self.evaluator = evaluator or evaluate
        super().__init__(n_var=GENOME_SIZE, n_obj=2, xl=self.genome_bounds.lower, xu=self.genome_bounds.upper,
                         vtype=float)

    def measure(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """The measures of each row of X (the contract names), counted in `evaluations`.

        A genome this problem has simulated before (a child equal to its
        parent: most children of a collapsed population without mutation) is
        looked up rather than simulated again. A simulation depends on its
        genome alone, so the measures are the same bit for bit; `evaluations`
        counts every row asked for, looked up or not (the budget is of
        evaluations asked for, as the paper counts them).
        """
        X = np.asarray(X, dtype=float)
        self.evaluations += len(X)
        new_rows = self.note(X)
        keys = [row.tobytes() for row in X]
        new: dict[bytes, int] = {}
        for i, key in enumerate(keys):
            if key not in self._memo and key not in new:
                new[key] = i
        if len(new) == len(keys):  # nothing to look up: the evaluator's own arrays
            m = self.evaluator(X, body=self.body, settings=self.settings)
            self._remember(keys, m)
        else:
            if new:
                rows = np.fromiter(new.values(), dtype=np.int64, count=len(new))
                self._remember(list(new), self.evaluator(X[rows], body=self.body, settings=self.settings))
            refs = [self._memo[key] for key in keys]
            first = refs[0][0]
            m = {name: np.array([m[name][j] for m, j in refs], dtype=first[name].dtype) for name in first}
        self.steps += int(np.sum(m["steps"][new_rows]))
        return m

    def note(self, X: np.ndarray) -> np.ndarray:
        """Count the rows of X that this problem has not measured (nor been told of) before in `distinct`, and
        remember them; a mask of those rows. A resumed run is told its committed genomes."""
        first = np.zeros(len(X), dtype=bool)
        for i, row in enumerate(np.asarray(X, dtype=float)):
            key = hashlib.blake2b(row.tobytes(), digest_size=16).digest()
            if key not in self._seen:
                self._seen.add(key)
                first[i] = True
        self.distinct += int(first.sum())
        return first

    def _remember(self, keys: list[bytes], m: dict[str, np.ndarray]) -> None:
        if len(self._memo) + len(keys) > MEMO_ROWS:
            self._memo.clear()
        for j, key in enumerate(keys):
            self._memo[key] = (m, j)

    def objectives(self, m: dict[str, np.ndarray]) -> np.ndarray:
        """-(distance, efficiency), or, `normalised`, -(distance / ceiling, η / (η + 1 m/J)) with +inf -> 1:
        both within [0, 1], for the algorithms that measure hypervolume contributions or normalise."""
        e = selected_efficiency(m, self.energy)
        d = np.asarray(m["distance"], float)
        if self.normalised:
            return -normalise(d, e, 2.0 * self.body.arm_length * self.settings.max_swings)
        eff = np.where(np.isposinf(e), self.efficiency_inf, e)
        return -np.column_stack([d, eff])

    def _evaluate(self, X, out, *args, **kwargs):
        m = self.measure(np.asarray(X, dtype=float))
        out["F"] = self.objectives(m)
        for name in CARRIED:
            out[name] = m[name]
