"""The reference fronts of results/fronts/ and their tools (brachiate.analysis.fronts).

Every stored member lies within its search bounds, reproduces its stored
measures exactly and holds at dt/4; `load_front` refuses what is missing or
malformed; `confirm` rejects a genome whose result is the step's, not the
model's.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import brachiate
from brachiate import GENE_NAMES, GenomeBounds, Settings
from brachiate.analysis.archive import Recorder
from brachiate.analysis.fronts import (
    FRONT_SCHEMA,
    METADATA_KEY,
    FrontError,
    confirm,
    finer,
    load_front,
    nondominated,
    write_front,
)
from brachiate.evolution.problem import MEASURES

FRONTS = Path(__file__).resolve().parents[1] / "results" / "fronts"
NAMES = ("torque_max_1", "torque_max_2", "gibbon_torque_max_1")

#: Torques within ±2 N·m: 60 swings (23.0 m) at dt = 2 ms, but inverted in the first swing at 1 ms and at
#: 0.5 ms. Found by simulating 20 000 genomes of random_population(default_rng(5), 20000,
#: GenomeBounds(torque_max=2)) at both steps (row 16561).
STEP_ARTEFACT = [
    1.2626307278786353, 0.03711569576223983, -1.4629084283597642, -1.7654576561037976, -2.0,
    -1.5858651320909911, -1.096730785847172, -0.7684832349270414, -0.31833854575022796, 0.11600546235187342,
    0.3821449423384226, 0.6117814386379818, 0.7112227663482982, 0.9992154143608961, 1.1918566848208427,
    1.5916351472989878, 2.0, 1.706739123581765, 1.4567272952469927, 1.2510769334336522, 1.0880601356858453,
    0.8066359061381234, 0.4498387994189635, -0.08185442958252459, -0.42495104318358834,
]


@pytest.fixture(scope="module", params=NAMES)
def front(request):
    return load_front(FRONTS / f"{request.param}.parquet")


def test_the_three_fronts_are_stored():
    for name in NAMES:
        assert (FRONTS / f"{name}.parquet").is_file(), name
        assert (FRONTS / f"{name}.json").is_file(), name
    assert (FRONTS / "README.md").is_file()


def test_members_lie_within_the_search_bounds(front):
    b = GenomeBounds(torque_max=front.torque_max)
    assert front.bounds == b  # the default state bounds, the front's torque bound
    assert np.all(front.X >= b.lower) and np.all(front.X <= b.upper)
    assert front.X.shape == (len(front), 25)
    assert front.settings == Settings()  # the default step and limits


def test_members_reproduce_their_measures_exactly(front):
    m = brachiate.evaluate(front.X, body=front.body, settings=front.settings)
    for name in MEASURES:
        stored = front.columns[name]
        if name == "stop_reason":
            assert list(m[name]) == list(stored)
        else:
            np.testing.assert_array_equal(m[name], stored, err_msg=name)
    assert list(front.columns["complete"]) == list(m["stop_reason"] == "complete")


def test_members_are_non_dominated_and_confirmed(front):
    c = front.columns
    assert nondominated(c["distance"], c["efficiency"]).all()
    assert c["confirmed"].all()
    assert np.all(c["confirm_dt"] == front.settings.dt / 4)
    fine = confirm(front.X, front.body, front.settings)
    assert fine["confirmed"].all()
    for k in ("confirm_distance", "confirm_swings", "confirm_distance_rel"):
        np.testing.assert_array_equal(fine[k], c[k], err_msg=k)


def test_confirm_rejects_a_step_artefact():
    X = np.array([STEP_ARTEFACT])
    assert np.all(np.abs(X[0, 3:]) <= 2.0)  # inside the ±2 N·m bounds
    coarse = brachiate.evaluate(X)
    assert coarse["stop_reason"][0] == "complete" and coarse["swings"][0] == 60
    c = confirm(X, "paper", Settings())
    assert not c["confirmed"][0]
    assert c["confirm_stop_reason"][0] == "inverted" and c["confirm_swings"][0] == 1
    assert c["confirm_dt"][0] == 0.0005
    # and at 1 ms already (factor 2)
    assert not confirm(X, "paper", Settings(), factor=2)["confirmed"][0]


def test_confirm_accepts_a_converged_genome_and_compares_distance():
    X = np.array([_reference_in_bounds(), [0.5, 0.0, 0.0] + [0.0] * 22])
    c = confirm(X, "paper")
    assert c["confirmed"].all()
    assert c["confirm_distance_rel"][0] < 1e-6
    # a coarse result with its distance moved by 1e-5 relative is no longer confirmed
    m = brachiate.evaluate(X)
    m["distance"] = m["distance"] * np.array([1 + 1e-5, 1.0])
    assert list(confirm(X, "paper", measures=m)["confirmed"]) == [False, True]
    with pytest.raises(ValueError, match="factor"):
        finer(Settings(), 1)


def test_nondominated_with_infinite_efficiency():
    d = np.array([10.0, 20.0, 5.0, 20.0, 30.0, 1.0])
    e = np.array([1.0, math.inf, math.inf, math.inf, 0.1, 0.1])
    # (20, inf) twice: the first kept; (10, 1) and (5, inf) and (1, 0.1) dominated
    assert list(nondominated(d, e)) == [False, True, False, False, True, False]
    assert nondominated([], []).size == 0


# --- load_front on what is missing or malformed -------------------------------------------------------------


def _reference_in_bounds() -> list[float]:
    """examples/reference.json with ω0 brought inside its ±2 rad/s bound: 60 swings, 160.6 m."""
    g = json.loads((Path(__file__).resolve().parents[1] / "examples" / "reference.json").read_text())["genome"]
    g[2] = 2.0
    return g


def _small_front(tmp_path: Path) -> Path:
    X = np.array([[0.5, 0.0, 0.0] + [0.0] * 22, _reference_in_bounds()])
    m = brachiate.evaluate(X)
    c = confirm(X, "paper", measures=m)
    return write_front(tmp_path / "front.parquet", X, m, c, ["test", "test"], torque_max=2.5,
                       body=brachiate.get_body("paper"), settings=Settings(),
                       bounds=GenomeBounds(torque_max=2.5), provenance={"command": "test"})


def test_write_and_load_round_trip(tmp_path):
    f = load_front(_small_front(tmp_path))
    assert len(f) == 2 and f.torque_max == 2.5 and f.metadata["command"] == "test"
    assert list(f.columns["method"]) == ["test", "test"]
    assert f.columns["distance"][0] <= f.columns["distance"][1]  # sorted by distance


def _rewrite(path: Path, table: pa.Table) -> Path:
    pq.write_table(table, path)
    return path


@pytest.mark.parametrize(
    "damage, message",
    [
        ("missing", "no such file"),
        ("not_parquet", "not a readable parquet file"),
        ("drop_gene", "missing column.*A3"),
        ("drop_measure", "missing column.*periodicity"),
        ("drop_torque_max", "missing column.*torque_max"),
        ("wrong_type", "column swings has type int64, expected int32"),
        ("null", "column distance has 1 null"),
        ("empty", "no rows"),
        ("no_metadata", "no brachiate.front metadata"),
        ("bad_metadata", "metadata does not give a valid body"),
        ("out_of_bounds", "outside the search bounds"),
        ("not_finite", "not finite"),
        ("unknown_stop", "unknown stop reason"),
        ("unconfirmed", "not confirmed"),
        ("torque_mismatch", "torque_max must be one positive value"),
    ],
)
def test_load_front_refuses_a_malformed_file(tmp_path, damage, message):
    path = _small_front(tmp_path)
    t = pq.read_table(path)
    meta = t.schema.metadata

    def col(name, values, type_=None):
        i = t.schema.get_field_index(name)
        return t.set_column(i, pa.field(name, type_ or t.schema.field(name).type), pa.array(values, type_ or
                                                                                         t.schema.field(name).type))

    if damage == "missing":
        path = tmp_path / "nowhere.parquet"
    elif damage == "not_parquet":
        path.write_bytes(b"PAR1 this is not a parquet file")
    elif damage == "drop_gene":
        _rewrite(path, t.drop(["A3"]).replace_schema_metadata(meta))
    elif damage == "drop_measure":
        _rewrite(path, t.drop(["periodicity"]).replace_schema_metadata(meta))
    elif damage == "drop_torque_max":
        _rewrite(path, t.drop(["torque_max"]).replace_schema_metadata(meta))
    elif damage == "wrong_type":
        _rewrite(path, col("swings", t.column("swings").to_pylist(), pa.int64()).replace_schema_metadata(meta))
    elif damage == "null":
        _rewrite(path, col("distance", [None] + t.column("distance").to_pylist()[1:]).replace_schema_metadata(meta))
    elif damage == "empty":
        _rewrite(path, t.slice(0, 0).replace_schema_metadata(meta))
    elif damage == "no_metadata":
        _rewrite(path, t.replace_schema_metadata({}))
    elif damage == "bad_metadata":
        bad = json.loads(meta[METADATA_KEY])
        bad["body"]["arm_length"] = -1.0
        _rewrite(path, t.replace_schema_metadata({METADATA_KEY: json.dumps(bad).encode()}))
    elif damage == "out_of_bounds":
        _rewrite(path, col("B10", [3.0, 0.0]).replace_schema_metadata(meta))
    elif damage == "not_finite":
        _rewrite(path, col("alpha0", [math.nan, 0.5]).replace_schema_metadata(meta))
    elif damage == "unknown_stop":
        _rewrite(path, col("stop_reason", ["flew away", "complete"]).replace_schema_metadata(meta))
    elif damage == "unconfirmed":
        _rewrite(path, col("confirmed", [True, False]).replace_schema_metadata(meta))
    elif damage == "torque_mismatch":
        _rewrite(path, col("torque_max", [2.5, 1.0]).replace_schema_metadata(meta))
    with pytest.raises(FrontError, match=message) as info:
        load_front(path)
    assert str(path) in str(info.value)  # the message names the file


def test_the_schema_names_every_gene_and_measure():
    names = FRONT_SCHEMA.names
    assert names[:25] == list(GENE_NAMES)
    for m in MEASURES:
        assert m in names
    assert "torque_max" in names and "confirmed" in names


def test_each_front_is_the_non_dominated_union_of_its_parts(front):
    """The seeds' searches and every other part stored for the body within the bounds (studies.fronts,
    other_parts): an optimiser run's front, a polish, the parts of a smaller torque bound."""
    name = front.path.stem
    names = front.metadata.get("parts") or [f"{name}_seed{s}.parquet" for s in front.metadata["seeds"]]
    assert {f"{name}_seed{s}.parquet" for s in front.metadata["seeds"]} <= set(names)
    stored = {p.name for t in ("1", "2") for p in (FRONTS / "seeds").glob(f"{name.rsplit('_', 1)[0]}_{t}_*.parquet")
              if float(t) <= front.torque_max}
    assert set(names) == stored  # no stored part is left out
    parts = [load_front(FRONTS / "seeds" / n) for n in names]
    for p in parts:
        assert p.body == front.body and p.settings == front.settings and p.torque_max <= front.torque_max
    X = np.vstack([p.X for p in parts])
    d = np.concatenate([p.columns["distance"] for p in parts])
    e = np.concatenate([p.columns["efficiency"] for p in parts])
    keep = nondominated(d, e)
    assert sorted(x.tobytes() for x in X[keep]) == sorted(x.tobytes() for x in front.X)
    assert front.metadata["evaluations"] == sum(p.metadata["evaluations"] for p in parts)
    assert front.metadata["rejected_at_dt_over_4"] == sum(p.metadata["rejected_at_dt_over_4"] for p in parts)


