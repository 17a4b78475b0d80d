"""Routes to the efficient gait family at the paper's budget, each measured against the preset `best` (orbitcma)
on the tuning seeds (docs/optimisers.md, "Routes measured against orbitcma"; results/optimisers/routes.json).

    nice -n 10 .venv/bin/python -m studies.routes --routes orbitcma,gibbon_seed --seeds 100,101,102
    nice -n 10 .venv/bin/python -m studies.routes --merge results/optimisers/routes_*.json   # write the JSON

Every route spends the paper's 5,196 simulations (100 + 52 × 98) and is measured as studies/best_preset measures
a run (`best_preset.measure_archive`: everything it simulated, the front confirmed at dt/4, its hypervolume as a
fraction of the reference front's, the best η of a confirmed 60-swing brachiator of >= 160 m), with its
simulations, distinct genomes and RK4 steps (the projection's included). The routes:

- ``orbitcma``: the preset `best` as it is (orbitcma, ``[epscma]`` constraint complete, distance_share 0.2);
- ``gibbon_seed``: the same, with half of its first population (50 genomes) taken from the gibbon body's
  reference front (results/fronts/gibbon_torque_max_1.parquet: the same 25 genes and the same bounds, so the
  map onto the paper body's genome is the identity, clipped to the bounds), evenly along its distance, the
  other half the seed's random genomes; then projected onto the orbit like every genome. Prior knowledge: that
  front cost 210,584 simulations of the other body;
- ``passive_seed``: the same, with half of its first population started at the paper body's closest approach to
  a passive (zero-torque) gait (results/periodic/periodic_results.json, ``brachiate passive``: no passive fixed
  point exists; the smallest residual, 7.8e-6, is at s = (0.397, -0.001, 1.679)), under the random genomes'
  torques times 0.1 (small torques near the passive swing), the other half the seed's random genomes;
- ``driver``, ``ipop``, ``bipop``: orbitcma's schedule (the same first population, the same objectives for the
  same numbers of simulations: the distance phase, then the four levels), but each phase run by `cma.fmin2`
  with its restarts: ``driver`` without restarts (the control: what the driver itself changes), ``ipop`` with
  up to 9 restarts, each doubling the population (``incpopsize=2``: IPOP-CMA-ES), ``bipop`` the same with
  ``bipop=True`` (BIPOP-CMA-ES: large-population restarts interleaved with small local ones). The restarts are
  cma's own (its stop criteria, its popsize rule); a phase ends when its simulations are spent (cma's
  ``termination_callback``), the asks past the budget told a value worse than any, never simulated. Each phase
  starts from the best genome simulated so far for its objective, at orbitcma's steps (0.3, then 0.05), with orbitcma's
  projection and fitness (`OrbitCMAAlgorithm.project`, `.fitness`); numpy's global generator, which BIPOP draws
  from, is seeded from the seed and the phase. At cma's own stop criteria no restart fires at this budget (a
  phase is 70-290 iterations, its criteria wait longer), so ``ipop_tol`` and ``bipop_tol`` are the same with
  cma's ``tolfun`` and ``tolfunhist`` at `TOL` (a run that has stopped improving u by 1e-3 restarts larger);
- ``period2``: orbitcma, each genome whose start has no one-swing fixed point inside the bounds projected onto a
  fixed point of the two-swing map P(P(s)) instead, where Newton finds one inside them (`project_starts` with
  ``period=2``, from its own start): a start on a period-2 orbit.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path
from unittest import mock

import numpy as np

from brachiate.analysis import indicators
from brachiate.analysis.fronts import load_front
from brachiate.evolution import resolve
from brachiate.evolution.algorithms import N_ELITES, generation_rng
from brachiate.evolution.algorithms.orbitcma import OrbitCMAAlgorithm
from brachiate.evolution.problem import BrachiationProblem
from brachiate.genome import random_population
from brachiate.return_map import project_starts
from studies import git_commit
from studies.best_preset import REFERENCE, measure, measure_archive

ROOT = Path(__file__).resolve().parents[2]
GIBBON = ROOT / "results" / "fronts" / "gibbon_torque_max_1.parquet"
DATA = ROOT / "results" / "optimisers"
ROUTES = ("orbitcma", "gibbon_seed", "passive_seed", "driver", "ipop", "bipop", "ipop_tol", "bipop_tol", "period2")
#: The tolerances (cma's ``tolfun`` and ``tolfunhist``) of the routes ``ipop_tol`` and ``bipop_tol``: a run stops,
#: and restarts larger, when its fitness (−u at a level, u = η/(η + 1 m/J)) spreads or moves less than this.
TOL = 1e-3
PASSIVE = ROOT / "results" / "periodic" / "periodic_results.json"
#: The passive seeds' torques: the random genomes' knots times this (near zero torque, near the passive gait).
PASSIVE_TORQUE = 0.1
SEED_SHARE = 0.5


def front_genomes(path: Path, n: int, bounds) -> np.ndarray:
    """`n` genomes of the front at `path`, evenly along its distance (both ends kept), clipped to `bounds`."""
    front = load_front(path)
    X = np.asarray(front.X, float)
    order = np.argsort(np.asarray(front.columns["distance"], float), kind="stable")
    pick = order[np.unique(np.round(np.linspace(0, len(order) - 1, n)).astype(int))]
    return np.clip(X[pick], bounds.lower, bounds.upper)


def passive_genomes(rng, n: int, bounds) -> np.ndarray:
    """`n` genomes started at the paper body's closest approach to a passive gait, under small random torques."""
    body = json.loads(PASSIVE.read_text())["passive"][0]
    assert body["body"]["arm_length"] == 1.37, "the first passive search is the paper body's"
    X = random_population(rng, n, bounds)
    X[:, :3] = body["smallest_residual_at"]
    X[:, 3:] *= PASSIVE_TORQUE
    return np.clip(X, bounds.lower, bounds.upper)


