"""Evolution runs: the population rules, determinism, checkpoints and resume (docs/model.md, Evolution)."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import brachiate
from brachiate.evolution import EvolveConfig, hypervolume, load_config, preset, registry
from brachiate.evolution.algorithms import PaperAlgorithm, generation_rng
from brachiate.evolution.problem import BrachiationProblem
from brachiate.genome import GENE_NAMES

FILES = ("config.toml", "individuals.parquet", "generations.parquet", "best.json")


def small(name="default", **changes) -> EvolveConfig:
    return dataclasses.replace(preset(name), population=20, generations=5, seed=3, **changes)


def same_files(a: Path, b: Path, names=FILES) -> None:
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), f"{name} differs"


def test_elites_are_copied_not_evaluated_again_and_the_size_is_kept():
    config = small()
    problem = BrachiationProblem(body=config.body, settings=config.simulation, bounds=config.genome)
    algo = PaperAlgorithm(config, problem)
    pop = algo.first(generation_rng(config.seed, 0))
    assert problem.evaluations == 20
    for g in range(1, 4):
        chosen = np.flatnonzero(pop.elite)
        nxt = algo.next(pop, g, generation_rng(config.seed, g))
        assert problem.evaluations == 20 + 18 * g  # only the 18 children are simulated
        assert len(nxt) == 20
        assert nxt.origin[:2].tolist() == ["elite", "elite"]
        assert sorted(nxt.parent_a[:2].tolist()) == sorted(chosen.tolist())
        for row, parent in enumerate(nxt.parent_a[:2]):
            assert np.array_equal(nxt.X[row], pop.X[parent])
            for k, v in nxt.measures.items():
                assert v[row] == pop.measures[k][parent]
        # every child has two distinct parents from the pool
        a, b = nxt.parent_a[2:], nxt.parent_b[2:]
        assert np.all(pop.in_pool[a]) and np.all(pop.in_pool[b]) and np.all(a != b)
        assert nxt.measures["distance"].max() >= pop.measures["distance"].max()  # the longest is kept
        pop = nxt


def test_the_run_folder_holds_every_table(tmp_path):
    run = brachiate.evolve(small(), out=tmp_path / "run")
    folder = tmp_path / "run"
    for name in FILES + ("checkpoint/populations/g000004.parquet", "checkpoint/state.json"):
        assert (folder / name).is_file(), name
    assert sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")) == sorted(
        [*FILES, ".lock", "checkpoint", "checkpoint/populations", "checkpoint/populations/g000004.parquet",
         "checkpoint/state.json"]), "a finished folder holds exactly these"
    ind = pq.read_table(folder / "individuals.parquet")
    assert ind.num_rows == 5 * 20
    for col in ("generation", "index", *GENE_NAMES, "distance", "energy", "efficiency", "periodicity",
                "cost_of_transport", "swings", "stop_reason", "rank", "in_pool", "elite", "parent_a", "parent_b"):
        assert col in ind.column_names, col
    gen = pq.read_table(folder / "generations.parquet").to_pylist()
    assert [r["generation"] for r in gen] == list(range(5))
    assert all(0.0 <= r["hypervolume"] <= r["hypervolume_all"] <= 1.0 for r in gen)
    # the tables agree with each other and with a fresh simulation of best.json
    last = ind.filter(ind.column("generation").to_numpy() == 4).to_pydict()
    assert gen[-1]["max_distance"] == max(last["distance"])
    assert gen[-1]["complete"] == last["stop_reason"].count("complete")
    best = json.loads((folder / "best.json").read_text())
    assert best["measures"]["distance"] == max(last["distance"])
    again = brachiate.simulate(best["genome"], body=run.config.body, settings=run.config.simulation)
    assert again.distance == best["measures"]["distance"]
    state = json.loads((folder / "checkpoint/state.json").read_text())
    assert state["finished"] and state["generation"] == 4
    cfg = load_config(folder)
    assert cfg == run.config


def test_hypervolume_of_a_known_front():
    config = EvolveConfig()
    ceiling = config.distance_ceiling  # 164.4 m
    # two points: (ceiling/2, 1 m/J) and (ceiling, 0.5 m/J): 0.5 + 0.5*0.5 = 0.75 of the box
    hv = hypervolume([ceiling / 2, ceiling, 0.0], [1.0, 0.5, 0.0], config)
    assert hv == pytest.approx(0.75)
    # efficiency above the cap, +inf included, counts as the cap
    assert hypervolume([ceiling], [float("inf")], config) == pytest.approx(1.0)


@pytest.mark.parametrize("algorithm", ["paper", "nsga2", "random", "smsemoa", "agemoea2", "moead", "epscma"])
def test_resume_after_a_crash_gives_the_same_files(tmp_path, algorithm):
    config = small(algorithm=algorithm)
    brachiate.evolve(config, out=tmp_path / "whole")

    class Crash(Exception):
        pass

    def crash_at_2(row):
        if row["generation"] == 2:
            raise Crash

    with pytest.raises(Crash):
        brachiate.evolve(config, out=tmp_path / "cut", on_generation=crash_at_2)
    assert json.loads((tmp_path / "cut/checkpoint/state.json").read_text())["generation"] == 2
    assert not (tmp_path / "cut/best.json").exists()
    brachiate.resume(tmp_path / "cut")
    same_files(tmp_path / "whole", tmp_path / "cut")


def test_a_running_run_keeps_one_file_a_generation_and_writes_individuals_once(tmp_path):
    """individuals.parquet rewritten every generation would cost the square of the run's length."""
    seen = {}

    def look(row):
        g = row["generation"]
        parts = sorted(p.name for p in (tmp_path / "run/checkpoint/populations").glob("*.parquet"))
        seen[g] = (parts, (tmp_path / "run/individuals.parquet").exists())
        part = pq.read_table(tmp_path / f"run/checkpoint/populations/g{g:06d}.parquet")
        assert part.num_rows == 20 and json.loads(part.schema.metadata[b"brachiate.summary"]) == row

    run = brachiate.evolve(small(), out=tmp_path / "run", on_generation=look)
    assert seen[2] == (["g000000.parquet", "g000001.parquet", "g000002.parquet"], False)
    assert sorted(p.name for p in (tmp_path / "run/checkpoint/populations").iterdir()) == ["g000004.parquet"]
    assert pq.read_table(tmp_path / "run/individuals.parquet").equals(run.individuals)


