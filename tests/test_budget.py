"""The budget's units (docs/optimisers.md, "A fair budget"): the steps of every individual, counted against a
hand count; the run's tallies of steps and distinct genomes; a run that ends on its step budget; bad budgets
refused by the installed command in one line."""

from __future__ import annotations

import dataclasses
import subprocess

import numpy as np
import pytest

import brachiate
from brachiate.evolution import preset
from brachiate.evolution.config import Budget, ConfigError, planned_simulations
from brachiate.simulation import Settings, evaluate


def small(name="default", **changes):
    return dataclasses.replace(preset(name), population=20, generations=5, seed=3, **changes)


def test_the_step_counter_against_a_hand_count():
    """Hand counts: a run that is already over at t = 0 takes no step; a first swing that never grabs takes
    swing_time_max / dt steps, whatever dt; and `evaluate`'s steps are what the problem adds up."""
    G = np.zeros((3, 25))
    G[0, :3] = [0.5, 1.6, 0.0]  # the torso beyond the vertical at t = 0: inverted at once
    G[1, :3] = [0.0, 0.0, 0.0]  # the arms together, at rest, no torque: it hangs until the swing times out
    G[2, :3] = [0.5, 0.0, 0.0]  # a passive swing that never reaches the next handhold
    for settings, timeout in ((Settings(), 2.0 / 2e-3), (Settings(dt=1e-3), 2.0 / 1e-3),
                              (Settings(swing_time_max=0.6), 0.6 / 2e-3)):
        m = evaluate(G, settings=settings)
        assert list(m["stop_reason"]) == ["inverted", "timeout", "timeout"]
        assert m["steps"].tolist() == [0, timeout, timeout]


def test_every_individual_has_its_steps_and_the_run_adds_them_up():
    """generations.parquet's distinct_evaluations are the distinct genomes among the evaluations (the two
    elites are copied, not evaluated), and its steps the steps of their simulations: a genome asked for again
    is not counted twice."""
    run = brachiate.evolve(small("paper"))  # no mutation: children equal to a parent come back
    ind = run.individuals.to_pydict()
    rows = run.generations.to_pylist()
    steps = np.asarray(ind["steps"])
    assert steps.dtype == np.int64 and (steps >= 0).all() and steps.max() > 0
    evaluated = np.asarray(ind["origin"], dtype=object) != "elite"
    gen = np.asarray(ind["generation"])
    genes = np.column_stack([ind[g] for g in brachiate.genome.GENE_NAMES])
    for row in rows:
        upto = evaluated & (gen <= row["generation"])
        _, first = np.unique(genes[upto], axis=0, return_index=True)
        assert row["distinct_evaluations"] == len(first) and row["steps"] == steps[upto][first].sum()
    assert rows[-1]["distinct_evaluations"] < rows[-1]["evaluations"]
    assert rows[-1]["steps"] < steps[evaluated].sum()  # the duplicates' steps were not counted
    # and each individual's steps are its genome's
    assert (evaluate(genes[:20])["steps"] == steps[:20]).all()


def test_a_step_budget_ends_the_run_after_the_generation_that_spends_it(tmp_path):
    base = small()
    whole = brachiate.evolve(base).generations.to_pylist()
    budget = whole[1]["steps"] + 1  # reached within generation 2
    run = brachiate.evolve(dataclasses.replace(base, budget=Budget(unit="steps", steps=budget)),
                           out=tmp_path / "run")
    rows = run.generations.to_pylist()
    assert len(rows) == 3 and rows[-1]["steps"] >= budget > rows[-2]["steps"]
    assert [r["steps"] for r in rows] == [r["steps"] for r in whole[:3]]  # the same run, cut short
    assert run.best["generation"] == 2
    assert brachiate.resume(tmp_path / "run").best == run.best  # finished: read back

    def stop_after_the_budget(row):  # killed between the generation that spends it and the end
        if row["generation"] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        brachiate.evolve(run.config, out=tmp_path / "cut", on_generation=stop_after_the_budget)
    brachiate.resume(tmp_path / "cut")
    for name in ("config.toml", "individuals.parquet", "generations.parquet", "best.json"):
        assert (tmp_path / "cut" / name).read_bytes() == (tmp_path / "run" / name).read_bytes(), name


def test_a_distinct_budget_runs_until_that_many_genomes_are_new():
    base = dataclasses.replace(small("paper"), generations=12)
    target = planned_simulations(20, 5)
    run = brachiate.evolve(dataclasses.replace(base, budget=Budget(unit="distinct", simulations=target)))
    rows = run.generations.to_pylist()
    assert rows[-1]["distinct_evaluations"] >= target > rows[-2]["distinct_evaluations"]
    assert rows[-1]["evaluations"] > target  # the duplicates were asked for, and not counted


