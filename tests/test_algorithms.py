"""The stronger optimisers: MOEA/D and ε-constraint CMA-ES restarts (epscma), the settings that
belong to each algorithm, the preset `best`, and --confirm-dt (docs/optimisers.md, Algorithms)."""

from __future__ import annotations

import dataclasses
import json
import subprocess

import numpy as np
import pyarrow.parquet as pq
import pytest

import brachiate
from brachiate.evolution import ConfigError, preset, resolve
from brachiate.evolution.algorithms import ALGORITHM_CLASSES, EpsCMAAlgorithm, Population, survivors
from brachiate.evolution.algorithms.epscma import EpsCMA
from brachiate.evolution.config import ALGORITHMS, PRESET_NAMES
from brachiate.evolution.problem import MEASURES
from brachiate.evolution.run import best_record, confirm_front
from brachiate.runs import RunFolderError
from brachiate.simulation import evaluate

from .test_fronts import STEP_ARTEFACT


def small(algorithm: str, **changes):
    return dataclasses.replace(preset("default"), algorithm=algorithm, **{"population": 20, "generations": 5,
                                                                          "seed": 3, **changes})


def test_the_registry_and_the_config_name_the_same_algorithms():
    assert tuple(ALGORITHM_CLASSES) == tuple(sorted(ALGORITHMS, key=list(ALGORITHM_CLASSES).index))
    assert set(ALGORITHM_CLASSES) == set(ALGORITHMS) and {"moead", "epscma"} <= set(ALGORITHMS)


@pytest.mark.parametrize("algorithm", ["moead", "epscma"])
def test_a_new_algorithm_runs_end_to_end_within_the_budget_and_bounds(algorithm):
    config = small(algorithm)
    run = brachiate.evolve(config)
    assert run.evaluations == 20 + 4 * 18  # the first population, then population - 2 a generation
    ind = run.individuals.to_pydict()
    assert len(ind["generation"]) == 5 * 20
    X = np.column_stack([ind[g] for g in brachiate.genome.GENE_NAMES])
    assert (X >= config.genome.lower).all() and (X <= config.genome.upper).all()
    # every row's measures are those of its genome (survivors carried, not re-evaluated wrongly)
    last = np.asarray(ind["generation"]) == 4
    m = evaluate(X[last], body=config.body, settings=config.simulation)
    assert np.array_equal(m["distance"], np.asarray(ind["distance"])[last])
    hv = run.generations.column("hypervolume_u_all").to_pylist()
    assert all(b >= a for a, b in zip(hv, hv[1:], strict=False)) and hv[-1] > 0


@pytest.mark.parametrize("algorithm", ["moead", "epscma"])
def test_a_new_algorithm_is_deterministic_whatever_numpys_global_generator(algorithm):
    np.random.seed(1)
    a = brachiate.evolve(small(algorithm))
    np.random.seed(2)
    b = brachiate.evolve(small(algorithm))
    assert a.individuals.equals(b.individuals) and a.best == b.best
    c = brachiate.evolve(small(algorithm, seed=4))
    assert not a.individuals.equals(c.individuals)


def test_epscma_keeps_the_front_of_everything_it_found():
    """Its population is the best of the last one and the new genomes: the longest brachiator never goes."""
    run = brachiate.evolve(small("epscma", generations=8))
    g = run.generations.to_pylist()
    longest = [r["max_distance"] for r in g]
    assert all(b >= a for a, b in zip(longest, longest[1:], strict=False))
    assert g[-1]["hypervolume_u"] == pytest.approx(g[-1]["hypervolume_u_all"], rel=1e-12)


def test_survivors_fill_by_rank_and_thin_the_split_front_along_distance():
    d = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 0.5])
    e = np.array([5.0, 4.0, 3.0, 2.0, 1.0, 0.1])  # 0..4 one front, 5 dominated
    assert survivors(d, e, 6).tolist() == [0, 1, 2, 3, 4, 5]
    assert survivors(d, e, 3).tolist() == [0, 2, 4]  # both ends and the middle, by distance


