"""studies.optimisers --from-sweep: a sweep's runs read back and measured as an in-memory run is, on tiny runs.

The paper's algorithm puts every child in its population, so its individuals table is everything it simulated:
there the measure read back must be the in-memory run's to the last bit. NSGA-II keeps only the survivors, so
there the measure read back can only be worse than or equal to the archive's. A folder of another arm's runs is
one line and exit status 2, before anything is measured or written.
"""

from __future__ import annotations

import pytest
from studies import optimisers as bench
from studies.optimisers import sweep as sw

import brachiate
from brachiate.analysis.archive import Recorder

POP, GEN = 8, 3  # 8 + 2 × 6 = 20 simulations a run
COMPARED = ("hv_fraction", "igd_plus", "epsilon", "longest_complete", "best_efficiency_100", "front_size",
            "rejected_at_dt4", "evaluations", "distinct", "steps")


def _run(arm, seed, folder):
    """The run of `arm` at `seed` written to `folder`, and the same run in memory through the recorder, measured
    as studies.optimisers measures its own runs."""
    config = bench.run_config(arm, seed, POP, GEN)
    rec = Recorder()
    run = brachiate.evolve(config, out=folder, evaluator=rec)  # the folder and the recorded archive of one run
    X, m = rec.archive()
    here = bench.measure_archive(config, X, m, str(bench.FRONT), arm=arm, budget=f"{POP}x{GEN}",
                                 evaluations=run.evaluations, recorded=sum(len(x) for x in rec.X), distinct=len(X),
                                 steps=int(run.generations.column("steps")[-1].as_py()))
    return here, sw.measure_run(arm, str(folder), str(bench.FRONT))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """A sweep folder of two runs: paper seed 0, nsga2 seed 0."""
    root = tmp_path_factory.mktemp("sweep")
    out = {}
    for name, arm, seed in (("000-paper-0", "paper", 0), ("002-nsga2-0", "nsga2", 0)):
        out[name] = _run(arm, seed, root / name)
    return root, out


def test_a_run_read_back_measures_what_the_in_memory_run_measures(sweep):
    """The paper's algorithm: every genome it simulated is in its individuals table, so equal in every measure."""
    _, out = sweep
    here, there = out["000-paper-0"]
    assert there["survivors_distinct"] == here["distinct"]
    assert {k: there[k] for k in COMPARED} == {k: here[k] for k in COMPARED}
    assert there["front"] == here["front"] and here["front_size"] > 0


def test_survivors_are_a_lower_bound_on_the_archive(sweep):
    """NSGA-II: fewer distinct genomes kept than simulated, and no measure better than the archive's."""
    _, out = sweep
    here, there = out["002-nsga2-0"]
    assert there["survivors_distinct"] < here["distinct"] == there["distinct"]
    assert there["steps"] == here["steps"] and there["evaluations"] == here["evaluations"]
    assert there["hv_fraction"] <= here["hv_fraction"]
    assert there["igd_plus"] >= here["igd_plus"] and there["epsilon"] >= here["epsilon"]
    assert there["longest_complete"] <= here["longest_complete"]


def test_an_arm_takes_its_runs_and_leaves_other_algorithms_alone(sweep):
    root, _ = sweep
    runs, unfinished = sw.arm_runs("paper", root)
    assert [r.name for r, _ in runs] == ["000-paper-0"] and unfinished == 0
    assert [r.name for r, _ in sw.arm_runs("nsga2", root)[0]] == ["002-nsga2-0"]


@pytest.mark.parametrize(("arm", "said"), [
    ("default", "000-paper-0 is not a run of arm default (its config differs in mutation, preset)"),
    ("epscma", "no run of arm epscma (epscma); its runs are of nsga2, paper"),
])
def test_a_folder_of_another_arms_runs_is_one_line_and_exit_2(sweep, tmp_path, capsys, arm, said):
    root, _ = sweep
    code = bench.main(["--from-sweep", f"{arm}={root}", "--sweep-cache", str(tmp_path / "cache"),
                       "--docs", str(tmp_path / "docs"), "--results", str(tmp_path / "results")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("python -m studies.optimisers: error: --from-sweep ")
    assert said in err
    assert not (tmp_path / "results").exists() and not (tmp_path / "cache").exists()


def test_the_section_is_written_and_a_rerun_reads_the_cache(sweep, tmp_path, capsys):
    root, _ = sweep
    docs = tmp_path / "docs"
    docs.mkdir()
    begin, end = bench.markers(sw.DISJOINT_SECTION)
    (docs / "optimisers.md").write_text(f"# Optimisers\n\nbefore\n\n{begin}\nOLD\n{end}\n\nafter\n")
    args = ["--from-sweep", f"paper={root}", "--sweep-cache", str(tmp_path / "cache"), "--docs", str(docs),
            "--results", str(tmp_path / "results"), "--cache", str(tmp_path / "none"), "--workers", "1"]
    assert bench.main(args) == 0
    text = (docs / "optimisers.md").read_text()
    assert "OLD" not in text and text.startswith("# Optimisers\n\nbefore\n") and text.endswith("after\n")
    assert "### Disjoint seeds, budget 8x3 (8 × 3)" in text and "| paper (sweep) | 0 |" in text
    capsys.readouterr()
    assert bench.main(args) == 0
    assert "0 sweep run(s) measured, 1 read from" in capsys.readouterr().err
