"""The study's one command (`python -m studies.study`): its plan and its dry run, on folders with no runs."""

from __future__ import annotations

import json

import pyarrow as pa
import pytest
from studies import study

from brachiate import runs


def _sweep(folder, finished):
    runs.make_dirs(folder)
    runs.write_parquet(folder / "sweep.parquet",
                       pa.Table.from_pylist([{"run": r, "status": "finished"} for r in finished]))


def test_the_plan_runs_then_studies_the_controls_first_then_the_primary_analysis_then_the_page(tmp_path):
    steps = study.plan(tmp_path, study.EXTENDED)
    kinds = [s.kind for s in steps]
    # every run step before any study step, and the page written last, after the primary analysis
    assert kinds == sorted(kinds, key=["run", "study", "primary", "write"].index)
    assert kinds[-2:] == ["primary", "write"]
    assert [(s.name, s.seeds) for s in steps if s.kind == "run"] == study.schedule(study.EXTENDED)
    studied = [(s.name, s.measure) for s in steps if s.kind == "study"]
    assert studied[0] == ("controls", "paper")  # the neutral reference of every other sweep's tests
    assert {n for n, m in studied if m == "paper"} == set(study.EXTENDED)
    assert [x for x in studied if x[1] != "paper"] == [("controls", "steady"), ("paper_arms", "steady"),
                                                       ("controls", "scaled"), ("paper_arms", "scaled"),
                                                       ("controls", "fixed_point"), ("paper_arms", "fixed_point")]
    assert not any(tmp_path.iterdir())  # planning makes nothing


def test_without_runs_only_the_sweeps_that_are_there_are_studied_and_a_matching_stamp_skips_one(tmp_path):
    _sweep(tmp_path / "controls", ["a", "b"])
    steps = study.plan(tmp_path, study.EXTENDED, run=False)
    assert [s.kind for s in steps] == ["study"] * 4 + ["primary", "write"]
    assert not any(s.note for s in steps)
    where = study.study_dir(tmp_path, "controls")
    where.mkdir()
    kept = study.stamp(tmp_path, "controls", "paper", 20_000, 300)
    (where / "stamp.json").write_text(json.dumps({**kept, "wall_s": 1.0}))
    steps = study.plan(tmp_path, study.EXTENDED, run=False)
    (first,) = [s for s in steps if s.kind == "study" and s.measure == "paper"]
    assert first.note.startswith("up to date")
    assert not study.plan(tmp_path, study.EXTENDED, run=False, restudy=True)[0].note
    _sweep(tmp_path / "controls", ["a", "b", "c"])  # a run finished since: out of date
    assert not study.plan(tmp_path, study.EXTENDED, run=False)[0].note


