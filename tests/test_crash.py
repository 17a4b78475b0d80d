"""Crash safety of run folders (docs/evolution.md, "Crash safety").

A crash is injected before every file operation of a small run, in turn:
the run is forked, the child dies with `os._exit` right before its Nth file
operation (`BRACHIATE_CRASH_AT=N`, the stand-in for a SIGKILL), and the
folder it leaves is resumed (and, from some crash points, crashed again
during the resume) and compared, file by file and byte by byte, with the
folder of a run never stopped. Beside it, real SIGKILLs at random moments,
for the default algorithm and for each algorithm added later, real SIGINT and
SIGTERM, and two writers on one folder.
"""

from __future__ import annotations

import dataclasses
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import brachiate
from brachiate import runs, sweep
from brachiate.evolution import preset

ALGORITHMS = brachiate.evolution.registry.names()  # every algorithm, from the registry of their declarations


def tiny(algorithm: str, seed: int = 4):
    return dataclasses.replace(preset("default"), algorithm=algorithm, population=8, generations=3, seed=seed)


def tree(folder: Path) -> dict[str, bytes | None]:
    """Every file (its bytes) and folder (None) under `folder`."""
    return {p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def same_tree(a: Path, b: Path) -> None:
    ta, tb = tree(a), tree(b)
    assert ta.keys() == tb.keys(), f"files differ: {sorted(ta.keys() ^ tb.keys())}"
    for name in ta:
        assert ta[name] == tb[name], f"{name} differs"


def count_ops(work) -> int:
    runs.reset_file_ops()
    work()
    return runs._ops


def crashed(work, at: str) -> int:
    """Run `work` in a forked child that dies at file operation `at`; the child's exit status."""
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        status = 0
        try:
            os.environ["BRACHIATE_CRASH_AT"] = at
            runs.reset_file_ops()
            work()
        except BaseException:  # noqa: BLE001 - any error is a failure, reported by the status
            status = 3
        os._exit(status)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


def finish(config, folder: Path) -> None:
    """What a user does after a crash: resume, or start again if not even config.toml was written."""
    if (folder / runs.CONFIG).is_file():
        brachiate.resume(folder)
    else:
        brachiate.evolve(config, out=folder)


@pytest.mark.parametrize("algorithm", ALGORITHMS + ("paper --confirm-dt",))
def test_a_crash_before_any_file_operation_resumes_to_the_same_bytes(tmp_path, algorithm):
    name, _, flag = algorithm.partition(" ")
    config = dataclasses.replace(tiny(name), confirm_dt=flag == "--confirm-dt")  # with it: front.parquet too
    whole = tmp_path / "whole"
    total = count_ops(lambda: brachiate.evolve(config, out=whole))
    assert total > 20, total  # the run's every write, rename and removal is counted
    assert (whole / "front.parquet").is_file() == config.confirm_dt
    rng = random.Random(algorithm)
    for n in range(1, total + 1):
        folder = tmp_path / f"c{n}"
        assert crashed(lambda folder=folder: brachiate.evolve(config, out=folder), str(n)) == runs.CRASH_EXIT, n
        if n % 4 == 0 and (folder / runs.CONFIG).is_file():  # and crash the resume too, somewhere in it
            crashed(lambda folder=folder: brachiate.resume(folder), str(rng.randint(1, total)))
        finish(config, folder)
        same_tree(whole, folder)
    # a crash right after the last operation leaves a finished run
    folder = tmp_path / "after"
    assert crashed(lambda: brachiate.evolve(config, out=folder), f"after:{total}") == runs.CRASH_EXIT
    assert brachiate.evolve.__module__  # the folder is complete as it is:
    same_tree(whole, folder)
    print(f"{algorithm}: {total + 1} crash points tested")


def test_a_crash_anywhere_in_a_sweep_resumes_to_the_same_bytes(tmp_path):
    f = tmp_path / "s.toml"
    # two runs of two algorithms: every kind of a sweep's file operation (its runs' and its own table's), not 4 runs
    f.write_text('preset = "default"\npopulation = 8\ngenerations = 2\nseed = 1\n[grid]\n'
                 'algorithm = ["paper", "nsga2"]\n')
    points = sweep.read_sweep(f)
    whole = tmp_path / "whole"
    total = count_ops(lambda: sweep.run(points, whole))
    assert (whole / "sweep.parquet").is_file()
    for n in range(1, total + 1):
        folder = tmp_path / f"c{n}"
        assert crashed(lambda folder=folder: sweep.run(points, folder), str(n)) == runs.CRASH_EXIT, n
        out = sweep.run(points, folder)
        assert not out.errors, out.errors
        same_tree(whole, folder)
    print(f"sweep: {total} crash points tested")


def test_resume_removes_what_the_commit_record_does_not_name(tmp_path):
    config = tiny("paper")
    whole = tmp_path / "whole"
    brachiate.evolve(config, out=whole)
    folder = tmp_path / "run"
    # die right before the commit record of generation 1 is renamed into place: its parts are all there
    ops = tmp_path / "ops.log"
    os.environ["BRACHIATE_FILE_OPS_LOG"] = str(ops)
    try:
        count_ops(lambda: brachiate.evolve(config, out=tmp_path / "probe"))
    finally:
        del os.environ["BRACHIATE_FILE_OPS_LOG"]
    commits = [int(line.split()[0]) for line in ops.read_text().splitlines()
               if line.split()[1] == "rename" and line.endswith("checkpoint/state.json")]
    n = commits[1]  # the rename of generation 1's record
    assert crashed(lambda: brachiate.evolve(config, out=folder), str(n)) == runs.CRASH_EXIT
    state = json.loads((folder / "checkpoint/state.json").read_text())
    g = state["generation"]
    assert (folder / runs.part("populations", g + 1)).is_file(), "the next generation's files were written"
    assert list(folder.glob("checkpoint/.state.json.*.tmp")), "and its record was not renamed into place"
    brachiate.resume(folder)
    same_tree(whole, folder)


def _evolve_cmd(cli, *args):
    return [cli, "evolve", "--quiet", "--no-report", *args]


KILL_ARGS = ["--preset", "default", "--population", "30", "--generations", "120", "--seed", "2"]


def _kill_and_resume(cli, tmp_path: Path, run_args: list[str], kills_wanted: int, rng: random.Random,
                     anywhere: float) -> list:
    """SIGKILL processes that start or resume runs of `run_args`, each at a random moment, `kills_wanted` times;
    resume every folder to its end and compare it, byte for byte, with a run never stopped. A kill lands
    anywhere (start-up included) with chance `anywhere`, else in the process's work: after its first commit,
    within the next 0.4 s. Returns where each kill landed: None (start-up) or (generation, finished).

    After a kill, the next process does what a user would: resume the folder if the killed one wrote its
    config.toml, else start the run again (`--out`). Every process either is killed or ends by itself with
    status 0 (the run finished first): a resume refused would be a bug, and a loop that kept starting
    refused resumes would only end by luck, when a kill happened to land in one's start-up."""
    whole = tmp_path / "whole"
    subprocess.run(_evolve_cmd(cli, *run_args, "--out", str(whole)), check=True, capture_output=True)
    kills, folders, landed = 0, [], []
    err = tmp_path / "stderr"
    while kills < kills_wanted:
        folder = tmp_path / f"k{len(folders)}"
        folders.append(folder)
        while kills < kills_wanted:
            before = _state(folder)
            if before is not None and before.get("finished"):
                break
            started = (folder / "config.toml").is_file()
            args = ["--resume", str(folder)] if started else [*run_args, "--out", str(folder)]
            with err.open("w") as stderr:
                proc = subprocess.Popen(_evolve_cmd(cli, *args), stdout=subprocess.DEVNULL, stderr=stderr)
            try:
                if rng.random() < anywhere:
                    time.sleep(rng.uniform(0, 1.5))  # anywhere, start-up included
                else:  # somewhere in its work: after its first commit, within the next 0.4 s
                    deadline = time.monotonic() + 60
                    while _state(folder) == before and proc.poll() is None and time.monotonic() < deadline:
                        time.sleep(0.002)
                    time.sleep(rng.uniform(0, 0.4))
                proc.send_signal(signal.SIGKILL)
                proc.wait(timeout=30)
            finally:
                if proc.poll() is None:
                    proc.kill()
            assert proc.returncode in (0, -signal.SIGKILL), (args, proc.returncode, err.read_text())
            if proc.returncode == -signal.SIGKILL:
                kills += 1
                s = _state(folder)
                landed.append(None if s is None else (s["generation"], s["finished"]))
    for folder in folders:
        cmd = _evolve_cmd(cli, "--resume", str(folder)) if (folder / "config.toml").is_file() else \
            _evolve_cmd(cli, *run_args, "--out", str(folder))
        r = subprocess.run(cmd, capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        same_tree(whole, folder)
    return landed


@pytest.mark.slow
def test_sigkill_at_random_moments(cli, tmp_path):
    """Real SIGKILLs: each at a random moment of a process that starts or resumes the same run. Twelve: every file
    operation is a crash point already (injected, above); these check that a real kill lands in no gap between."""
    landed = _kill_and_resume(cli, tmp_path, KILL_ARGS, 12, random.Random(15), anywhere=0.2)
    # the rest landed in start-up (None) or after the end was committed (finished): crash points too
    assert sum(1 for s in landed if s is not None and not s[1]) >= 6, landed
    print(f"12 SIGKILLs, landed at (generation, finished): {landed}")


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ("smsemoa", "agemoea2", "moead", "epscma"))
def test_sigkill_in_the_middle_of_each_new_algorithms_run(cli, tmp_path, algorithm):
    """Real SIGKILLs of runs of each algorithm added after the first three, in their work: resumed, the run is
    the same bytes as one never stopped (the injected crash points above cover every file operation)."""
    args = ["--preset", "default", "--algorithm", algorithm, "--population", "20", "--generations", "30",
            "--seed", "3"]
    landed = _kill_and_resume(cli, tmp_path, args, 5, random.Random(algorithm), anywhere=0.0)
    assert sum(1 for s in landed if s is not None and not s[1]) >= 3, landed  # most in the middle of the run
    print(f"{algorithm}: 5 SIGKILLs, landed at (generation, finished): {landed}")


def _state(folder: Path):
    try:
        return json.loads((folder / "checkpoint/state.json").read_text())
    except (FileNotFoundError, NotADirectoryError, json.JSONDecodeError):
        return None


def test_a_signal_that_code_inside_swallowed_still_stops_the_block():
    """A library that catches everything (a Dask client's wait, say) may swallow the exception that Ctrl-C raised in
    it; the block raises it again as it ends, so that the command still stops with 130 instead of finishing."""
    before = signal.getsignal(signal.SIGINT)
    reached = False
    with pytest.raises(runs.Interrupted) as caught:
        with runs.signals_interrupt():
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(5)  # the handler raises here, at once
            except BaseException:  # noqa: BLE001 - what such a library does
                pass
            reached = True
    assert reached and caught.value.signum == signal.SIGINT and caught.value.exit_status == 130
    assert signal.getsignal(signal.SIGINT) is before
    with runs.signals_interrupt():  # no signal: nothing raised
        pass


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_sigint_and_sigterm_stop_the_run_resumably(cli, tmp_path, sig, status):
    whole = tmp_path / "whole"
    subprocess.run(_evolve_cmd(cli, *KILL_ARGS, "--out", str(whole)), check=True, capture_output=True)
    folder = tmp_path / "cut"
    proc = subprocess.Popen(_evolve_cmd(cli, *KILL_ARGS, "--out", str(folder)), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while (_state(folder) or {}).get("generation", -1) < 3 and time.monotonic() < deadline:
        time.sleep(0.002)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"brachiate evolve --resume {folder}" in lines[0], err
    assert not _state(folder)["finished"]
    r = subprocess.run(_evolve_cmd(cli, "--resume", str(folder)), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    same_tree(whole, folder)


def test_a_second_writer_is_refused_until_the_first_dies(cli, tmp_path):
    folder = tmp_path / "run"
    first = subprocess.Popen(_evolve_cmd(cli, *KILL_ARGS, "--out", str(folder)), stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while _state(folder) is None and time.monotonic() < deadline:
            time.sleep(0.005)
        for args in (["--resume", str(folder)], [*KILL_ARGS, "--out", str(folder)]):
            r = subprocess.run(_evolve_cmd(cli, *args), capture_output=True, text=True)
            assert r.returncode == 2, r.stderr
            assert r.stderr.strip() == (f"brachiate: error: {folder} is being written by another process "
                                        f"(pid {first.pid})"), r.stderr
            assert first.poll() is None, "the first writer ended before the second was tried: nothing was tested"
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    r = subprocess.run(_evolve_cmd(cli, "--resume", str(folder)), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert _state(folder)["finished"]


def test_two_starts_into_one_folder_one_wins(cli, tmp_path):
    folder = tmp_path / "same"
    procs = [subprocess.Popen(_evolve_cmd(cli, "--population", "8", "--generations", "2", "--seed", str(s),
                                          "--out", str(folder)), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for s in (1, 2)]
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    codes = sorted(c for c, _ in results)
    assert codes == [0, 2], results
    loser = next(e for c, e in results if c == 2)
    assert "being written by another process" in loser or "not empty" in loser
    winner_seed = [s for (c, _), s in zip(results, (1, 2), strict=True) if c == 0][0]
    assert f"seed = {winner_seed}" in (folder / "config.toml").read_text()


def test_damaged_folders_are_one_line_errors(cli, tmp_path):
    config = tiny("paper")
    base = tmp_path / "base"

    def cut():
        def stop(row):
            if row["generation"] == 1:
                raise KeyboardInterrupt
        with pytest.raises(KeyboardInterrupt):
            brachiate.evolve(dataclasses.replace(config, generations=4), out=base, on_generation=stop)

    cut()
    import shutil

    cases = {
        "state not a number": (lambda f: (f / "checkpoint/state.json").write_text('{"generation": 1e999}'),
                               "'generation' must be a whole number"),
        "state a folder": (lambda f: ((f / "checkpoint/state.json").unlink(), (f / "checkpoint/state.json").mkdir()),
                           "is not a file"),
        "state not JSON": (lambda f: (f / "checkpoint/state.json").write_text('{"gen'), "unreadable"),
        "parts swapped": (lambda f: _swap(f / runs.part("populations", 0), f / runs.part("populations", 1)),
                          "g000001.parquet is not the file"),  # the record names the last part, with its hash
        "earlier part replaced": (lambda f: (f / runs.part("populations", 0)).write_bytes(
            (f / runs.part("populations", 1)).read_bytes()), "is not generation 0's population"),
        "part truncated": (lambda f: (f / runs.part("populations", 1)).write_bytes(
            (f / runs.part("populations", 1)).read_bytes()[:100]), "is not the file"),
        "part missing": (lambda f: (f / runs.part("populations", 0)).unlink(), "is missing"),
        "earlier part damaged": (lambda f: (f / runs.part("populations", 0)).write_bytes(b"PAR1 no"),
                                 "not a readable Parquet table"),
        "config edited": (lambda f: (f / "config.toml").write_text(
            (f / "config.toml").read_text().replace('algorithm = "paper"', 'algorithm = "random"')),
                          "config.toml was changed after the run started"),
    }
    for name, (damage, words) in cases.items():
        folder = tmp_path / name.replace(" ", "_")
        shutil.copytree(base, folder)
        damage(folder)
        before = tree(folder)
        r = subprocess.run(_evolve_cmd(cli, "--resume", str(folder)), capture_output=True, text=True)
        assert r.returncode == 2, (name, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], (name, r.stderr)
        assert tree(folder).keys() - {".lock"} == before.keys() - {".lock"}, name  # nothing written or removed
    # a start interrupted while writing config.toml: --resume says what it is, --out takes the folder again
    folder = tmp_path / "interrupted_start"
    folder.mkdir()
    (folder / ".config.toml.abcd1234.tmp").write_text("seed = ")
    r = subprocess.run(_evolve_cmd(cli, "--resume", str(folder)), capture_output=True, text=True)
    assert r.returncode == 2 and "start it again with --out" in r.stderr and r.stderr.count("\n") == 1
    r = subprocess.run(_evolve_cmd(cli, "--population", "8", "--generations", "1", "--out", str(folder)),
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert not list(folder.glob("*.tmp"))


def _swap(a: Path, b: Path) -> None:
    da, db = a.read_bytes(), b.read_bytes()
    a.write_bytes(db)
    b.write_bytes(da)


def test_unwritable_out_paths_are_one_line_errors_and_nothing_is_written(cli, tmp_path):
    dangling = tmp_path / "link"
    dangling.symlink_to(tmp_path / "nowhere")
    cases = [
        ("/proc/brachiate-run", "cannot be created"),
        ("/sys/brachiate-run", "cannot be created"),
        (str(tmp_path / ("x" * 300)), "longer than 255 bytes"),
        (str(tmp_path / "a" / ("y" * 300) / "b"), "longer than 255 bytes"),
        (str(dangling), "symbolic link to a missing target"),
    ]
    for out, words in cases:
        r = subprocess.run(_evolve_cmd(cli, "--population", "8", "--generations", "1", "--out", out),
                           capture_output=True, text=True)
        assert r.returncode == 2, (out, r.stderr)
        assert r.stderr.count("\n") == 1 and words in r.stderr, (out, r.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link"]
    assert not (tmp_path / "nowhere").exists()


THREADS = """
import os, sys
import numpy as np, pyarrow as pa, pyarrow.parquet as pq
from brachiate import runs
def threads(): return len(os.listdir("/proc/self/task"))
data = runs.parquet_bytes(pa.table({"x": np.arange(1000.0)}))
path = os.path.join(sys.argv[1], "t.parquet")
open(path, "wb").write(data)
before = threads()
assert runs.read_table(data).equals(runs.read_table(path)) and runs.read_table(path).num_rows == 1000
ours = threads()
pq.read_table(path)
print(before, ours, threads())
"""


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in /proc")
def test_reading_a_table_starts_no_thread(tmp_path):
    """A process that exits right after reading a table must not abort: pyarrow's thread pools, started by its
    default read, could make an error's exit status 2 a SIGABRT (runs.read_table)."""
    r = subprocess.run([sys.executable, "-c", THREADS, str(tmp_path)], capture_output=True, text=True, check=True)
    before, ours, theirs = map(int, r.stdout.split())
    assert ours == before, r.stdout  # a run folder's tables are read on the calling thread
    assert theirs > ours, r.stdout  # where pyarrow's default read starts threads (else this test checks nothing)
