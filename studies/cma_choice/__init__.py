"""The measurements behind the choice of the CMA-ES method and of the preset best (docs/optimisers.md, Algorithms).

    nice -n 10 .venv/bin/python -m studies.cma_choice                       # every arm, seeds 1,2,3
    nice -n 10 .venv/bin/python -m studies.cma_choice --arms nsga2,comocma --seeds 1

One run per arm and seed at the paper's budget (100 × 53, 5196 simulations, the `default` preset's body,
bounds and first population), in memory; printed as one JSON line each: ``hv_u``, the hypervolume of
everything the run simulated on the normalised square (`brachiate.evolution.hv`, on `normalise`; the reference
front's is 0.800), the longest 60-swing distance and the best efficiency of the 60-swing brachiators of
at least 160 m. Not confirmed at dt/4 (studies/best_preset is). The arms:

- ``nsga2``, and ``epscma`` with the `[epscma]` settings of ARMS;
- ``comocma``: COMO-CMA-ES (`comocma`, not a dependency of brachiate: ``pip install comocma``), the
  `Sofomore` of 8 CMA-ES kernels started at the 8 longest genomes of the first population, step 0.2 of
  the unit cube, reference point (0, 0) of the normalised square; the kernels draw from the run's own
  generator, and numpy's global one (which comocma also draws from) is seeded with the seed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

import brachiate
from brachiate.evolution import preset
from brachiate.evolution.algorithms import generation_rng
from brachiate.evolution.algorithms.epscma import EpsCMA
from brachiate.evolution.hv import hypervolume, normalise
from brachiate.genome import random_population

BUDGET = 5196
#: The epscma arms: their [epscma] settings.
ARMS = {
    "epscma": {},
    "epscma-complete": {"constraint": "complete"},
    "epscma-p100": {"distance_share": 0.0, "product_share": 1.0},
    "epscma-p50l50c": {"distance_share": 0.0, "product_share": 0.5, "levels": 3, "bottom": 0.95, "top": 0.985,
                       "constraint": "complete"},
    "epscma-c-s10": {"constraint": "complete", "sigma_restart": 0.1},
    "epscma-c-s02": {"constraint": "complete", "sigma_restart": 0.02},
    "epscma-c-d65": {"constraint": "complete", "distance_share": 0.65, "levels": 3, "bottom": 0.95},
    "epscma-c-l1-975": {"constraint": "complete", "levels": 1, "bottom": 0.975, "top": 0.975, "distance_share": 0.4},
    "epscma-c-l2-p10": {"constraint": "complete", "levels": 2, "bottom": 0.96, "top": 0.98, "distance_share": 0.4,
                        "popsize": 10},
}


def summary(arm: str, seed: int, d, e, stop, evaluations: int, wall: float, config) -> dict:
    complete = np.asarray(stop, dtype=object) == "complete"
    long = complete & (d >= 160.0)
    hv_u = hypervolume(normalise(d, e, config.distance_ceiling))
    return {"arm": arm, "seed": seed, "hv_u": hv_u, "evals": evaluations,
            "longest60": float(d[complete].max()) if complete.any() else 0.0,
            "best_eff_160": float(e[long].max()) if long.any() else 0.0, "wall": round(wall)}


def run_evolve(arm: str, seed: int) -> dict:
    base = preset("default")
    config = (dataclasses.replace(base, algorithm="nsga2", seed=seed) if arm == "nsga2" else
              dataclasses.replace(base, algorithm="epscma", epscma=EpsCMA(**ARMS[arm]), seed=seed))
    t = time.time()
    run = brachiate.evolve(config)
    ind = run.individuals.to_pydict()
    return summary(arm, seed, np.asarray(ind["distance"]), np.asarray(ind["efficiency"]), ind["stop_reason"],
                   run.evaluations, time.time() - t, config)


def run_comocma(seed: int, kernels: int = 8) -> dict:
    import comocma

    config = preset("default")
    lo, hi, ceiling = config.genome.lower, config.genome.upper, config.distance_ceiling
    rng = np.random.default_rng(seed)
    np.random.seed(seed)  # comocma draws from numpy's global generator besides the kernels' randn
    t = time.time()
    X0 = random_population(generation_rng(seed, 0), config.population, config.genome)  # the runs' first population
    m0 = brachiate.evaluate(X0)
    parts = [m0]
    U0 = (X0 - lo) / (hi - lo)
    starts = [np.clip(U0[i], 0.0, 1.0) for i in np.argsort(-m0["distance"])[:kernels]]
    opts = {"seed": np.nan, "randn": lambda *shape: rng.standard_normal(shape), "verbose": -9, "verb_log": 0,
            "bounds": [0.0, 1.0]}
    moes = comocma.Sofomore(comocma.get_cmas(starts, 0.2, opts), reference_point=[1.0, 1.0])
    evaluations = len(X0)
    while True:
        U = np.asarray(moes.ask("all"))
        if evaluations + len(U) > BUDGET:
            break  # a whole iteration or none: tell needs every kernel's offspring
        m = brachiate.evaluate(lo + np.clip(U, 0.0, 1.0) * (hi - lo))
        moes.tell(list(U), (1.0 - normalise(m["distance"], m["efficiency"], ceiling)).tolist())
        parts.append(m)
        evaluations += len(U)
    d = np.concatenate([p["distance"] for p in parts])
    e = np.concatenate([p["efficiency"] for p in parts])
    stop = np.concatenate([p["stop_reason"] for p in parts])
    return summary(f"comocma-k{kernels}", seed, d, e, stop, evaluations, time.time() - t, config)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--arms", default=",".join(["nsga2", "comocma", *ARMS]), help="comma-separated arms")
    p.add_argument("--seeds", default="1,2,3", help="comma-separated seeds")
    a = p.parse_args(argv)
    for arm in a.arms.split(","):
        if arm not in ARMS and arm not in ("nsga2", "comocma"):
            p.error(f"unknown arm {arm!r}; one of nsga2, comocma, {', '.join(ARMS)}")
        for seed in (int(s) for s in a.seeds.split(",")):
            print(json.dumps(run_comocma(seed) if arm == "comocma" else run_evolve(arm, seed)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