def test_the_benchmark_prints_its_help_without_running(capsys):
    from studies import fronts

    with pytest.raises(SystemExit) as info:
        fronts.main(["--help"])
    assert info.value.code == 0
    assert "--torque-max" in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        fronts.main(["--budget", "10"])
    assert info.value.code == 2


def test_a_part_from_an_optimiser_run_is_that_runs_confirmed_front(tmp_path):
    """studies.fronts --from-run stores exactly the front studies.optimisers measures the run by."""
    from studies import fronts as bench
    from studies import optimisers

    (tmp_path / "seeds").mkdir()
    r = bench.optimiser_part("nsga2", "12x4", 3, tmp_path)
    config = optimisers.run_config("nsga2", 3, 12, 4)
    rec = Recorder()
    brachiate.evolve(config, evaluator=rec)
    X, m = rec.archive()
    front, rejected = optimisers.confirmed_front(X, m, config.body, config.simulation)
    keep = m["distance"][front] > 0  # a part keeps only brachiators that move
    assert sorted(x.tobytes() for x in X[front][keep]) == sorted(x.tobytes() for x in r["X"])
    part = load_front(tmp_path / "seeds" / "torque_max_1_nsga2_12x4_seed3.parquet")
    assert part.metadata["evaluations"] == sum(len(x) for x in rec.X) and len(part) == len(r["X"])