def seeded_first(path: Path | None, share: float):
    """`OrbitCMAAlgorithm.first` with round(share × population) of its genomes from the front at `path`, or
    near the passive gait (`passive_genomes`) where `path` is None."""

    def first(self, rng):
        from brachiate.evolution.algorithms.base import Population, _trim

        n = self.config.population
        k = int(round(share * n))
        S = front_genomes(path, k, self.config.genome) if path else passive_genomes(rng, k, self.config.genome)
        X = self.project(np.vstack([S, random_population(rng, n - len(S), self.config.genome)]))
        origin = np.array(["seeded"] * len(S) + ["random"] * (n - len(S)), dtype=object)
        pop = Population(X=X, measures=_trim(self.problem.measure(X)), origin=origin, parent_a=np.full(n, -1),
                         parent_b=np.full(n, -1), born=np.zeros(n, dtype=np.int64))
        return self._select(pop)

    return first


#: What the period-2 route's projection moved in the run being measured: genomes projected, and those moved onto
#: a one-swing and onto a two-swing fixed point.
MOVED = {"genomes": 0, "period1": 0, "period2": 0}


def project_period2(self, X: np.ndarray) -> np.ndarray:
    """`OrbitCMAAlgorithm.project`, then P(P(s)) = s for the genomes it did not move (module docstring)."""
    kw = {"body": self.config.body, "settings": self.config.simulation, "bounds": self.config.genome}
    pr = project_starts(X, **kw)
    self.problem.steps += pr.total_steps
    G = pr.genomes.copy()
    rest = np.flatnonzero(~pr.moved)
    if rest.size:
        pr2 = project_starts(X[rest], period=2, **kw)
        self.problem.steps += pr2.total_steps
        G[rest] = pr2.genomes
        MOVED["period2"] += int(pr2.moved.sum())
    MOVED["period1"] += int(pr.moved.sum())
    MOVED["genomes"] += len(X)
    return G


