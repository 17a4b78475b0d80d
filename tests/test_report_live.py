"""The report of a run in progress: read from its committed generations, written into RUN_DIR/report and
nowhere else of its folder, marked "in progress", reloading itself; `brachiate watch` rewrites it until the
run finishes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

import brachiate
from brachiate.analysis.data import load
from brachiate.analysis.report import watch, write_report

ARGS = ["--preset", "default", "--population", "12", "--generations", "6", "--seed", "3", "--quiet", "--no-report"]
#: The file operation before which the run dies: generations 0, 1 and 2 are committed (a mkdir, config.toml's
#: write and rename, two mkdirs, then four operations a generation), the fourth is not.
CRASH_AT = "18"


def tree(folder: Path, *, report: bool = True) -> dict[str, bytes | None]:
    """Every path under `folder` with its bytes; without RUN_DIR/report if not `report`."""
    return {p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*")) if report or p.relative_to(folder).parts[0] != "report"}


@pytest.fixture()
def half_run(cli, tmp_path) -> Path:
    """A run killed (BRACHIATE_CRASH_AT, a SIGKILL's stand-in) with 3 of its 6 generations committed."""
    folder = tmp_path / "half"
    r = subprocess.run([cli, "evolve", *ARGS, "--out", str(folder)], capture_output=True, text=True,
                       env={**os.environ, "BRACHIATE_CRASH_AT": CRASH_AT})
    assert r.returncode == 137, r.stderr
    state = json.loads((folder / "checkpoint" / "state.json").read_text())
    assert state["generation"] == 2 and not state["finished"]
    return folder


def test_an_interrupted_run_is_reported_from_its_committed_generations(cli, half_run):
    before = tree(half_run)
    r = subprocess.run([cli, "report", str(half_run), "--animation-seconds", "0.5", "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    page = Path(json.loads(r.stdout)["report"])
    assert page == half_run / "report" / "report.html"  # RUN_DIR/report, as for a finished run
    assert tree(half_run, report=False) == before, "the run folder was changed"
    html = page.read_text()
    assert "in progress: generation 3 of 6" in html and '<meta http-equiv="refresh"' in html
    measures = json.loads((page.parent / "best_measures.json").read_text())
    assert measures[0]["generation"] == 2
    corr = json.loads((page.parent / "correlations.json").read_text())
    assert corr["fig5"]["half"]["n"] == 3  # one point a committed generation

    run = load(half_run)
    assert run.progress == (3, 6) and sorted(set(run.individuals["generation"].tolist())) == [0, 1, 2]
    assert list(run.generations["generation"]) == [0, 1, 2] and len(run.individuals["generation"]) == 36
    # the best is the longest of the last committed generation: what best.json holds once the run ends
    last = run.generation(-1)
    assert run.best_result.distance == pytest.approx(last["distance"].max(), rel=1e-12)


def test_the_report_of_an_unfinished_run_goes_nowhere_else_in_it(cli, half_run):
    before = tree(half_run)
    r = subprocess.run([cli, "report", str(half_run), "--out", str(half_run / "checkpoint" / "report")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not finished" in r.stderr, r.stderr
    assert tree(half_run) == before


def test_watch_writes_the_report_as_generations_commit_until_the_run_ends(half_run, tmp_path):
    """The run goes on (here: resumed to its end) while watch sleeps; watch writes the finished report and
    stops, the run's folder ending as a run never watched."""
    def go_on(_):
        brachiate.resume(half_run)

    out = half_run / "report"  # the default: the run resumes with it there
    events = []
    for event, _detail in watch(half_run, animation_seconds=0.5, sleep=go_on):
        events.append(event)
        if len(events) == 1:
            assert "in progress: generation 3 of 6" in (out / "report.html").read_text()
    assert events == ["report", "report", "finished"]
    html = (out / "report.html").read_text()
    assert "in progress" not in html and 'http-equiv="refresh"' not in html
    again = write_report([half_run], tmp_path / "after", animation_seconds=0.5)
    assert again.read_bytes() == (out / "report.html").read_bytes()


def test_watch_on_a_finished_run_returns_at_once(cli, tmp_path):
    folder = tmp_path / "done"
    subprocess.run([cli, "evolve", *ARGS, "--generations", "2", "--out", str(folder)], check=True,
                   capture_output=True)
    before = tree(folder)
    # at once: one look of an hour's interval would outlast the timeout, whatever the machine's load
    r = subprocess.run([cli, "watch", str(folder), "--interval", "3600"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "finished" in r.stdout, r.stderr
    assert tree(folder) == before and not (tmp_path / "done-report").exists()


def test_watch_stops_on_ctrl_c_with_130(cli, half_run):
    p = subprocess.Popen([cli, "watch", str(half_run), "--interval", "0.2", "--animation-seconds", "0.5"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    page = half_run / "report" / "report.html"
    deadline = time.monotonic() + 180
    while not page.is_file() and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.2)
    assert page.is_file(), p.communicate()
    time.sleep(0.5)  # now in its polling sleep
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err


def test_watch_bad_input(cli, tmp_path):
    r = subprocess.run([cli, "watch", str(tmp_path / "nowhere")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "no such folder" in r.stderr
    r = subprocess.run([cli, "watch", str(tmp_path), "--interval", "0"], capture_output=True, text=True)
    assert r.returncode == 2 and "--interval" in r.stderr