def test_a_polish_starts_from_the_stored_parts_and_loses_none_of_their_front(tmp_path):
    """studies.fronts --polish: CMA-ES from the merged parts' members; its part weakly dominates every
    member of the parts it started from (they are in the archive it searches), all confirmed, within bounds."""
    import shutil

    from studies import fronts as bench

    (tmp_path / "seeds").mkdir()
    name = "torque_max_1_nsga2_10x_seed1"
    for ext in ("parquet", "json"):
        shutil.copy(FRONTS / "seeds" / f"{name}.{ext}", tmp_path / "seeds" / f"{name}.{ext}")
    bench.polish_part("paper", 1.0, 500, 5, tmp_path)
    part = load_front(tmp_path / "seeds" / "torque_max_1_polish_seed5.parquet")
    start = load_front(tmp_path / "seeds" / f"{name}.parquet")
    assert part.metadata["from_parts"] == [f"{name}.parquet"]
    pd, pe = part.columns["distance"], part.columns["efficiency"]
    for d, e in zip(start.columns["distance"], start.columns["efficiency"], strict=True):
        assert ((pd >= d) & (pe >= e)).any(), (d, e)
    assert part.columns["confirmed"].all() and part.metadata["evaluations"] >= 500


def _the_old_fronts_objective(level, d, e, ceiling):
    """The fronts' objective as studies/fronts wrote it before it called the package's (kept to compare)."""
    with np.errstate(invalid="ignore"):
        u = np.where(np.isposinf(e), 1.0, e / (e + 1.0))
    if level is None:
        return -d / ceiling - 1e-3 * u
    short = level * ceiling - d
    return np.where(short <= 0, -u, 1.0 + short / ceiling)