@pytest.mark.parametrize("with_parts", [False, True])
def test_resume_reads_a_folder_of_brachiate_0_1(tmp_path, with_parts):
    """brachiate 0.1 kept checkpoint/population.parquet and a state.json without a format or hashes; before
    that, individuals.parquet was rewritten each generation instead of one part a generation."""
    import pyarrow as pa

    config = small()
    brachiate.evolve(config, out=tmp_path / "whole")

    def crash_at_2(row):
        if row["generation"] == 2:
            raise KeyboardInterrupt

    old = tmp_path / "old"
    with pytest.raises(KeyboardInterrupt):
        brachiate.evolve(config, out=old, on_generation=crash_at_2)
    cp = old / "checkpoint"
    state = json.loads((cp / "state.json").read_text())
    (cp / "state.json").write_text(json.dumps({k: state[k] for k in
                                               ("generation", "generations", "evaluations", "finished", "next_rng")}))
    parts = sorted((cp / "populations").glob("*.parquet"))
    tables = [pq.read_table(p) for p in parts]
    rows = [json.loads(t.schema.metadata[b"brachiate.summary"]) for t in tables]
    tables = [t.replace_schema_metadata(None) for t in tables]
    pq.write_table(tables[-1], cp / "population.parquet")
    pq.write_table(pa.Table.from_pylist(rows), old / "generations.parquet")
    if with_parts:
        (cp / "individuals").mkdir()
        for p, t in zip(parts, tables, strict=True):
            pq.write_table(t, cp / "individuals" / p.name)
    else:
        pq.write_table(pa.concat_tables(tables), old / "individuals.parquet", compression="zstd")
    for p in parts:
        p.unlink()
    (cp / "populations").rmdir()
    brachiate.resume(old)
    same_files(tmp_path / "whole", old)
    assert not (cp / "population.parquet").exists() and not (cp / "individuals").exists()
    assert json.loads((cp / "state.json").read_text())["format"] == 2