def test_epscma_works_on_distance_then_the_product_then_climbs_the_levels():
    config = dataclasses.replace(preset("best"), generations=13, epscma=EpsCMA(
        distance_share=1 / 6, product_share=1 / 3, levels=3, bottom=0.9, top=0.96))
    algo = EpsCMAAlgorithm(config, brachiate.BrachiationProblem())
    got = [algo.objective_of(g) for g in range(1, 13)]
    assert [k for k, _ in got] == ["distance"] * 2 + ["product"] * 4 + ["level"] * 6
    assert [v for _, v in got[6:]] == pytest.approx([0.9, 0.9, 0.93, 0.93, 0.96, 0.96])


def test_epscma_fitness_ranks_the_infeasible_below_every_feasible():
    config = dataclasses.replace(preset("best"), epscma=EpsCMA(constraint="complete"))
    algo = EpsCMAAlgorithm(config, brachiate.BrachiationProblem())
    c = config.distance_ceiling
    m = {"distance": np.array([0.95 * c, 0.95 * c, 0.5 * c, 0.96 * c]),
         "efficiency": np.array([0.1, 3.0, 100.0, np.inf]), "energy_total": np.ones(4),
         "stop_reason": np.array(["complete", "complete", "complete", "inverted"], dtype=object)}
    f = algo.fitness(("level", 0.9), m)
    assert f[1] < f[0] < 0 < f[2] < f[3]  # more efficient first; short, then incomplete, infeasible
    f = algo.fitness(("distance", 0.0), m)
    assert f[0] < f[2] and f[1] < f[0] and f[3] > f[2]  # the longer first; η breaks the tie; incomplete last
    f = algo.fitness(("product", 0.0), m)
    assert f[1] < f[0] and f[2] < f[0] and f[3] > 0  # 0.95 × 0.75 > 0.5 × 0.99 > 0.95 × 0.09; the incomplete last


def test_an_epscma_checkpoint_whose_fitness_was_changed_is_refused(tmp_path):
    config = small("epscma")

    def stop(row):
        if row["generation"] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        brachiate.evolve(config, out=tmp_path / "run", on_generation=stop)
    part = tmp_path / "run/checkpoint/populations/g000001.parquet"
    t = pq.read_table(part)
    meta = dict(t.schema.metadata)
    state = json.loads(meta[b"brachiate.algorithm_state"])
    state["epscma_fitness"] = state["epscma_fitness"][::-1]
    meta[b"brachiate.algorithm_state"] = json.dumps(state).encode()
    pq.write_table(t.replace_schema_metadata(meta), part)
    state_json = json.loads((tmp_path / "run/checkpoint/state.json").read_text())
    state_json["files"].pop("checkpoint/populations/g000001.parquet", None)  # an earlier part: not hash-named
    with pytest.raises(RunFolderError, match="does not give the genomes its checkpoint holds"):
        brachiate.resume(tmp_path / "run")


def test_moead_keeps_its_ideal_point_in_the_checkpoint(tmp_path):
    brachiate.evolve(small("moead", generations=2), out=tmp_path / "run")
    t = pq.read_table(tmp_path / "run/checkpoint/populations/g000001.parquet")
    ideal = json.loads(t.schema.metadata[b"brachiate.algorithm_state"])["moead_ideal"]
    F = -np.column_stack([t.column("distance").to_numpy() / 164.4, np.zeros(t.num_rows)])
    assert len(ideal) == 2 and ideal[0] <= F[:, 0].min()  # at least as good as every survivor


def test_the_default_checkpoint_holds_no_algorithm_state(tmp_path):
    brachiate.evolve(small("nsga2", generations=1), out=tmp_path / "run")
    t = pq.read_table(tmp_path / "run/checkpoint/populations/g000000.parquet")
    assert b"brachiate.algorithm_state" not in t.schema.metadata


# --- settings that belong to another algorithm ------------------------------------------------------------