def test_the_dry_run_prints_the_numbered_steps_and_writes_nothing(tmp_path, capsys):
    page = (study.ROOT / "docs" / "study.md").read_bytes()
    assert study.main(["--dry-run", "--grid", "extended", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out.splitlines()
    n = len(study.plan(tmp_path, study.EXTENDED))
    assert out[0].startswith(f"python -m studies.study would take these {n} steps")
    assert len(out) == n + 1 and out[1].lstrip().startswith("1. run")
    assert "brachiate study --measure steady" in "\n".join(out)
    assert out[-1].split(". ", 1)[1].startswith("write   docs/study.md sections study-extended")
    assert not any(tmp_path.iterdir()) and (study.ROOT / "docs" / "study.md").read_bytes() == page


def test_the_trend_is_decided_by_the_sign_test_so_a_falling_neutral_control_passes_no_flat_arm():
    """The amendment: an arm whose τ are centred on 0 does not pass because the neutral control's P falls,
    as it did when the trend was tested against the neutral control (that test is kept as a secondary)."""
    import numpy as np

    from brachiate.analysis import calibration as cal
    from brachiate.analysis.claims import REGISTRY
    from brachiate.analysis.study import compare, run_test

    def rows(values):
        return [{"run": str(i), "claim": "trend", "holds": v > 0, "testable": True, "value": float(v)}
                for i, v in enumerate(values)]

    flat = rows(np.tile([-0.2, 0.2], 15) + np.linspace(-0.01, 0.01, 30))
    falling = rows(-0.5 + np.linspace(-0.1, 0.1, 30))
    rising = rows(0.3 + np.linspace(-0.1, 0.1, 30))
    assert [t.key for t in REGISTRY["trend"].tests if t.role == "primary"] == [cal.SIGN_TAU]
    fam = compare({"flat": flat, "rising": rising}, falling)
    by = {r["cell"]: r for r in fam if r["claim"] == "trend"}
    assert by["flat"]["test"] == cal.SIGN_TAU and by["flat"]["p"] > 0.5
    assert by["rising"]["p"] < 1e-6
    assert run_test(cal.BM_NEUTRAL, flat, falling) < 1e-6  # what the first-declared test said of the flat arm


def test_a_secondary_family_flips_only_between_decisions_and_against_its_own_arm(tmp_path):
    """The 10× family compares each cell with its own algorithm's primary verdict; a test that decides nothing
    on either side (flagged, untestable) is no flip, and a cell with a different verdict is."""
    import numpy as np
    from studies.study import primary

    def rows(cell, values):
        return [{"run": f"{cell}-{i}", "cell": cell, "claim": "trend", "holds": bool(v > 0), "testable": True,
                 "value": float(v)} for i, v in enumerate(values)]

    rising, flat = 0.3 + np.linspace(-0.1, 0.1, 30), np.tile([-0.2, 0.2], 15) + np.linspace(-0.01, 0.01, 30)
    for sweep, table in (("sw", rows("algorithm=a", rising) + rows("algorithm=b", flat)),
                         ("controls", rows("selection.objective=neutral", -0.5 + 0 * rising))):
        (tmp_path / sweep / "study").mkdir(parents=True)
        runs.write_parquet(tmp_path / sweep / "study" / "claims_by_run.parquet", pa.Table.from_pylist(table))
    cells = {"a at 10×": ("sw", "study", "algorithm=a"), "b at 10×": ("sw", "study", "algorithm=b")}
    family = [{"cell": "a", "claim": "trend", "verdict": "rejects the null"},
              {"cell": "b", "claim": "trend", "verdict": "rejects the null"}]
    ref = {"a at 10×": "a", "b at 10×": "b"}
    calibration = runs.read_table(primary.ROOT / "results" / "study" / "calibration" / "calibration.parquet")
    calibration = calibration.to_pylist()  # the trend's sign test is calibrated there, and not flagged
    got, _ = primary.secondary_family(tmp_path, family, calibration, cells, "10× budget", ref)
    flip = {r["cell"]: r["flip"] for r in got if r["claim"] == "trend"}
    assert flip == {"a at 10×": "same", "b at 10×": "flips"}  # each against its own arm
    assert all(r["role"] == "secondary (10× budget)" for r in got)
    family[0]["verdict"] = "test flagged: no verdict"
    got, _ = primary.secondary_family(tmp_path, family, calibration, cells, "10× budget", ref)
    assert {r["cell"]: r["flip"] for r in got if r["claim"] == "trend"}["a at 10×"] == "nothing to compare"


def test_the_confirmatory_family_reads_the_fresh_seeds_and_labels_the_seen_ones_exploratory(tmp_path):
    """Amendment 2: beats_chance_lineage decides on the confirm sweeps (Holm over their arms); the same test
    on the primary arms' runs, seen before the amendment, is beside it and says it is exploratory."""
    import numpy as np
    from studies.study import primary

    def rows(cell, values):
        return [{"run": f"{cell}-{i}", "cell": cell, "claim": "beats_chance_lineage", "holds": bool(v > 0.5),
                 "testable": bool(np.isfinite(v)), "value": float(v)} for i, v in enumerate(values)]

    high, flat = 0.7 + np.linspace(-0.1, 0.1, 30), np.tile([0.4, 0.6], 15)
    tables = {"confirm": rows("stable_rule=complete", high) + rows("stable_rule=literal", flat),
              "paper_arms": rows("stable_rule=reserve", high)}
    for sweep, table in tables.items():
        (tmp_path / sweep / "study").mkdir(parents=True)
        runs.write_parquet(tmp_path / sweep / "study" / "claims_by_run.parquet", pa.Table.from_pylist(table))
    calibration = runs.read_table(primary.ROOT / "results" / "study" / "calibration" / "calibration.parquet")
    got, lines = primary.confirm(tmp_path, calibration.to_pylist())
    conf = {r["cell"]: r for r in got if r["role"] == "confirmatory"}
    assert set(conf) == {"GA complete", "GA literal"}  # GA reserve and nsga2 not run: named, not tested
    assert conf["GA complete"]["verdict"] == "rejects the null" and conf["GA complete"]["family"] == "confirmatory"
    assert conf["GA literal"]["verdict"] == "does not reject the null"
    assert conf["GA complete"]["p_holm"] == pytest.approx(min(1.0, 2 * conf["GA complete"]["p"]))
    seen = [r for r in got if r["role"].startswith("exploratory")]
    assert [r["cell"] for r in seen] == ["GA reserve"] and seen[0]["verdict"] == "exploratory: rejects the null"
    assert any("Not run or not studied: GA reserve, nsga2." in line for line in lines)


def test_a_time_record_keeps_what_another_process_wrote_meanwhile(tmp_path):
    """Two `studies.study` processes share runs/study/times.json: one that read it before the other wrote must
    not drop the other's sweep when it records its own."""
    path = tmp_path / "times.json"
    path.write_text(json.dumps({"controls": {"wall_s": 1.0}}))
    mine = json.loads(path.read_text())  # read at this process's start
    path.write_text(json.dumps({"controls": {"wall_s": 1.0}, "other": {"wall_s": 2.0}}))  # the other process
    mine["sensitivity"] = {"wall_s": 3.0}
    merged = study.record_times(path, "sensitivity", mine["sensitivity"])
    assert json.loads(path.read_text()) == merged == {"controls": {"wall_s": 1.0}, "other": {"wall_s": 2.0},
                                                       "sensitivity": {"wall_s": 3.0}}
    assert not (tmp_path / "times.json.tmp").exists()