def test_resuming_a_run_stopped_while_clearing_its_parts_clears_them(tmp_path):
    brachiate.evolve(small(), out=tmp_path / "run")
    before = (tmp_path / "run/individuals.parquet").read_bytes()
    leftover = tmp_path / "run/checkpoint/populations/g000003.parquet"
    leftover.write_bytes(b"half")
    brachiate.resume(tmp_path / "run")
    assert not leftover.exists()
    assert (tmp_path / "run/individuals.parquet").read_bytes() == before


#: orbitcma is resumed after a real kill in tests/test_orbit.py (its Newton projection makes a run slow).
@pytest.mark.parametrize("algorithm", [name for name in registry.names() if name != "orbitcma"])
def test_resuming_a_finished_run_changes_nothing(tmp_path, algorithm):
    run = brachiate.evolve(small(algorithm=algorithm), out=tmp_path / "run")
    before = {p: p.read_bytes() for p in (tmp_path / "run").rglob("*") if p.is_file()}
    again = brachiate.resume(tmp_path / "run")
    after = {p: p.read_bytes() for p in (tmp_path / "run").rglob("*") if p.is_file()}
    assert before == after  # best.json too: nsga2's swings stay an integer
    assert again.best == run.best and again.individuals.equals(run.individuals)
    assert isinstance(run.best["measures"]["swings"], int)


def test_algorithms_start_from_the_same_first_generation():
    firsts = []
    for algorithm in ("paper", "nsga2", "random", "smsemoa", "agemoea2"):
        run = brachiate.evolve(dataclasses.replace(small(algorithm=algorithm), generations=1))
        t = run.individuals.to_pydict()
        firsts.append(sorted(zip(*[t[g] for g in GENE_NAMES], strict=True)))
    assert firsts[0] == firsts[1] == firsts[2]


def _evolve_cmd(cli, *args):
    return [cli, "evolve", "--quiet", "--no-report", *args]


def test_same_seed_same_bytes_whatever_the_threads(cli, tmp_path):
    outs = []
    for threads in ("1", "2"):
        out = tmp_path / f"t{threads}"
        env = dict(os.environ, NUMBA_NUM_THREADS=threads)
        subprocess.run(
            _evolve_cmd(cli, "--preset", "default", "--population", "24", "--generations", "4", "--seed", "5",
                        "--out", str(out)), check=True, env=env, capture_output=True,
        )
        outs.append(out)
    same_files(*outs)
    other = tmp_path / "seed6"
    subprocess.run(_evolve_cmd(cli, "--preset", "default", "--population", "24", "--generations", "4",
                               "--seed", "6", "--out", str(other)), check=True, capture_output=True)
    assert (other / "individuals.parquet").read_bytes() != (outs[0] / "individuals.parquet").read_bytes()