@pytest.mark.parametrize("algorithm, assignment, section", [
    ("nsga2", "mutation.rate=0.2", "mutation"),
    ("paper", "nsga2.crossover_eta=10", "nsga2"),
    ("epscma", "selection.fronts=3", "selection"),
    ("moead", "epscma.popsize=8", "epscma"),
])
def test_a_setting_of_another_algorithm_is_refused_by_name(algorithm, assignment, section):
    with pytest.raises(ConfigError) as e:
        resolve(overrides={"algorithm": algorithm}, assignments=[assignment])
    text = str(e.value)
    assert f"[{section}] {assignment.split('.')[1].split('=')[0]}" in text and repr(algorithm) in text
    assert "is for " in text and "\n" not in text


def test_settings_every_algorithm_reads_are_accepted():
    config = resolve(overrides={"algorithm": "epscma"}, assignments=["selection.energy=total"])
    assert config.selection.energy == "total"
    assert resolve(preset_name="default", overrides={"algorithm": "nsga2"}).algorithm == "nsga2"  # preset's own
    assert resolve(overrides={"algorithm": "moead"}, assignments=["nsga2.crossover_eta=10"]).nsga2.crossover_eta == 10


def test_a_setting_of_another_algorithm_is_one_line_and_exit_2(cli, tmp_path):
    r = subprocess.run([cli, "evolve", "--algorithm", "nsga2", "--set", "mutation.rate=0.2", "--out",
                        str(tmp_path / "run")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "[mutation] rate does not belong to algorithm 'nsga2'; [mutation] is for paper" in r.stderr
    assert not (tmp_path / "run").exists()


def test_a_sweep_refuses_a_setting_of_another_algorithm_in_the_run_it_reaches(tmp_path):
    """The grid may change the algorithm per run: each run's settings are checked against its own."""
    from brachiate import sweep

    f = tmp_path / "s.toml"
    f.write_text('preset = "default"\n[mutation]\nrate = 0.2\n[grid]\nalgorithm = ["paper", "nsga2"]\n')
    with pytest.raises(ConfigError, match=r"run algorithm = nsga2\): \[mutation\] rate does not belong to "
                                          r"algorithm 'nsga2'"):
        sweep.read_sweep(f)
    f.write_text('preset = "default"\n[mutation]\nrate = 0.2\n[grid]\nseed = [0, 1]\n')
    assert [p.config.mutation.rate for p in sweep.read_sweep(f)] == [0.2, 0.2]


@pytest.mark.parametrize("algorithm", ["paper", "nsga2", "epscma"])
def test_a_runs_own_config_toml_can_be_given_again(tmp_path, algorithm):
    """config.toml holds every section, other algorithms' included, at the preset's values: not a setting of
    another algorithm, so `evolve --config RUN/config.toml` starts the same run again."""
    from brachiate.evolution.run import load_config

    config = dataclasses.replace(preset("default"), algorithm=algorithm, population=8, generations=2)
    brachiate.evolve(config, out=tmp_path / "run")
    assert resolve(config_file=tmp_path / "run" / "config.toml") == load_config(tmp_path / "run") == config


def test_an_unknown_algorithm_is_refused_with_the_allowed_ones():
    with pytest.raises(ConfigError, match="algorithm must be one of paper, .*moead, epscma, orbitcma, got 'cmaes'"):
        resolve(overrides={"algorithm": "cmaes"})


# --- the preset best -------------------------------------------------------------------------------------

def test_the_preset_best_is_orbitcma_at_the_papers_budget():
    best = preset("best")
    assert "best" in PRESET_NAMES
    assert (best.algorithm, best.population, best.generations) == ("orbitcma", 100, 53)
    assert best.epscma.distance_share == 0.2  # measured better (docs/optimisers.md, The start from the orbit)
    assert best.genome == preset("default").genome  # the default torque bound, ±1 N m
    assert best.body == preset("default").body and best.simulation == preset("default").simulation
    assert best.population + (best.generations - 1) * (best.population - 2) == 5196
    assert resolve(preset_name="best").epscma == best.epscma
    assert best.epscma.constraint == "complete"  # measured better than without (docs/optimisers.md, Algorithms)


# --- --confirm-dt -----------------------------------------------------------------------------------------

def _population(X, settings):
    m = evaluate(X, settings=settings)
    n = len(X)
    return Population(X=X, measures={k: m[k] for k in MEASURES}, origin=np.array(["random"] * n, dtype=object),
                      parent_a=np.full(n, -1), parent_b=np.full(n, -1), born=np.zeros(n, dtype=np.int64),
                      rank=np.ones(n, dtype=np.int64), in_pool=np.ones(n, dtype=bool), elite=np.zeros(n, dtype=bool))


def test_confirm_dt_marks_a_step_artefact_and_best_json_is_a_confirmed_one():
    """The test_fronts genome completes 60 swings (23 m) at 2 ms only; beside a genome that holds at dt/4
    but is shorter, the artefact is on the front, unconfirmed, and best.json is the confirmed one."""
    bounds = brachiate.genome.GenomeBounds(torque_max=2.0)
    config = dataclasses.replace(preset("default"), genome=bounds, confirm_dt=True)
    short = [0.5] + [0.0] * 24  # a passive swing: a short, step-robust brachiator
    X = np.array([STEP_ARTEFACT, short])
    pop = _population(X, config.simulation)
    assert pop.measures["swings"][0] == 60 and pop.measures["distance"][0] > pop.measures["distance"][1]
    confirmed, front = confirm_front(pop, 0, config)
    rows = front.to_pydict()
    art = rows["index"].index(0)
    assert rows["confirmed"][art] is False and rows["confirm_stop_reason"][art] == "inverted"
    assert confirmed["confirmed"].tolist() == [False, True]
    best = best_record(pop, 0, config, confirmed)
    assert best["index"] == 1 and best["confirm"]["confirmed"] is True
    assert best_record(pop, 0, config)["index"] == 0  # without the flag: the longest, as before


def test_confirm_dt_writes_front_parquet_and_leaves_the_default_run_as_it_was(tmp_path):
    plain = brachiate.evolve(small("epscma", generations=2), out=tmp_path / "plain")
    checked = brachiate.evolve(small("epscma", generations=2, confirm_dt=True), out=tmp_path / "checked")
    assert not (tmp_path / "plain/front.parquet").exists() and "confirm" not in plain.best
    assert "confirm_dt" not in (tmp_path / "plain/config.toml").read_text()
    assert "confirm_dt = true" in (tmp_path / "checked/config.toml").read_text()
    front = pq.read_table(tmp_path / "checked/front.parquet").to_pydict()
    assert front["confirm_dt"] and all(dt == 0.0005 for dt in front["confirm_dt"])
    assert checked.best["confirm"]["confirmed"] is True
    assert plain.individuals.equals(checked.individuals)
    state = json.loads((tmp_path / "checked/checkpoint/state.json").read_text())
    assert "front.parquet" in state["files"]  # committed with the end, hash-named


def test_epscma_without_cma_installed_is_a_config_error_naming_the_package(monkeypatch):
    """cma is an optional dependency: a missing one is refused when the config is made, not mid-run."""
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "cma" else real(name, *a))
    with pytest.raises(ConfigError, match="algorithm orbitcma needs the cma package"):
        preset("best")
    with pytest.raises(ConfigError, match="algorithm epscma needs the cma package"):
        dataclasses.replace(preset("default"), algorithm="epscma")
    assert preset("default").algorithm == "paper"  # the others need no cma


AGE2_CACHE = """
from brachiate.evolution.pymoo_adapter import agemoea2
agemoea2()
from pymoo.algorithms.moo import age2
import numpy as np
f = age2.AGEMOEA2Survival.pairwise_distances
f(np.random.default_rng(0).random((6, 2)), 1.5)
print(len(f.stats.cache_hits), len(f.stats.cache_misses))
"""


def test_agemoea2s_compiled_functions_come_from_numbas_cache():
    """pymoo compiles AGE-MOEA-II's numba functions without a cache, again in every process that runs it (each
    run, each resume); brachiate turns numba's cache on for them, so a second process loads them."""
    import sys

    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", AGE2_CACHE], capture_output=True, text=True, check=True)
    hits, misses = map(int, r.stdout.split())
    assert hits >= 1 and misses == 0, r.stdout