def run_driver(seed: int, assignments: list[str], restarts: int, bipop: bool, tol: float | None = None) -> tuple:
    """orbitcma's schedule, each phase one `cma.fmin2` with `restarts` (module docstring): (config, archive
    (X, measures), cost, the phases' restarts)."""
    import cma

    config = resolve(preset_name="best", overrides={"seed": seed}, assignments=assignments)
    problem = BrachiationProblem(body=config.body, settings=config.simulation, bounds=config.genome,
                                 energy=config.selection.energy)
    algo = OrbitCMAAlgorithm(config, problem)
    lo, hi = config.genome.lower, config.genome.upper
    t0 = time.time()
    pop = algo.first(generation_rng(config.seed, 0))
    X_all, m_all = [pop.X], [pop.measures]
    per_gen = config.population - N_ELITES
    phases: list[list] = []
    for g in range(1, config.generations):
        objective = algo.objective_of(g)
        if phases and phases[-1][0] == objective:
            phases[-1][1] += per_gen
        else:
            phases.append([objective, per_gen])
    log = []
    for k, (objective, budget) in enumerate(phases):
        left, stops, calls = [budget], [], 0

        def evaluate(U, objective=objective, left=left):
            U = np.asarray(U, float)
            n = min(len(U), left[0])
            f = np.full(len(U), 1e9)  # past the phase's budget: not simulated, worse than any
            if n:
                Xp = algo.project(lo + U[:n] * (hi - lo))
                mm = problem.measure(Xp)
                f[:n] = algo.fitness(objective, mm)
                X_all.append(Xp)
                m_all.append({key: mm[key] for key in m_all[0]})
                left[0] -= n
            return [float(v) for v in f]

        while left[0] > 0:  # a phase whose restarts stop before its budget is spent starts again, as epscma does
            X = np.vstack(X_all)
            m = {key: np.concatenate([mm[key] for mm in m_all]) for key in m_all[0]}
            x0 = np.clip((X[int(np.argmin(algo.fitness(objective, m)))] - lo) / (hi - lo), 0.0, 1.0)
            tag = (seed * 1000 + 10 * k + calls) % 2**31
            np.random.seed(tag)
            opts = {"seed": tag + 1, "verbose": -9, "verb_log": 0, "verb_disp": 0, "bounds": [0.0, 1.0],
                    "popsize": config.epscma.popsize, "termination_callback": [lambda es, left=left: left[0] <= 0]}
            if tol is not None:
                opts.update(tolfun=tol, tolfunhist=tol)
            sigma = config.epscma.sigma0 if k == 0 and calls == 0 else config.epscma.sigma_restart
            _, es = cma.fmin2(None, x0, sigma, opts, parallel_objective=evaluate, restarts=restarts,
                              incpopsize=2, bipop=bipop)
            stops += [sorted(s) for s in getattr(es, "all_stoppings", [])[1:]]
            calls += 1
        log.append({"objective": list(objective), "simulations": budget, "fmin2_calls": calls, "runs": len(stops),
                    "stops": stops})
    wall = time.time() - t0
    X = np.vstack(X_all)
    m = {key: np.concatenate([mm[key] for mm in m_all]) for key in m_all[0]}
    cost = {"evaluations": problem.evaluations, "distinct": problem.distinct, "steps": problem.steps,
            "generations": config.generations, "wall_s": round(wall, 1)}
    return config, X, m, cost, log


def measure_route(route: str, seed: int, ref_hv: float, assignments: list[str] = ()) -> dict:
    assignments = list(assignments)
    if route == "orbitcma":
        return {"route": route, **measure(seed, assignments, ref_hv)}
    if route == "gibbon_seed":
        with mock.patch.object(OrbitCMAAlgorithm, "first", seeded_first(GIBBON, SEED_SHARE)):
            return {"route": route, **measure(seed, assignments, ref_hv)}
    if route == "passive_seed":
        with mock.patch.object(OrbitCMAAlgorithm, "first", seeded_first(None, SEED_SHARE)):
            return {"route": route, **measure(seed, assignments, ref_hv)}
    if route == "period2":
        MOVED.update(genomes=0, period1=0, period2=0)
        with mock.patch.object(OrbitCMAAlgorithm, "project", project_period2):
            return {"route": route, **measure(seed, assignments, ref_hv), "moved": dict(MOVED)}
    restarts = {"driver": 0, "ipop": 9, "bipop": 9, "ipop_tol": 9, "bipop_tol": 9}[route]
    config, X, m, cost, log = run_driver(seed, assignments, restarts, route.startswith("bipop"),
                                         TOL if route.endswith("_tol") else None)
    out = measure_archive(config, X, m["distance"], m["efficiency"], m["stop_reason"], m["swings"], ref_hv)
    return {"route": route, "seed": seed, **cost, **out, "phases": log}


def label(run: dict) -> str:
    """The route of a run, with the settings it changed (``--set``)."""
    return " ".join([run["route"], *run.get("settings", [])])


def summary(runs: list[dict]) -> dict:
    by = {}
    for r in runs:
        by.setdefault(label(r), []).append(r)
    out = {}
    for route, rs in by.items():
        rs.sort(key=lambda r: r["seed"])
        out[route] = {"seeds": [r["seed"] for r in rs],
                      "hypervolume_fraction": [round(r["hypervolume_fraction"], 4) for r in rs],
                      "median_hypervolume_fraction": statistics.median(r["hypervolume_fraction"] for r in rs),
                      "best_eta_at_160": [round(r["best_eta_at_160"], 3) for r in rs],
                      "goal": [r["goal"] for r in rs],
                      "steps": [r["steps"] for r in rs], "evaluations": [r["evaluations"] for r in rs],
                      "distinct": [r["distinct"] for r in rs], "wall_s": [r["wall_s"] for r in rs]}
    return out