@pytest.mark.slow
def test_sigkill_in_the_middle_of_a_generation_then_resume(cli, tmp_path):
    """Really kill the process (SIGKILL) while it runs, resume it, and compare with an uninterrupted run."""
    args = ["--preset", "default", "--population", "60", "--generations", "14", "--seed", "2"]
    whole = tmp_path / "whole"
    subprocess.run(_evolve_cmd(cli, *args, "--out", str(whole)), check=True, capture_output=True)
    cut = tmp_path / "cut"
    proc = subprocess.Popen(_evolve_cmd(cli, *args, "--out", str(cut)), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    state = cut / "checkpoint" / "state.json"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            try:
                if json.loads(state.read_text())["generation"] >= 3:
                    break
            except (FileNotFoundError, json.JSONDecodeError):
                pass  # not written yet (a rename is atomic: never half a file)
            time.sleep(0.002)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    killed_at = json.loads(state.read_text())
    assert not killed_at["finished"], "the run ended before it was killed: nothing was tested"
    assert not (cut / "best.json").exists()
    r = subprocess.run(_evolve_cmd(cli, "--resume", str(cut)), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    same_files(whole, cut)
    assert not list(cut.rglob("*.tmp")), "a temporary file was left behind"


def test_any_pymoo_algorithm_runs_on_the_problem():
    """`BrachiationProblem` is a plain pymoo Problem: pymoo's own loop drives it, measures ride along."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.optimize import minimize

    problem = brachiate.BrachiationProblem()
    res = minimize(problem, NSGA2(pop_size=12), ("n_gen", 3), seed=1)
    X = res.pop.get("X")
    assert X.shape == (12, 25)
    assert np.all(X >= problem.xl) and np.all(X <= problem.xu)
    m = brachiate.evaluate(X)
    assert np.array_equal(res.pop.get("distance"), m["distance"])
    assert np.array_equal(res.pop.get("F")[:, 0], -m["distance"])
    assert problem.evaluations == res.algorithm.evaluator.n_eval


def test_the_archive_front_keeps_the_hypervolume_of_everything():
    from brachiate.evolution.run import archive_front

    config = EvolveConfig()
    rng = np.random.default_rng(11)
    archive = np.zeros((0, 2))
    d_all, e_all = [], []
    for _ in range(6):
        d = rng.choice([0.0, 1.0, 5.0, 40.0, 90.0], size=30) * rng.random(30)
        e = rng.random(30) * rng.choice([0.1, 1.0, 3.0], size=30)
        archive = archive_front(archive, d, e)
        d_all.append(d)
        e_all.append(e)
        assert hypervolume(archive[:, 0], archive[:, 1], config) == pytest.approx(
            hypervolume(np.concatenate(d_all), np.concatenate(e_all), config), rel=1e-12)
    # in any order, the same front in the same order
    again = archive_front(np.zeros((0, 2)), np.concatenate(d_all)[::-1], np.concatenate(e_all)[::-1])
    assert np.array_equal(again, archive)


def _digest(table) -> str:
    """A digest of a table's values (not of its file's bytes, which carry the pyarrow version)."""
    import hashlib

    h = hashlib.sha256()
    for name in table.column_names:
        h.update(name.encode())
        h.update(repr(table.column(name).to_pylist()).encode())
    return h.hexdigest()


#: individuals.parquet of small("default", algorithm=...) runs as brachiate 0.1 wrote them (before the
#: selection readings were settings): the defaults must go on giving exactly these.
GOLDEN = {  # computed with be4e0ba, the last commit before the readings
    "paper": "5d6ec64e3dae8f5017d6d345492bbe1042a4b45a064fbe021ac2181e7379fae9",
    "nsga2": "ada9d97b94930de138e30cb8d6db96fe157fb5b456ee3d8f9ce1f3f6788e243f",
    "random": "adb72d6b9ac984481a138ef6c85a4eb8af02296a07bd6c243f34fca164544688",
}


@pytest.mark.parametrize("algorithm", ["paper", "nsga2", "random"])
def test_the_default_readings_give_the_runs_of_before(algorithm):
    run = brachiate.evolve(small(algorithm=algorithm))
    assert _digest(run.individuals.drop_columns(["steps"])) == GOLDEN[algorithm]  # the columns of before


@pytest.mark.parametrize("changes", [
    {"stable_rule": "complete"}, {"stable_rule": "reserve", "reserve_share": 0.5}, {"stable_rule": "none"},
    {"parents": "tournament", "tournament_size": 3}, {"energy": "total"},
])
def test_every_reading_runs_and_is_diagnosed(changes):
    base = small()
    config = dataclasses.replace(base, selection=dataclasses.replace(base.selection, **changes))
    run = brachiate.evolve(config)
    gen = run.generations.to_pylist()
    for row in gen:
        assert 0 <= row["pool_beyond_fronts"] <= row["pool_size"] <= 20
        assert 1 <= row["distinct_genomes"] <= 20 and row["collapsed"] in (0, 1)
        assert 0 <= row["children_of_stable"] <= 18
    assert gen[0]["children_of_stable"] == 0
    if changes.get("stable_rule") == "none":  # the fronts alone (in this small run the literal rule, too,
        assert all(r["pool_beyond_fronts"] == 0 for r in gen)  # happens to add nobody)
    else:
        assert not run.individuals.equals(brachiate.evolve(base).individuals), "the reading changed nothing"
    if changes.get("stable_rule") == "reserve":
        assert all(r["children_of_stable"] >= 9
                   for r, prev in zip(gen[1:], gen[:-1], strict=True) if prev["complete"] > 0)


@pytest.mark.parametrize("algorithm", ["smsemoa", "agemoea2"])
def test_the_hypervolume_methods_see_bounded_objectives(algorithm):
    """SMS-EMOA's contributions and AGE-MOEA-II's normalisation must not see 1e6 m/J for +inf."""
    from brachiate.evolution.run import _problem

    config = small(algorithm=algorithm)
    p = _problem(config)
    F = p.objectives({"distance": np.array([0.0, 80.0, 1.0]), "efficiency": np.array([0.0, 1.0, np.inf]),
                      "energy_total": np.ones(3)})
    assert np.all((-F >= 0) & (-F <= 1))
    assert -F[2, 1] == 1.0 and -F[1, 1] == 0.5 and -F[1, 0] == pytest.approx(80.0 / config.distance_ceiling)
    run = brachiate.evolve(config)
    assert run.evaluations == 20 + 4 * 18 and run.best["measures"]["distance"] > 0
    again = brachiate.evolve(config)
    assert again.individuals.equals(run.individuals)  # deterministic


def test_hypervolume_u_does_not_saturate_where_the_known_front_lies():
    from brachiate.evolution.run import hypervolume_u

    config = small()
    c = config.distance_ceiling
    assert hypervolume_u([c / 2], [1.0], config) == pytest.approx(0.25)
    assert hypervolume_u([c], [float("inf")], config) == pytest.approx(1.0)
    # 1 and 5 m/J count the same under the old cap; here 5 m/J is worth more
    assert hypervolume([c], [1.0], config) == hypervolume([c], [5.0], config)
    assert hypervolume_u([c], [5.0], config) == pytest.approx(5 / 6)
    assert hypervolume_u([c], [5.0], config) > hypervolume_u([c], [1.0], config)


def test_a_runs_columns_go_to_and_from_arrow_as_pyarrow_converts_them():
    """runs.arrow_array and runs.numpy_array build from buffers what pa.array and to_numpy give (pyarrow's own
    conversions import pandas first): the same arrays, offsets and chunks included, and pyarrow's own conversion
    (its nulls, its errors) for anything else."""
    import pyarrow as pa

    from brachiate import runs

    rng = np.random.default_rng(5)
    cases = [(rng.normal(size=11), pa.float64()), (np.array([np.nan, np.inf, -0.0]), pa.float64()),
             (rng.integers(-9, 9, size=13), pa.int32()), (rng.integers(0, 9, size=7), pa.int64()),
             ([3, 4, 5], pa.int32()), ([2.0, 7.0], pa.int32()), (rng.random(19) < 0.5, pa.bool_()),
             (np.zeros(0), pa.float64()), (np.zeros(0, bool), pa.bool_()), (["", "complete", "ü"], pa.string()),
             ([1.5, None], pa.float64()), (["a", None], pa.string())]
    for values, t in cases:
        ours = runs.arrow_array(values, t)
        theirs = pa.array(values, type=t)
        assert ours.type == t and ours.null_count == theirs.null_count, (values, t)
        assert runs.parquet_bytes(pa.table({"c": ours})) == runs.parquet_bytes(pa.table({"c": theirs})), (values, t)
        whole = pa.chunked_array([ours, ours[1:], ours[:0], ours[2:5]], type=t)
        for column in (whole, pa.chunked_array([ours[1:]], type=t), pa.chunked_array([], type=t)):
            got, want = runs.numpy_array(column), column.to_numpy()
            assert got.dtype == want.dtype and np.array_equal(got, want, equal_nan=got.dtype.kind == "f"), (values, t)
    for values in (np.array([2.5]), [2**40], np.array([2**40])):  # a value the type cannot hold: pyarrow's error
        with pytest.raises(pa.ArrowInvalid):
            pa.array(values, type=pa.int32())
        with pytest.raises(pa.ArrowInvalid):
            runs.arrow_array(values, pa.int32())


def test_a_run_writes_and_resumes_without_importing_pandas(tmp_path):
    """pandas (installed with the study's statsmodels) is slow to import (docs/testing.md): a process that
    writes and reads a run's tables never imports it."""
    script = ("import sys, dataclasses, brachiate\nfrom brachiate.evolution import preset\n"
              "c = dataclasses.replace(preset('default'), algorithm='nsga2', population=6, generations=2)\n"
              "brachiate.evolve(c, out=sys.argv[1])\n"
              "brachiate.resume(sys.argv[1], generations=3)\n"
              "from brachiate.analysis.data import load_run\nload_run(sys.argv[1])\n"
              "print('pandas' in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", script, str(tmp_path / "run")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[-1] == "False", "a run's tables imported pandas"