def test_the_default_budget_leaves_config_toml_as_it_was():
    from brachiate.evolution.run import config_toml

    assert b"[budget]" not in config_toml(small())
    assert b"[budget]" in config_toml(small(budget=Budget(unit="steps", steps=10**6)))


def test_the_api_refuses_a_budget_that_contradicts_the_simulations():
    with pytest.raises(ConfigError, match="contradicts"):
        small(budget=Budget(unit="steps", steps=10, simulations=planned_simulations(20, 5)))
    with pytest.raises(ConfigError, match="contradicts"):
        small(budget=Budget(unit="steps", steps=10**6, simulations=500))
    with pytest.raises(ConfigError, match="positive integer"):
        small(budget=Budget(unit="steps"))
    with pytest.raises(ConfigError, match="changes nothing"):
        small(budget=Budget(steps=100))
    with pytest.raises(ConfigError, match="must be an integer"):
        brachiate.evolution.resolve(assignments=["budget.unit=steps", 'budget.steps="many"'])


@pytest.mark.parametrize("args, says", [
    (["--set", "budget.unit=steps", "--set", "budget.steps=-5"], "positive integer"),
    (["--set", "budget.unit=steps", "--set", "budget.steps=0"], "positive integer"),  # the boundary
    (["--set", "budget.unit=steps", "--set", "budget.steps=true"], "must be an integer"),  # a bool is no count
    (["--set", "budget.unit=steps", "--set", "budget.steps=2.5"], "must be an integer"),
    (["--set", "budget.unit=steps", "--set", "budget.steps=100", "--set", "budget.simulations=5196"], "contradicts"),
])
def test_a_bad_step_budget_is_one_line_and_exit_2(cli, tmp_path, args, says):
    r = subprocess.run([cli, "evolve", "--out", "run", *args], cwd=tmp_path, capture_output=True, text=True,
                       timeout=60, check=False)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("brachiate: error: "), r.stderr
    assert "[budget]" in r.stderr
    assert says in r.stderr
    assert not (tmp_path / "run").exists()


def test_a_run_folder_written_before_the_steps_column_resumes_and_is_read(tmp_path):
    """Its parts lack `steps` (and their summaries the tallies): they read as -1, not counted."""
    import json

    import pyarrow.parquet as pq

    from brachiate import runs
    from brachiate.analysis.data import load_run
    from brachiate.evolution.checkpoint import SUMMARY_KEY

    def stop_at_2(row):
        if row["generation"] == 2:
            raise KeyboardInterrupt

    old = tmp_path / "old"
    with pytest.raises(KeyboardInterrupt):
        brachiate.evolve(small(), out=old, on_generation=stop_at_2)
    state_path = old / runs.CHECKPOINT_STATE
    state = json.loads(state_path.read_text())
    for path in sorted((old / "checkpoint" / "populations").glob("*.parquet")):
        name = path.relative_to(old).as_posix()
        t = pq.read_table(path)
        meta = dict(t.schema.metadata)
        row = json.loads(meta[SUMMARY_KEY])
        meta[SUMMARY_KEY] = json.dumps({k: v for k, v in row.items()
                                        if k not in ("steps", "distinct_evaluations")}).encode()
        data = runs.write_parquet(path, t.drop_columns(["steps"]).replace_schema_metadata(meta))
        if name in state["files"]:
            state["files"][name] = runs.sha256(data)
    state_path.write_text(json.dumps(state))
    run = brachiate.resume(old)
    steps = np.asarray(run.individuals.column("steps"))
    gen = np.asarray(run.individuals.column("generation"))
    simulated = np.asarray(run.individuals.column("origin")) != "elite"  # an elite keeps its measures
    assert (steps[gen <= 2] == -1).all() and (steps[(gen > 2) & simulated] >= 0).all()
    assert [r["steps"] for r in run.generations.to_pylist()][:3] == [-1, -1, -1]
    assert load_run(old).individuals["steps"].shape == steps.shape


def test_the_generations_table_holds_more_steps_than_32_bits():
    import pyarrow as pa

    from brachiate.evolution.tables import generations_table

    rows = [{"generation": g, "steps": 2_148_014_795 + g, "distinct_evaluations": 5196} for g in range(2)]
    t = generations_table(rows)  # a long run of the preset best passes 2**31 steps
    assert t.column("steps").to_pylist() == [2_148_014_795, 2_148_014_796]
    assert t.schema.field("steps").type == pa.int64() and t.schema.field("generation").type == pa.int32()
