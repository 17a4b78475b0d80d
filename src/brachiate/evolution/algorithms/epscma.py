"""``epscma``: ε-constraint CMA-ES restarts (`cma`): one CMA-ES at a time, first maximising distance, then
climbing a ladder of distance levels, maximising efficiency subject to D >= each level (docs/optimisers.md,
Algorithms); and its objective, `eps_constraint_fitness`, which the reference fronts' searches share."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..problem import BrachiationProblem, normalise, selected_efficiency
from ..registry import register
from .base import N_ELITES, Algorithm, Population, _concat, _take, _trim, generation_rng, survivors

if TYPE_CHECKING:  # config asks the registry for this module's options when it is imported
    from ..config import EvolveConfig

#: The values of ``[epscma] constraint``.
CONSTRAINTS = ("none", "complete")


@dataclass(frozen=True)
class EpsCMA:
    """The ``[epscma]`` section: ε-constraint CMA-ES restarts (algorithms epscma and orbitcma; docs/optimisers.md)."""

    popsize: int = field(default=14, metadata={"unit": "1", "doc": "genomes per CMA-ES iteration (λ)"})
    sigma0: float = field(default=0.3, metadata={"unit": "1", "doc": "first step, as a fraction of each bound"})
    sigma_restart: float = field(default=0.05, metadata={"unit": "1", "doc": "step of each restart"})
    distance_share: float = field(default=0.5, metadata={
        "unit": "1", "doc": "share of the generations that maximise distance alone, first"})
    product_share: float = field(default=0.0, metadata={
        "unit": "1", "doc": "share of the generations that maximise D/C x eta/(eta + 1 m/J), next"})
    levels: int = field(default=4, metadata={"unit": "1", "doc": "distance levels of the ε ladder"})
    bottom: float = field(default=0.9, metadata={"unit": "1", "doc": "lowest level, a fraction of 2 L x swings"})
    top: float = field(default=0.985, metadata={"unit": "1", "doc": "highest level, a fraction of 2 L x swings"})
    constraint: str = field(default="none", metadata={
        "unit": "", "doc": "none | complete (a genome short of its swings is infeasible)"})

    def check_options(self) -> None:
        """ValueError naming the option out of its range (`config.validate` adds the section's name)."""
        if not 2 <= self.popsize <= 10_000:
            raise ValueError(f"popsize must lie within [2, 10000], got {self.popsize}")
        for key in ("sigma0", "sigma_restart"):
            if not 0.0 < getattr(self, key) <= 1.0:
                raise ValueError(f"{key} must lie within (0, 1], got {getattr(self, key):g}")
        for key in ("distance_share", "product_share"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f"{key} must lie within [0, 1], got {getattr(self, key):g}")
        if not 1 <= self.levels <= 1000:
            raise ValueError(f"levels must lie within [1, 1000], got {self.levels}")
        if not 0.0 < self.bottom <= self.top <= 1.0:
            raise ValueError(f"bottom and top must satisfy 0 < bottom <= top <= 1, got {self.bottom:g}, {self.top:g}")
        if self.constraint not in CONSTRAINTS:
            raise ValueError(f"constraint must be one of {', '.join(CONSTRAINTS)}, got {self.constraint!r}")


class _Normal:
    """cma's ``randn``: standard normal draws from the generator of the generation being run (set each
    generation), so that CMA-ES draws nothing from numpy's global generator."""

    rng: np.random.Generator | None = None

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


#: The largest cap excess log10(P / cap) that `eps_constraint_fitness` tells apart (+inf or NaN P counts as it).
CAP_EXCESS_MAX = 10.0
#: What a decade of periodicity above the cap weighs in `eps_constraint_fitness`, in units of the distance
#: shortfall (a fraction of the ceiling): a decade above the cap counts as much as 0.1 C too short, so that
#: a run cut short (whose periodicity is low) does not rank above a long one just over the cap.
CAP_WEIGHT = 0.1


def _check_cap(cap, what: str) -> float:
    """`cap` as a float, or ValueError naming `what`, the value and the range (a number > 0; +inf is no cap)."""
    try:
        c = float(cap)
    except (TypeError, ValueError):
        c = float("nan")
    if isinstance(cap, bool) or not c > 0:  # NaN fails this too
        raise ValueError(f"{what} cap {cap!r} is out of range: it must be a number > 0 (inf: no cap)")
    return c


def check_periodicity_cap(cap) -> float:
    """`cap` as a float, or ValueError naming it and the range (a number > 0; +inf is no cap)."""
    return _check_cap(cap, "periodicity")


def check_spectral_radius_cap(cap) -> float:
    """`cap` as a float, or ValueError naming it and the range (a number > 0; +inf is no cap)."""
    return _check_cap(cap, "spectral radius")


def cap_excess(periodicity, cap: float) -> np.ndarray:
    """How far each periodicity lies above `cap`, as log10(P / cap) (0 at or below it; NaN or +inf P, and
    anything above, count as CAP_EXCESS_MAX)."""
    p = np.asarray(periodicity, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.log10(np.maximum(p, cap) / cap) if np.isfinite(cap) else np.zeros(p.shape)
    return np.where(np.isnan(x), CAP_EXCESS_MAX, np.minimum(np.maximum(x, 0.0), CAP_EXCESS_MAX))


def eps_constraint_fitness(objective: tuple[str, float | None], distance, efficiency, ceiling: float, *,
                           penalty: np.ndarray | None = None, periodicity=None,
                           periodicity_cap: float | None = None, spectral_radius=None,
                           spectral_radius_cap: float | None = None) -> np.ndarray:
    """The ε-constraint objective CMA-ES minimises, for `objective` = (kind, level); u = the normalised
    efficiency η/(η+1) of `normalise`:

    - ``("distance", _)``: −D/ceiling − 10⁻³ u (efficiency breaks ties);
    - ``("product", _)``: −max(D, 0)/ceiling × u;
    - ``("level", q)``: maximise u subject to D >= q × ceiling: −u where it holds, else
      1 + (q × ceiling − D)/ceiling, below every feasible genome by its shortfall.

    `penalty` (per genome, >= 0) is added to every kind, and a penalised genome is never feasible (the
    60-swing constraint of ``epscma.constraint = "complete"``). `EpsCMAAlgorithm.fitness` and the searches of
    the reference fronts (studies/fronts) both call this function.

    `periodicity_cap` (a number > 0; +inf or None: no cap) with `periodicity` (per genome, of whichever
    measure the cap applies to) adds the constraint P <= cap: its excess `cap_excess` (log10(P / cap),
    0 when it holds) times CAP_WEIGHT is added like `penalty`, and a genome above the cap is never feasible (the
    periodicity–efficiency frontier, studies/frontier).

    `spectral_radius_cap` (a number > 0; +inf or None: no cap) with `spectral_radius` (per genome: ρ = max |μ|
    of the multipliers of its torques' one-swing fixed point, NaN where it has none in the bounds, as
    `brachiate.return_map.start_orbits` gives) adds the constraint ρ <= cap the same way: `cap_excess` of ρ
    times CAP_WEIGHT, and a genome without a fixed point (NaN) counts as the largest excess, never feasible.
    """
    kind, level = objective
    c = ceiling
    d = np.nan_to_num(np.asarray(distance, float))
    u = np.nan_to_num(normalise(d, efficiency, c)[:, 1])
    penalty = np.zeros(len(d)) if penalty is None else np.asarray(penalty, float)
    if periodicity_cap is not None:
        cap = check_periodicity_cap(periodicity_cap)
        if periodicity is None:
            raise ValueError("a periodicity cap needs the periodicity of every genome (periodicity=)")
        penalty = penalty + CAP_WEIGHT * cap_excess(np.asarray(periodicity, float).reshape(len(d)), cap)
    if spectral_radius_cap is not None:
        cap = check_spectral_radius_cap(spectral_radius_cap)
        if spectral_radius is None:
            raise ValueError("a spectral radius cap needs the spectral radius of every genome (spectral_radius=)")
        penalty = penalty + CAP_WEIGHT * cap_excess(np.asarray(spectral_radius, float).reshape(len(d)), cap)
    if kind == "distance":
        return -d / c - 1e-3 * u + penalty
    if kind == "product":
        return -np.maximum(d, 0.0) / c * u + penalty
    short = np.maximum(0.0, level * c - d) / c
    feasible = (short == 0.0) & (penalty == 0.0)
    return np.where(feasible, -u, 1.0 + short + penalty)


@register
class EpsCMAAlgorithm(Algorithm):
    """ε-constraint CMA-ES restarts (`cma`, Hansen's CMA-ES), on the unit cube mapped onto the genome bounds.

    One CMA-ES at a time, started from the best member of the population for its objective; of the
    generations after the first:

    1. the first ``distance_share`` maximise the distance D (efficiency η breaks near-ties, as 1e-3 of
       u = η/(η + 1 m/J));
    2. the next ``product_share`` maximise (D / C) × u, C = 2 L × max_swings: the hypervolume of the one
       point, which the knee of the front maximises;
    3. the rest climb a ladder of ``levels`` distance levels ε_k from ``bottom`` to ``top`` (fractions of
       C), an equal share each: maximise u subject to D >= ε_k C; an infeasible genome ranks below every
       feasible one, by its shortfall (1 + (ε_k C - D) / C).

    With ``constraint = "complete"``, a genome that does not complete its swings ranks below every one
    that does (+1), in each objective. Each new objective restarts from the population's best for it at
    step ``sigma_restart`` (the first at ``sigma0``); a CMA-ES that stops (cma's own criteria) restarts
    the same way.

    A generation runs ``population - 2`` simulations in rounds of about ``popsize`` (one CMA-ES iteration
    each); the population is then the best ``population`` of the last one and the new genomes (Pareto
    rank in (D, η), the split front thinned evenly along D), so it holds the front of everything found.

    State: CMA-ES's own (mean, step, covariance, paths) is rebuilt on resume by replaying every generation's
    asks, drawn from the same generators, and tells, with the fitness each generation's checkpoint holds
    (`Population.state`, ``epscma_fitness``); the replay is checked against the genomes the checkpoint holds.
    """

    name = "epscma"
    order = 70
    settings = ("epscma",)
    options = {"epscma": EpsCMA}
    needs = {"cma": "'cma>=4,<5' (or brachiate[study])"}
    keeps_elites = False

    def __init__(self, config: EvolveConfig, problem: BrachiationProblem) -> None:
        super().__init__(config, problem)
        self.lower, self.upper = config.genome.lower, config.genome.upper
        self.es = None
        self.objective: tuple[str, float] | None = None
        self.normal = _Normal()

    # --- the schedule: which objective a generation works on -----------------------------------------------

    def objective_of(self, generation: int) -> tuple[str, float]:
        """What `generation` works on: ("distance", 0), ("product", 0) or ("level", ε), ε a fraction of C."""
        s = self.config.epscma
        rest = self.config.generations - 1
        n_dist = int(round(s.distance_share * rest))
        n_prod = min(rest - n_dist, int(round(s.product_share * rest)))
        k = generation - 1
        if k < n_dist:
            return ("distance", 0.0)
        if k < n_dist + n_prod or rest - n_dist - n_prod <= 0:
            return ("product", 0.0)
        k -= n_dist + n_prod
        i = min(s.levels - 1, k * s.levels // (rest - n_dist - n_prod))
        return ("level", float(np.linspace(s.bottom, s.top, s.levels)[i]) if s.levels > 1 else float(s.top))

    def fitness(self, objective: tuple[str, float], m: dict[str, np.ndarray]) -> np.ndarray:
        """What CMA-ES minimises for `objective` (docstring of the class)."""
        c = self.config.distance_ceiling
        e = selected_efficiency(m, self.config.selection.energy)
        incomplete = (np.asarray(m["stop_reason"], dtype=object) != "complete").astype(float)
        penalty = incomplete if self.config.epscma.constraint == "complete" else None
        return eps_constraint_fitness(objective, m["distance"], e, c, penalty=penalty)

    # --- generations ---------------------------------------------------------------------------------------

    def _start(self, prev: Population, objective: tuple[str, float], sigma: float) -> None:
        import cma

        s = self.config.epscma
        best = int(np.argmin(self.fitness(objective, prev.measures)))
        x0 = (prev.X[best] - self.lower) / (self.upper - self.lower)
        opts = {"seed": np.nan, "randn": self.normal, "verbose": -9, "verb_log": 0, "verb_disp": 0,
                "bounds": [0.0, 1.0], "popsize": min(s.popsize, self.config.population - N_ELITES)}
        self.es = cma.CMAEvolutionStrategy(np.clip(x0, 0.0, 1.0), sigma, opts)
        self.objective = objective

    def _rounds(self) -> list[int]:
        n = self.config.population - N_ELITES
        r = max(1, n // self.config.epscma.popsize)
        return [n // r + (1 if i < n % r else 0) for i in range(r)]

    def _place(self, X: np.ndarray, generation: int, at: int, *, replay: bool) -> np.ndarray:
        """The genomes a round simulates for its asks X (rows `at`.. of the generation's asks): X itself; a
        subclass may move them (``orbitcma`` projects their starts onto the orbit)."""
        return X

    def _generation(self, prev: Population, generation: int, rng: np.random.Generator, told=None):
        """One generation's rounds of ask and tell; with `told` (a replay), its fitness instead of simulating."""
        s = self.config.epscma
        objective = self.objective_of(generation)
        if self.es is None:
            self._start(prev, objective, s.sigma0)
        elif objective != self.objective or self.es.stop():
            self._start(prev, objective, s.sigma_restart)
        self.normal.rng = rng
        X_all, m_all, f_all, at = [], [], [], 0
        for n in self._rounds():
            U = np.asarray(self.es.ask(n), dtype=float)
            X = self._place(self.lower + U * (self.upper - self.lower), generation, at, replay=told is not None)
            if told is None:
                m = _trim(self.problem.measure(X))
                f = self.fitness(objective, m)
                m_all.append(m)
            else:
                f = np.asarray(told[at: at + n], dtype=float)
                if len(f) != n:
                    raise ValueError(f"epscma checkpoint of generation {generation} holds too few fitness values")
            at += n
            self.es.tell(list(U), [float(v) for v in f])
            X_all.append(X)
            f_all.append(f)
        self.normal.rng = None
        return np.vstack(X_all), (_concat(m_all) if m_all else None), np.concatenate(f_all)

    def next(self, prev: Population, generation: int, rng: np.random.Generator) -> Population:
        X_new, m_new, f = self._generation(prev, generation, rng)
        X = np.vstack([prev.X, X_new])
        m = _concat([prev.measures, m_new])
        born = np.concatenate([prev.born, np.full(len(X_new), generation)])
        keep = survivors(m["distance"], selected_efficiency(m, self.config.selection.energy), self.config.population)
        n = keep.size
        pop = Population(
            X=X[keep],
            measures=_take(m, keep),
            origin=np.where(born[keep] == generation, "offspring", "survivor").astype(object),
            parent_a=np.full(n, -1),
            parent_b=np.full(n, -1),
            born=born[keep],
            state={"epscma_objective": list(self.objective), "epscma_fitness": [float(v) for v in f]},
        )
        return self._select(pop)

    def restore(self, pop: Population, generation: int, history: list[Population] | None = None) -> None:
        """Replay generations 1..`generation`: the same asks from the same generators, the fitness told then."""
        if history is None or len(history) != generation + 1:
            raise ValueError("epscma resumes from every generation's population (history)")
        self.es, self.objective = None, None
        for g in range(1, generation + 1):
            state = history[g].state or {}
            if "epscma_fitness" not in state:
                raise ValueError(f"the epscma checkpoint of generation {g} holds no fitness (epscma_fitness)")
            X_new, _, _ = self._generation(history[g - 1], g, generation_rng(self.config.seed, g),
                                           told=state["epscma_fitness"])
            mine = history[g].X[history[g].born == g]
            if not all((X_new == x).all(axis=1).any() for x in mine):
                raise ValueError(f"the epscma replay of generation {g} does not give the genomes its checkpoint holds")