def test_the_fronts_search_and_epscma_minimise_one_objective():
    """studies.fronts.Objective and EpsCMAAlgorithm.fitness (without the 60-swing constraint) are the same
    function of the same measures, and that function is the one the fronts were searched with."""
    import dataclasses

    from studies import fronts as bench

    from brachiate.evolution import preset
    from brachiate.evolution.algorithms import EpsCMAAlgorithm
    from brachiate.evolution.algorithms.epscma import EpsCMA

    config = dataclasses.replace(preset("best"), epscma=EpsCMA(constraint="none"))
    algo = EpsCMAAlgorithm(config, brachiate.BrachiationProblem())
    c = config.distance_ceiling
    rng = np.random.default_rng(3)
    d = np.concatenate([rng.uniform(0, c, 200), [0.0, 0.5 * c, 0.9 * c, c, 0.9 * c]])
    e = np.concatenate([rng.exponential(1.0, 200), [0.0, np.inf, 0.0, 3.0, np.inf]])
    m = {"distance": d, "efficiency": e, "energy_total": np.ones(d.size),
         "stop_reason": np.array(["complete", "inverted"] * (d.size // 2) + ["complete"], dtype=object)}
    for level in (None, 0.3, 0.9, 0.9975):
        ours = bench.Objective(level)(d, e, c)
        theirs = algo.fitness(("distance", 0.0) if level is None else ("level", level), m)
        assert np.array_equal(ours, theirs)
        assert np.array_equal(ours, _the_old_fronts_objective(level, d, e, c))


def _fake_part(out: Path, part, meta: dict, *, sidecar: bool = True) -> None:
    """A stored part as the plan reads it: a parquet file carrying only the part's metadata, and its .json."""
    (out / "seeds").mkdir(parents=True, exist_ok=True)
    path = out / "seeds" / f"{part.name}.parquet"
    table = pa.table({"x": [1.0]}).replace_schema_metadata({METADATA_KEY: json.dumps(meta).encode()})
    pq.write_table(table, path)
    if sidecar:
        path.with_suffix(".json").write_text(json.dumps({"evaluations": 1, "wall_s": 1.0}))


def test_the_regenerate_plan_knows_done_missing_interrupted_and_changed_parts(tmp_path):
    from studies.fronts.plan import Part, expected, format_plan, from_parts, plan, undeclared

    parts = (Part("search", "paper", 1.0, 1, 100), Part("search", "paper", 1.0, 2, 100),
             Part("search", "paper", 2.0, 1, 300), Part("polish", "paper", 1.0, 1, 50),
             Part("polish", "paper", 2.0, 1, 70), Part("search", "gibbon", 1.0, 1, 90),
             Part("polish", "gibbon", 1.0, 1, 40))
    done, interrupted, changed, p1, p2, g, gp = parts
    _fake_part(tmp_path, done, expected(done, parts))
    _fake_part(tmp_path, interrupted, expected(interrupted, parts), sidecar=False)
    _fake_part(tmp_path, changed, {**expected(changed, parts), "budget": 301})
    _fake_part(tmp_path, p1, expected(p1, parts))  # starts from `interrupted`, made again: changed
    _fake_part(tmp_path, g, {k: v for k, v in expected(g, parts).items() if k != "waves"})
    _fake_part(tmp_path, gp, expected(gp, parts))
    assert from_parts(p2, parts) == sorted(f"{q.name}.parquet" for q in (done, interrupted, changed, p1))
    steps = {s.part.name: s for s in plan(tmp_path, parts)}
    assert steps[done.name].state == "done" and steps[done.name].why == ""
    assert steps[interrupted.name].state == "to do" and "interrupted" in steps[interrupted.name].why
    assert steps[changed.name].state == "changed" and "budget" in steps[changed.name].why
    assert steps[p1.name].state == "changed" and interrupted.name in steps[p1.name].why
    assert steps[p2.name].state == "to do"
    assert steps[g.name].state == "done" and steps[g.name].why == "waves not recorded"
    assert steps[gp.name].state == "done"  # another body's parts are not its starts
    _fake_part(tmp_path, Part("search", "paper", 1.0, 9, 1), {})
    assert undeclared(tmp_path, parts) == ["torque_max_1_seed9.parquet"]
    text = format_plan(list(steps.values()), undeclared(tmp_path, parts))
    assert "not declared in PARTS (merged, never made): torque_max_1_seed9.parquet" in text
    assert f"4 of {len(parts)} parts to make, about {100 + 300 + 50 + 70} simulations" in text


def test_hv_by_part_and_the_one_percent_rule_on_hand_made_fronts():
    from studies.fronts.plan import hv_by_part, verdict

    c = 100.0
    a = ("a", np.array([50.0, 80.0]), np.array([2.0, 0.5]))
    b = ("b", np.array([90.0]), np.array([0.5]))  # moves the front
    dominated = ("p", np.array([40.0]), np.array([1.0]))
    rows = hv_by_part([a, b, dominated], c)
    indicators = brachiate.analysis.indicators
    hv_a = indicators.hypervolume(a[1], a[2], c)
    hv_ab = indicators.hypervolume(np.r_[a[1], b[1]], np.r_[a[2], b[2]], c)
    assert [r["part"] for r in rows] == ["a", "b", "p"] and [r["members"] for r in rows] == [2, 1, 1]
    assert rows[0]["hv"] == pytest.approx(hv_a) and rows[0]["relative"] is None
    assert rows[1]["increment"] == pytest.approx(hv_ab - hv_a) and rows[1]["relative"] > 0.01
    assert rows[2]["increment"] == pytest.approx(0.0) and rows[2]["hv"] == pytest.approx(hv_ab)
    # the last part adds nothing, but the last search (b) moved the HV by more than 1%: not yet a reference
    ok, why = verdict(rows, {"a", "b"})
    assert not ok and "`b`" in why
    assert verdict(rows, {"a"})[0] is False  # the last search is the first part: nothing has tested it
    small = ("s", np.array([91.0]), np.array([0.45]))  # a sliver beyond b: a move under 1%
    rows = hv_by_part([a, b, small], c)
    assert 0 < rows[2]["relative"] < 0.01
    assert verdict(rows, {"a", "b", "s"})[0] is True
    assert verdict(hv_by_part([a], c), {"a"})[0] is False


def test_regenerate_dry_run_plans_every_part_and_runs_none(tmp_path, capsys):
    from studies.fronts import main
    from studies.fronts.plan import PARTS

    assert main(["regenerate", "--dry-run", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"{len(PARTS)} of {len(PARTS)} parts to make, about {sum(p.budget for p in PARTS)} simulations" in out
    assert all(p.name in out for p in PARTS) and list(tmp_path.iterdir()) == []


def test_regenerate_dry_run_lists_the_short_gaits_part_of_both_paper_fronts(tmp_path, capsys):
    from studies.fronts import main
    from studies.fronts.plan import PARTS, expected

    short = [q for q in PARTS if q.kind == "short"]
    assert [q.name for q in short] == ["torque_max_1_short_seed2028"]
    assert main(["regenerate", "--dry-run", "--only", short[0].name, "--out", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[:3] == [short[0].name, "to", "do"] and lines[1].split()[3] == str(short[0].budget)
    assert lines[2].startswith("1 of 1 parts to make") and list(tmp_path.iterdir()) == []
    # a part of the ±1 and the ±2 N·m paper fronts, not the gibbon's; its own schedule, below the ladder's rungs
    assert short[0].in_front("paper", 1.0) and short[0].in_front("paper", 2.0) and not short[0].in_front("gibbon", 1.0)
    levels = [lv for w in expected(short[0])["short_waves"] for c in w["chains"] for lv in c["levels"]]
    assert levels and max(levels) < 0.15


def test_the_stored_fronts_need_no_part_made_again():
    from studies.fronts.plan import plan, undeclared

    assert [s.part.name for s in plan(FRONTS) if s.todo] == [] and undeclared(FRONTS) == []


def test_regenerate_refuses_an_unknown_only_in_one_line():
    import os
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(root / "src"), str(root)])}
    p = subprocess.run([sys.executable, "-m", "studies.fronts", "regenerate", "--only", "torque_max_3", "--dry-run"],
                       capture_output=True, text=True, env=env, cwd=root)
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.count("\n") == 1 and "error: --only 'torque_max_3'" in p.stderr and "Traceback" not in p.stderr


def test_regenerate_makes_only_the_parts_to_do_in_order_then_merges(tmp_path, monkeypatch):
    from studies.fronts import main, parts
    from studies.fronts.plan import PARTS, expected, from_parts

    for q in PARTS[:5]:  # the searches are stored: only what follows them is made
        _fake_part(tmp_path, q, expected(q))
    made, merged = [], []
    monkeypatch.setattr(parts, "search_part", lambda *a, **k: made.append(("search", a)))
    monkeypatch.setattr(parts, "optimiser_part", lambda arm, budget, seed, out: made.append((arm, budget, seed)))
    monkeypatch.setattr(parts, "polish_part", lambda body, t, budget, seed, out, args, from_parts: made.append(
        (f"{body} {t:g} polish {seed}", from_parts)))
    monkeypatch.setattr(parts, "short_part", lambda body, t, budget, seed, out: made.append(
        (f"{body} {t:g} short {seed}", budget)))
    monkeypatch.setattr(parts, "run_front", lambda body, t, budget, seeds, out, reuse: merged.append(
        (body, t, budget, tuple(seeds), reuse)))
    assert main(["regenerate", "--out", str(tmp_path)]) == 0
    assert made[0] == ("nsga2", "10x", 1)
    polishes = [q for q in PARTS[6:] if q.kind == "polish"]
    assert [m[0] for m in made[1:1 + len(polishes)]] == [f"{q.body} {q.torque_max:g} polish {q.seed}" for q in polishes]
    assert [m[1] for m in made[1:1 + len(polishes)]] == [from_parts(q) for q in polishes]
    later = [(f"{q.body} {q.torque_max:g} short {q.seed}", q.budget) if q.kind == "short"
             else (q.arm, q.budget_name, q.seed) for q in PARTS[6:] if q.kind != "polish"]
    assert made[1 + len(polishes):] == later and ("best", "10x", 7) in later
    assert merged == [("paper", 1.0, 250_000, (2026, 2027), True), ("paper", 2.0, 250_000, (2026, 2027), True),
                      ("gibbon", 1.0, 150_000, (2026,), True)]
