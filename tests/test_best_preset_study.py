"""studies.best_preset at ten times the budget: the log of studies/best_preset/run_seeds.sh read back (only runs
that ended well, a rerun's last), the section's budget and its median-only goal, and --run-log without
--from-runs refused in one line."""

from __future__ import annotations

import json

import pytest
from studies import best_preset as bp

from brachiate.evolution import resolve

LOG = """\
seed 30 commit abc123
seed 30 command brachiate evolve --preset best --seed 30 --generations 530 --out runs/x/s30 --quiet --no-report
seed 30 start 2026-12-18T17:46:47Z load 4.37 4.04 3.14
seed 30 time: wall 1500.25 s user 1400.50 s sys 10.25 s
seed 30 end 2026-12-18T18:11:47Z rc 0 load 5.00 4.50 4.00
seed 31 start 2026-12-18T18:11:48Z load 5.00 4.50 4.00
Command exited with non-zero status 1
seed 31 time: wall 12.00 s user 11.00 s sys 0.50 s
seed 31 end 2026-12-18T18:12:00Z rc 1 load 5.00 4.50 4.00
seed 32 start 2026-12-18T18:12:01Z load 1.00 1.00 1.00
seed 32 time: wall 100.00 s user 90.00 s sys 1.00 s
seed 32 end 2026-12-18T18:13:41Z rc 0 load 2.00 2.00 2.00
seed 32 start 2026-12-18T18:13:42Z load 3.00 3.00 3.00
seed 32 time: wall 200.00 s user 180.00 s sys 2.00 s
seed 32 end 2026-12-18T18:17:02Z rc 0 load 4.00 4.00 4.00
seed 33 start 2026-12-18T18:17:03Z load 4.00 4.00 4.00
"""


def test_the_log_keeps_runs_that_ended_well_and_a_reruns_last(tmp_path):
    log = tmp_path / "log.txt"
    log.write_text(LOG)
    runs = bp.read_run_log(log)
    assert sorted(runs) == [30, 32]  # 31 failed, 33 is still going
    assert runs[30] == {"run_commit": "abc123", "run_started": "2026-12-18T17:46:47Z",
                        "run_command": "brachiate evolve --preset best --seed 30 --generations 530 --out runs/x/s30"
                                       " --quiet --no-report",
                        "load_average_start": [4.37, 4.04, 3.14], "wall_s": 1500.25, "cpu_s": 1410.75,
                        "run_ended": "2026-12-18T18:11:47Z", "load_average_end": [5.0, 4.5, 4.0]}
    assert runs[32]["wall_s"] == 200.0 and runs[32]["cpu_s"] == 182.0 and runs[32]["load_average_start"][0] == 3.0


def _run(seed: int, fraction: float) -> dict:
    return {"seed": seed, "evaluations": 51942, "distinct": 50000, "steps": 3_000_000_000, "generations": 530,
            "wall_s": 1500.0, "cpu_s": 1410.0, "load_average_start": [4.4, 4.0, 3.1], "load_average_end": [5.0, 4.5, 4],
            "hypervolume": fraction * 0.9, "hypervolume_fraction": fraction, "front": 10, "front_unconfirmed": 3,
            "longest_60": 164.0, "longest_60_eta": 1.5, "longest_60_at_2": 0.0, "best_eta_at_160": 3.9, "goal": False}


@pytest.mark.parametrize(("fractions", "reached"), [((0.88, 0.87, 0.9), False), ((1.01, 0.99, 1.02), True)])
def test_ten_times_the_budget_has_the_median_alone_for_its_goal(tmp_path, fractions, reached):
    assert bp.budget_words(resolve(preset_name="best", assignments=["generations=530"])) == \
        "10 times the paper's budget (100 × 530, 51,942 simulations)"
    assert bp.budget_words(resolve(preset_name="best")) == "the paper's budget"
    results = [_run(30 + i, f) for i, f in enumerate(fractions)]
    bp.write(tmp_path / "page", tmp_path, results, ["generations=530"], 0.9, "the command", name="tenx", goal_hv=1.0)
    data = json.loads((tmp_path / "tenx.json").read_text())
    assert data["goal_reached"] is reached and data["goal"] == "median hypervolume fraction >= 1"
    page = (tmp_path / "page.md").read_text()
    assert "at 10 times the paper's budget (100 × 530, 51,942 simulations), seeds 30-32" in page
    assert "Goal: a median hypervolume >= 100% of the reference front's" in page
    assert f"Goal reached: {'yes' if reached else 'no'}." in page
    assert "| 60-swing >= 160 m at >= 5 m/J |" in page and "| goal |" not in page
    assert "| 30 | " in page and " | 1500 | 1410 | 4.4, 5.0 |" in page and "Wall \"–\"" not in page
    # the default goal also asks every seed for the goal brachiator, which none of these has
    bp.write(tmp_path / "page", tmp_path, results, ["generations=530"], 0.9, "the command", name="tenx")
    assert json.loads((tmp_path / "tenx.json").read_text())["goal_reached"] is False


def test_a_run_log_without_runs_to_read_is_one_line(capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        bp.main(["--seeds", "30", "--run-log", str(tmp_path / "log.txt"), "--data", str(tmp_path),
                 "--out", str(tmp_path / "page")])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--run-log needs --from-runs" in err
    assert not list(tmp_path.iterdir())