DOC = ROOT / "docs" / "optimisers.md"
SECTION = "routes-table"


def table(runs: list[dict]) -> str:
    """The Markdown table of docs/optimisers.md's section `SECTION`: each route against orbitcma, seed by seed."""
    summ = summary(runs)
    base = {r["seed"]: r for r in runs if label(r) == "orbitcma"}
    seeds = sorted(base)
    lines = ["| route | " + " | ".join(f"seed {s}: HV / best η ≥ 160 m [m/J]" for s in seeds)
             + " | median HV | beats orbitcma (HV, η) | RK4 steps [10^6], median | CPU [s], median |",
             "| --- | " + " | ".join("---:" for _ in seeds) + " | ---: | --- | ---: | ---: |"]
    for route in summ:
        rs = {r["seed"]: r for r in runs if label(r) == route}
        cells = [f"{rs[s]['hypervolume_fraction']:.3f} / {rs[s]['best_eta_at_160']:.2f}" if s in rs else "–"
                 for s in seeds]
        wins = ("–" if route == "orbitcma" else
                f"{sum(rs[s]['hypervolume_fraction'] > base[s]['hypervolume_fraction'] for s in seeds if s in rs)}, "
                f"{sum(rs[s]['best_eta_at_160'] > base[s]['best_eta_at_160'] for s in seeds if s in rs)} of "
                f"{sum(s in rs for s in seeds)}")
        steps = statistics.median(r["steps"] for r in rs.values()) / 1e6
        cpu = statistics.median(r["cpu_s"] for r in rs.values())
        lines.append(f"| `{route}` | " + " | ".join(cells) +
                     f" | {summ[route]['median_hypervolume_fraction']:.3f} | {wins} | {steps:.1f} | {cpu:.0f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--routes", default=",".join(ROUTES[:2]))
    p.add_argument("--seeds", default="100,101,102")
    p.add_argument("--set", dest="assignments", action="append", default=[], metavar="KEY=VALUE",
                   help="change the preset best for every route, as brachiate evolve --set does")
    p.add_argument("--out", type=Path, help="the JSON to write (default: results/optimisers/routes_<routes>.json)")
    p.add_argument("--merge", nargs="+", type=Path,
                   help="run nothing: merge these JSON files into --out and write docs/optimisers.md's table")
    a = p.parse_args(argv)
    if a.merge:
        parts = [json.loads(f.read_text()) for f in a.merge]
        runs = [r for part in parts for r in part["runs"]]
        doc = {"commands": [c for part in parts for c in part["commands"]], "summary": summary(runs), "runs": runs}
        out = a.out or DATA / "routes.json"
        out.write_text(json.dumps(doc, indent=1) + "\n")
        from brachiate.docsection import write_section

        write_section(DOC, SECTION, table(runs), missing="error")
        return 0
    routes, seeds = a.routes.split(","), [int(s) for s in a.seeds.split(",")]
    if bad := [r for r in routes if r not in ROUTES]:
        p.error(f"unknown route {bad[0]!r} (one of {', '.join(ROUTES)})")
    if clash := [s for s in seeds if 0 <= s <= 59]:
        p.error(f"seed {clash[0]} is a test seed (0-59); the routes are measured on the tuning seeds (100-102)")
    ref = load_front(REFERENCE)
    ref_hv = indicators.hypervolume(ref.columns["distance"], ref.columns["efficiency"],
                                    indicators.distance_ceiling(ref.body, ref.settings))
    command = f"python -m studies.routes --routes {a.routes} --seeds {a.seeds}" + "".join(
        f" --set {x}" for x in a.assignments)
    runs = []
    out = a.out or DATA / f"routes_{'_'.join(routes)}.json"
    for route in routes:
        for seed in seeds:
            t0, c0 = time.time(), time.process_time()
            r = measure_route(route, seed, ref_hv, a.assignments)
            r["settings"] = a.assignments
            r["measure_wall_s"], r["cpu_s"] = round(time.time() - t0, 1), round(time.process_time() - c0, 1)
            r["loadavg"] = [round(x, 2) for x in __import__("os").getloadavg()]
            r["commit"] = git_commit()
            runs.append(r)
            print(json.dumps(r), flush=True)
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps({"commands": [command], "summary": summary(runs), "runs": runs}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
