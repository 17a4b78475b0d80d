"""Sweeps and chunked evaluation on a real Dask cluster: a scheduler and two workers on 127.0.0.1.

Every process started here is stopped here (also when a test fails): each is
started in its own session and its whole process group is killed at teardown.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import brachiate
from brachiate.evolution import ConfigError
from brachiate.sweep import read_sweep

DASK = str(Path(sys.executable).with_name("dask"))
RUN_FILES = ("config.toml", "individuals.parquet", "generations.parquet", "best.json",
             "checkpoint/state.json")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Processes:
    """Processes started by a test, each in its own session, all killed at the end."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []

    def start(self, args, **kw) -> subprocess.Popen:
        env = dict(os.environ, NUMBA_NUM_THREADS="1", **kw.pop("env", {}))
        p = subprocess.Popen(args, start_new_session=True, env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, **kw)
        self.procs.append(p)
        return p

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            p.wait(timeout=30)


def start_cluster(procs: Processes, workers: int = 2):
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs.start([DASK, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"])
    ws = [procs.start([DASK, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                       "--name", f"w{i}", "--host", "127.0.0.1"]) for i in range(workers)]
    from distributed import Client

    deadline = time.monotonic() + 60
    while True:
        try:
            with Client(address, timeout=5, set_as_default=False) as c:
                c.wait_for_workers(workers, timeout=60)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.3)
    return address, ws


def write_sweep(path: Path, *, seeds=(0, 1), generations=3, population=20) -> Path:
    path.write_text(
        'preset = "default"\n'
        f"generations = {generations}\npopulation = {population}\n"
        f"[grid]\nseed = {list(seeds)}\narm_length = [0.92, 1.37]\n"
    )
    return path


def local_twin(cli, run: Path, out: Path) -> Path:
    """The same run by `brachiate evolve`, from the run's own config.toml."""
    subprocess.run([cli, "evolve", "--config", str(run / "config.toml"), "--out", str(out), "--quiet",
                    "--no-report"], check=True, capture_output=True)
    return out


def assert_same_run(a: Path, b: Path) -> None:
    for name in RUN_FILES:
        assert (a / name).read_bytes() == (b / name).read_bytes(), f"{a.name}: {name} differs"


def sweep_cmd(cli, sweep_file, out, *extra):
    return [cli, "sweep", str(sweep_file), "--out", str(out), "--quiet", "--no-report", *extra]


def test_sweep_file_grid_and_errors(tmp_path):
    f = write_sweep(tmp_path / "s.toml")
    points = read_sweep(f)
    assert [p.name for p in points] == ["000-seed=0-arm_length=0.92", "001-seed=0-arm_length=1.37",
                                        "002-seed=1-arm_length=0.92", "003-seed=1-arm_length=1.37"]
    assert [(p.config.seed, p.config.body.arm_length) for p in points] == [(0, 0.92), (0, 1.37), (1, 0.92),
                                                                           (1, 1.37)]
    assert all(p.config.generations == 3 and p.config.mutation.kind == "gaussian" for p in points)
    for text, words in [
        ('preset = "paper"\n', "[grid]"),
        ("[grid]\nkind = ['none']\n", "ambiguous"),
        ("[grid]\narm_lenght = [1.0]\n", "not a setting"),
        ("[grid]\nseed = []\n", "non-empty list"),
        ("[grid]\npopulation = [2]\n", "population must be >= 4"),
        ("[grid]\n'mutation.rate' = [0.1, 2.0]\n", "rate must be within"),
    ]:
        f.write_text(text)
        with pytest.raises(ConfigError) as e:
            read_sweep(f)
        assert words in str(e.value)


def test_sweep_on_a_cluster_equals_local_runs_and_survives_a_killed_worker(cli, procs, tmp_path):
    address, workers = start_cluster(procs)
    sweep_file = write_sweep(tmp_path / "s.toml", generations=8, population=60)
    out = tmp_path / "sweep"
    sweep = procs.start(sweep_cmd(cli, sweep_file, out, "--scheduler", address))
    # kill one worker (SIGKILL) while runs are in flight: as soon as some run has a checkpoint
    deadline = time.monotonic() + 120
    while not list(out.glob("*/checkpoint/state.json")):
        assert time.monotonic() < deadline, "no run started"
        assert sweep.poll() is None, "the sweep ended before a worker could be killed"
        time.sleep(0.01)
    os.killpg(workers[0].pid, signal.SIGKILL)
    assert sweep.wait(timeout=300) == 0
    table = pq.read_table(out / "sweep.parquet").to_pylist()
    assert [r["status"] for r in table] == ["finished"] * 4
    for row in table:
        run = out / row["run"]
        assert_same_run(run, local_twin(cli, run, tmp_path / "local" / row["run"]))
        final = pq.read_table(run / "generations.parquet").to_pylist()[-1]
        assert row["max_distance"] == final["max_distance"]
    # run again: nothing to do, and it says so
    r = subprocess.run(sweep_cmd(cli, sweep_file, out, "--scheduler", address), capture_output=True, text=True)
    assert r.returncode == 0 and "already finished; nothing to do" in r.stdout


def test_interrupted_sweep_completes_when_run_again(cli, procs, tmp_path):
    sweep_file = write_sweep(tmp_path / "s.toml", seeds=(0, 1, 2), generations=6, population=40)
    out = tmp_path / "sweep"
    sweep = procs.start(sweep_cmd(cli, sweep_file, out, "--local", "2"))
    deadline = time.monotonic() + 120
    while not list(out.glob("*/checkpoint/state.json")):
        assert time.monotonic() < deadline and sweep.poll() is None
        time.sleep(0.01)
    sweep.send_signal(signal.SIGINT)
    assert sweep.wait(timeout=60) == 130
    states = [json.loads(p.read_text()) for p in out.glob("*/checkpoint/state.json")]
    assert not all(s["finished"] for s in states) or len(states) < 6, "the sweep had finished: nothing tested"
    r = subprocess.run(sweep_cmd(cli, sweep_file, out, "--local", "2"), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "to resume" in r.stdout
    table = pq.read_table(out / "sweep.parquet").to_pylist()
    assert len(table) == 6 and all(row["status"] == "finished" for row in table)
    run = out / table[0]["run"]
    assert_same_run(run, local_twin(cli, run, tmp_path / "local0"))


def test_evolve_on_a_cluster_equals_local_evaluation(cli, procs, tmp_path):
    address, _ = start_cluster(procs)
    args = ["--preset", "default", "--population", "64", "--generations", "3", "--seed", "4", "--quiet",
            "--no-report"]
    subprocess.run([cli, "evolve", *args, "--out", str(tmp_path / "local")], check=True, capture_output=True)
    r = subprocess.run([cli, "evolve", *args, "--out", str(tmp_path / "dask"), "--scheduler", address,
                        "--chunk-size", "10"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert_same_run(tmp_path / "local", tmp_path / "dask")

    from distributed import Client

    from brachiate.cluster import DaskEvaluator

    X = brachiate.genome.random_population(np.random.default_rng(0), 50, brachiate.GenomeBounds())
    with Client(address, set_as_default=False) as c:
        ev = DaskEvaluator(c, chunk_size=7)
        got = ev(X, body=brachiate.get_body("paper"), settings=brachiate.Settings())
        assert ev.last_tasks == 8  # 50 rows in chunks of 7, not one task per individual
    want = brachiate.evaluate(X)
    for k in want:
        assert np.array_equal(got[k], want[k]), k


def test_a_scheduler_that_does_not_answer_is_an_error_not_a_hang(cli, tmp_path):
    sweep_file = write_sweep(tmp_path / "s.toml")
    dead = f"tcp://127.0.0.1:{free_port()}"
    # not a hang (the timeout); what bounds the refusal is tests/test_bad_input.py's
    # test_a_bad_scheduler_address_waits_only_for_the_connect_timeout, not this machine's clock
    r = subprocess.run(sweep_cmd(cli, sweep_file, tmp_path / "out", "--scheduler", dead), capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "does not answer" in r.stderr
    r = subprocess.run([cli, "evolve", "--population", "8", "--generations", "1", "--out", str(tmp_path / "e"),
                        "--scheduler", dead, "--quiet"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "does not answer" in r.stderr and r.stderr.count("\n") == 1
    assert not (tmp_path / "e").exists()


def test_local_workers_run_numba_on_the_thread_count_they_were_given(tmp_path):
    """A local cluster's worker reads NUMBA_NUM_THREADS as it was given, from its start: a worker that
    imported numba before the value arrived would run on another count and fail at its first compilation.

    The script imports brachiate at its top, as the `brachiate` command does: spawning a worker re-imports
    it, numba with it. Its own NUMBA_NUM_THREADS differs from the worker's.
    """
    script = tmp_path / "workers.py"
    script.write_text(
        "import json\n"
        "import brachiate  # noqa: F401 - numba imported here, so also in each spawned worker\n"
        "from brachiate.cluster import client\n\n"
        "def look():\n"
        "    import os\n"
        "    import numba\n"
        "    return [numba.config.NUMBA_NUM_THREADS, os.environ.get('NUMBA_NUM_THREADS')]\n\n"
        "if __name__ == '__main__':\n"
        "    import os\n"
        "    with client(local=1, threads_per_worker=1) as c:\n"
        "        seen = sorted(c.run(look).values())\n"
        "    print(json.dumps({'workers': seen, 'parent': os.environ.get('NUMBA_NUM_THREADS')}))\n"
    )
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, NUMBA_NUM_THREADS="2"))
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["workers"] == [[1, "1"]]
    assert got["parent"] == "2"  # put back in the process that started them


def write_paper_sweep(path: Path, *, population=8, generations=2) -> Path:
    path.write_text(f'preset = "paper"\npopulation = {population}\ngenerations = {generations}\n'
                    "[grid]\nseed = [950, 951]\n")
    return path


def one_line_error(r) -> str:
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stdout == "" and r.stderr.startswith("brachiate: error: ") and r.stderr.count("\n") == 1, r.stderr
    return r.stderr


def snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("change", [("population = 8", "population = 12"), ("generations = 2", "generations = 3")])
def test_a_changed_sweep_file_is_refused_when_every_run_has_finished(cli, tmp_path, change):
    """Every run finished, then the sweep file changed: refused in one line (as with a run unfinished),
    never 'nothing to do' over the old runs; nothing in the folder changes."""
    from brachiate import sweep

    f = write_paper_sweep(tmp_path / "grid.toml")
    out = tmp_path / "s"
    sweep.run(read_sweep(f), out)  # in this process: the runs finished, as a sweep leaves them
    r = subprocess.run(sweep_cmd(cli, f, out, "--local", "1"), capture_output=True, text=True)
    assert r.returncode == 0 and "nothing to do" in r.stdout, r.stderr
    before = snapshot(out)
    f.write_text(f.read_text().replace(*change))
    err = one_line_error(subprocess.run(sweep_cmd(cli, f, out, "--local", "1"), capture_output=True, text=True))
    assert "000-seed=950: holds a run with other settings than this sweep's" in err
    assert change[0].split()[0] in err  # names the setting that differs
    assert snapshot(out) == before


def test_an_open_file_limit_too_low_for_the_local_cluster_is_one_line(cli, tmp_path):
    """`ulimit -n 32` and `--local 2`: refused before any worker starts (distributed would fail deep inside
    with 'Nanny failed to start'), naming the limit and what it needs; nothing written."""
    f = write_paper_sweep(tmp_path / "grid.toml")
    out = tmp_path / "s"
    cmd = " ".join(map(shlex.quote, sweep_cmd(cli, f, out, "--local", "2")))
    err = one_line_error(subprocess.run(["sh", "-c", f"ulimit -n 32 && exec {cmd}"], capture_output=True,
                                        text=True, timeout=60))
    assert "open-file limit is 32" in err and "ulimit -n 64" in err
    assert not out.exists()


def _read_only_tmpfs_works() -> bool:
    try:
        r = subprocess.run(["unshare", "--mount", "sh", "-c", "mount -t tmpfs -o ro none /mnt"],
                           capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


def test_a_sweep_folder_that_cannot_be_written_is_one_line(cli, tmp_path):
    """`--out` where a folder cannot be made or written: one line, as `evolve` says it, nothing written.

    As root (how the tests run), a chmod 0555 folder is written anyway, so it proves nothing; what does
    stop root is a read-only file system, here a tmpfs mounted read-only in a private mount namespace
    (`unshare --mount`, where the system allows it), and a path under a file (ENOTDIR)."""
    f = write_paper_sweep(tmp_path / "grid.toml")
    a_file = tmp_path / "file"
    a_file.write_text("x")
    err = one_line_error(subprocess.run(sweep_cmd(cli, f, a_file / "s", "--local", "1"), capture_output=True,
                                        text=True))
    assert "cannot be created" in err and "not a writable folder" in err
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o555)
        err = one_line_error(subprocess.run(sweep_cmd(cli, f, locked / "s", "--local", "1"),
                                            capture_output=True, text=True))
        assert "not a writable folder" in err
    if not _read_only_tmpfs_works():
        pytest.skip("no read-only tmpfs here (unshare --mount is not permitted)")
    ro = tmp_path / "ro"
    ro.mkdir()
    for out, words in [(ro / "s", "not a writable folder"), (ro / "existing", "not writable")]:
        cmd = " ".join(map(shlex.quote, sweep_cmd(cli, f, out, "--local", "1")))
        script = (f"mount -t tmpfs none {ro} && mkdir {ro}/existing && mount -o remount,ro {ro} && exec {cmd}")
        err = one_line_error(subprocess.run(["unshare", "--mount", "sh", "-c", script], capture_output=True,
                                            text=True, timeout=60))
        assert words in err and "Errno" not in err


@pytest.mark.parametrize("value", ["0", "-1", "two", ""])
def test_a_bad_numba_thread_count_in_the_environment_is_one_line(cli, tmp_path, value):
    """NUMBA_NUM_THREADS that numba cannot use (it fails at import, or warns and ignores it): every command,
    `python -m brachiate` too, says so in one line naming the variable and the allowed values; the API
    raises an exception that says the same."""
    env = dict(os.environ, NUMBA_NUM_THREADS=value)
    f = write_paper_sweep(tmp_path / "grid.toml")
    for cmd in (sweep_cmd(cli, f, tmp_path / "s", "--local", "1"), [cli, "evolve", "--help"],
                [sys.executable, "-m", "brachiate", "--version"]):
        err = one_line_error(subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60))
        assert f"NUMBA_NUM_THREADS={value!r}" in err and "whole number >= 1" in err
    assert not (tmp_path / "s").exists()
    r = subprocess.run([sys.executable, "-c", "import brachiate"], capture_output=True, text=True, env=env)
    assert r.returncode == 1 and "EnvironmentSettingError: NUMBA_NUM_THREADS" in r.stderr


def test_run_folders_moved_into_a_sweep_folder_get_its_table_with_a_cluster_asked_for(tmp_path):
    """Every run already finished (moved in from elsewhere, or a sweep.parquet lost): a sweep run with a
    cluster starts none and still writes the table that lists them finished (it wrote none before)."""
    import shutil

    from brachiate import runs, sweep

    f = write_paper_sweep(tmp_path / "grid.toml")
    sweep.run(read_sweep(f), tmp_path / "made")
    out = tmp_path / "s"
    out.mkdir()
    for p in sweep.folder_names(read_sweep(f), tmp_path / "made"):
        shutil.copytree(tmp_path / "made" / p.name, out / p.name)

    def no_cluster():
        raise AssertionError("no run is left: no cluster may start")

    outcome = sweep.run(read_sweep(f), out, cluster=no_cluster)
    assert len(outcome.finals) == 2 and not outcome.errors
    table = runs.read_table(out / "sweep.parquet").to_pylist()
    assert [r["status"] for r in table] == ["finished", "finished"]
