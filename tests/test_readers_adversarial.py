"""Run folders as a hostile user treats them, through the installed command: files changed by hand, folders
shared read-only, a full disk, tight resource limits, and outputs aimed at a run's own files.

Every case is one line on stderr naming the problem, exit status 2, and nothing lost: the readers (report,
animate, watch, study, simulate and export of a run's best.json) check every file the commit record names
(`runs.open_run`), need only read access, and a full disk leaves a folder that resumes to the same bytes.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import shutil
import signal
import subprocess
import threading
from pathlib import Path

import pyarrow as pa
import pytest

from brachiate import runs

RUN_ARGS = ("--population", "8", "--generations", "3", "--quiet", "--no-report")


def brachiate(cli: str, *args: str, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([cli, *args], capture_output=True, text=True, timeout=timeout, **kw)


def one_line_error(r: subprocess.CompletedProcess, *words: str) -> str:
    """The one line of a refused command (exit status 2, nothing on stdout), checked to hold `words`."""
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("brachiate: error: "), r.stderr
    assert r.stdout == "", r.stdout
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def tree(folder: Path) -> dict[str, bytes | None]:
    return {p.relative_to(folder).as_posix(): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


@pytest.fixture(scope="module")
def finished(cli, tmp_path_factory) -> Path:
    """A finished run of 8 brachiators over 3 generations, by the command (the bytes the others must match)."""
    folder = tmp_path_factory.mktemp("readers") / "r1"
    r = brachiate(cli, "evolve", *RUN_ARGS, "--out", str(folder))
    assert r.returncode == 0, r.stderr
    return folder


def _sweep_of(run: Path, folder: Path) -> Path:
    """A sweep folder of one finished run (a copy of `run`), as `brachiate sweep` leaves it for `study`."""
    folder.mkdir()
    shutil.copytree(run, folder / "s0")
    runs.write_parquet(folder / "sweep.parquet", pa.Table.from_pylist(
        [{"run": "s0", "status": "finished", "error": None, "grid.seed": "0"}]))
    return folder


# --- the committed hashes -------------------------------------------------------------------------------


def test_every_reader_refuses_a_run_whose_committed_files_were_changed(cli, finished, tmp_path):
    """A finished run with arm_length changed in config.toml, or one gene changed in best.json, reported 0.48 m
    instead of its distance: every reader now names the changed file, exit status 2, and writes nothing."""
    edited = tmp_path / "config_edited"
    shutil.copytree(finished, edited)
    text = (edited / runs.CONFIG).read_text()
    assert "arm_length = " in text
    (edited / runs.CONFIG).write_text("\n".join("arm_length = 0.5" if line.startswith("arm_length = ") else line
                                                for line in text.splitlines()) + "\n")
    gene = tmp_path / "gene_edited"
    shutil.copytree(finished, gene)
    best = json.loads((gene / runs.BEST).read_text())
    best["genome"][3] += 0.1
    (gene / runs.BEST).write_text(json.dumps(best, indent=2) + "\n")
    study_dir = _sweep_of(gene, tmp_path / "sweep")
    out = tmp_path / "out"
    cases = [
        (edited, runs.CONFIG, ["report", str(edited), "--out", str(out)]),
        (edited, runs.CONFIG, ["watch", str(edited), "--out", str(out)]),
        (gene, runs.BEST, ["animate", str(gene), "--out", str(out / "a.gif"), "--seconds", "1"]),
        (gene, runs.BEST, ["simulate", str(gene / runs.BEST)]),
        (gene, runs.BEST, ["export", str(gene / runs.BEST), "--out", str(out / "b.xml")]),
        (study_dir / "s0", runs.BEST, ["study", str(study_dir), "--null-samples", "0", "--quiet"]),
    ]
    for folder, name, args in cases:
        before = tree(folder)
        line = one_line_error(brachiate(cli, *args), f"{folder}: {name} ")
        assert "changed" in line, line
        assert tree(folder) == before and not out.exists(), args
    assert not (study_dir / "study").exists()


# --- read-only run folders ------------------------------------------------------------------------------


READ_ONLY = """
set -e
mount --bind "$1" "$2"
mount -o remount,bind,ro "$2"
shift 2
if touch "$RO/probe" 2>/dev/null; then echo "the bind mount is writable" >&2; exit 99; fi
"$@"
"""


def _read_only(cli: str, source: Path, at: Path, *args: str) -> subprocess.CompletedProcess:
    """`brachiate ARGS` in a mount namespace of its own where `at` is `source` mounted read-only: root, whom
    permissions do not stop, cannot write there (EROFS), and os.access says so, as for another user."""
    at.mkdir(exist_ok=True)
    r = subprocess.run(["unshare", "-m", "sh", "-c", READ_ONLY, "sh", str(source), str(at), cli, *args],
                       capture_output=True, text=True, timeout=600, env={**os.environ, "RO": str(at)})
    if r.returncode == 99 or "mount:" in r.stderr or "unshare:" in r.stderr:
        pytest.skip(f"no read-only bind mount here ({r.stderr.strip()[:200]})")
    return r


@pytest.mark.skipif(not shutil.which("unshare") or os.geteuid() != 0, reason="needs root and unshare")
def test_readers_need_only_read_access(cli, finished, tmp_path):
    """A run folder on a read-only mount: report (to --out elsewhere), animate, watch and study read it (they
    said "not writable"); only a writer (--resume) is refused so. (simulate and export of its best.json
    never asked for write access.)"""
    ro = tmp_path / "ro"
    before = tree(finished)
    r = _read_only(cli, finished, ro, "report", str(ro), "--out", str(tmp_path / "rep"), "--animation-seconds",
                   "0.2")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "rep" / "report.html").is_file()
    r = _read_only(cli, finished, ro, "animate", str(ro), "--out", str(tmp_path / "a.gif"), "--seconds", "0.5")
    assert r.returncode == 0 and (tmp_path / "a.gif").is_file(), r.stderr
    r = _read_only(cli, finished, ro, "watch", str(ro), "--out", str(tmp_path / "w"))
    assert r.returncode == 0 and "finished" in r.stdout, r.stderr
    one_line_error(_read_only(cli, finished, ro, "evolve", "--resume", str(ro)), f"{ro}: not writable")
    # a sweep whose run folder is read-only (the study itself is written into the sweep folder)
    sweep = _sweep_of(finished, tmp_path / "sweep")
    r = _read_only(cli, sweep / "s0", sweep / "s0", "study", str(sweep), "--null-samples", "0", "--quiet")
    assert r.returncode == 0, r.stderr
    assert (sweep / "study" / "study.md").is_file()
    # the whole sweep folder read-only: its study goes where --out says, and without --out it is one line
    shutil.rmtree(sweep / "study")
    swept = tree(sweep)
    r = _read_only(cli, sweep, sweep, "study", str(sweep), "--out", str(tmp_path / "st"), "--null-samples", "0",
                   "--quiet")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "st" / "study.md").is_file()
    one_line_error(_read_only(cli, sweep, sweep, "study", str(sweep), "--null-samples", "0", "--quiet"),
                   "Read-only file system")
    assert tree(sweep) == swept
    assert tree(finished) == before


# --- a full disk ----------------------------------------------------------------------------------------


@contextlib.contextmanager
def tmpfs(at: Path, size: str):
    """A tmpfs of `size` mounted at `at` for the block (skip where none can be mounted)."""
    at.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(at)], capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip()})")
    try:
        yield at
    finally:
        subprocess.run(["umount", "-l", str(at)], check=True)


def fill(disk: Path, leave: int) -> Path:
    """A file that takes all the free space of `disk` but `leave` bytes."""
    filler = disk / "filler"
    st = os.statvfs(disk)
    filler.write_bytes(b"\0" * max(0, st.f_bavail * st.f_frsize - leave))
    return filler


def no_leftovers(folder: Path) -> None:
    assert not [p for p in folder.rglob("*") if p.name.endswith(".tmp")]


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tmpfs needs root")
def test_a_full_disk_is_one_line_and_the_run_resumes_to_the_same_bytes(cli, finished, tmp_path):
    """The disk fills in the middle of a run, then of an extension (--resume --generations), then of a
    report: one line each, saying how much was to be written and what was free; the run resumes, once there
    is room, to the bytes of a run never stopped."""
    with tmpfs(tmp_path / "disk", "48k") as disk:
        folder = disk / "r"
        line = one_line_error(brachiate(cli, "evolve", *RUN_ARGS, "--out", str(folder)),
                              "no space left on its disk", "to write", "free there",
                              f"brachiate evolve --resume {folder}")
        assert " kB to write" in line or " bytes to write" in line, line
        assert runs.read_record(folder) is not None  # it had committed generations before the disk filled
        no_leftovers(folder)
        subprocess.run(["mount", "-o", "remount,size=4m", str(disk)], check=True)
        r = brachiate(cli, "evolve", "--resume", str(folder), "--quiet", "--no-report")
        assert r.returncode == 0, r.stderr
        assert tree(folder) == tree(finished)

        # an extension to 4 generations, on a disk with 4 kB left; then with room
        longer = tmp_path / "longer"
        shutil.copytree(finished, longer)
        r = brachiate(cli, "evolve", "--resume", str(longer), "--generations", "4", "--quiet", "--no-report")
        assert r.returncode == 0, r.stderr
        filler = fill(disk, 4096)
        one_line_error(brachiate(cli, "evolve", "--resume", str(folder), "--generations", "4", "--quiet",
                                 "--no-report"), "no space left on its disk", "--resume")
        no_leftovers(folder)
        filler.unlink()
        r = brachiate(cli, "evolve", "--resume", str(folder), "--generations", "4", "--quiet", "--no-report")
        assert r.returncode == 0, r.stderr
        assert tree(folder) == tree(longer)

        # a report into a full disk: one line, and no report folder half-written
        filler = fill(disk, 0)
        one_line_error(brachiate(cli, "report", str(longer), "--out", str(disk / "rep"), "--animation-seconds",
                                 "0.2"), "no space left on its disk")
        assert not (disk / "rep").exists()


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a tmpfs needs root")
def test_a_full_disk_in_a_sweep_worker_fails_that_run_in_one_line_and_the_sweep_resumes(cli, tmp_path):
    """One run of a sweep has its folder on a full disk: its Dask worker's DiskFull marks that run failed, the
    others finish, and the sweep exits 1 with that run's one line (no worker log, no traceback). With room,
    the same command finishes the failed run."""
    sweep_file = tmp_path / "grid.toml"
    sweep_file.write_text('preset = "paper"\npopulation = 8\ngenerations = 2\n[grid]\nseed = [1, 2]\n')
    out = tmp_path / "sweep"
    out.mkdir()
    args = ("sweep", str(sweep_file), "--local", "1", "--out", str(out), "--no-report", "--quiet")
    with tmpfs(out / "000-seed1", "12k") as disk:
        r = brachiate(cli, *args)
        assert r.returncode == 1, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1, r.stderr
        assert lines[0].startswith("brachiate: run 000-seed1 failed: DiskFull: ") and \
            "no space left on its disk" in lines[0], lines[0]
        assert "(1 finished, 1 failed)" in r.stdout, r.stdout
        assert [row["status"] for row in runs.read_table(out / "sweep.parquet").to_pylist()] == ["failed",
                                                                                                 "finished"]
        no_leftovers(disk)
        subprocess.run(["mount", "-o", "remount,size=4m", str(disk)], check=True)
        r = brachiate(cli, *args)
        assert r.returncode == 0, r.stderr
        assert "(2 finished, 0 failed)" in r.stdout, r.stdout


# --- resource limits ------------------------------------------------------------------------------------


def _limited(kib: int):
    """What `ulimit -v KIB` does, for the child process alone."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (kib * 1024, resource.getrlimit(resource.RLIMIT_AS)[1]))
    return limit


def test_a_tight_address_space_limit_is_refused_not_hung(cli, tmp_path):
    """Under ulimit -v 600000, OpenBLAS's start-up inside scipy spun for good, deaf to SIGTERM: now OpenBLAS
    gets one thread under a finite limit, and the command is refused at once, naming the limit and the least
    it needs. Under ulimit -v 1500000 a population of 5,000,000 is refused with its memory estimate."""
    out = tmp_path / "run"
    r = brachiate(cli, "evolve", "--population", "8", "--generations", "2", "--out", str(out), timeout=120,
                  preexec_fn=_limited(600_000))
    one_line_error(r, "ulimit -v", "600,000 KiB", "needs at least")
    assert not out.exists()
    r = brachiate(cli, "evolve", "--population", "5000000", "--out", str(out), timeout=120,
                  preexec_fn=_limited(1_500_000))
    one_line_error(r, "population 5,000,000", "needs about", "GiB of memory", "ulimit -v 1500000")
    assert not out.exists()


def test_a_run_of_many_generations_warns_of_its_checkpoint_files(cli, tmp_path):
    """20,000 generations keep 20,000 checkpoint files until the run ends: evolve says so before it starts."""
    out = tmp_path / "long"
    proc = subprocess.Popen([cli, "evolve", "--population", "4", "--generations", "20000", "--out", str(out),
                             "--quiet", "--no-report"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    watchdog = threading.Timer(120, proc.kill)  # should the warning never come
    watchdog.start()
    try:
        line = proc.stderr.readline()
    finally:
        watchdog.cancel()
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=120)
    assert line.startswith("brachiate: warning: 20,000 generations"), line
    assert str(out / "checkpoint" / "populations") in line and "until the run finishes" in line, line


# --- export's --out -------------------------------------------------------------------------------------


def test_export_replaces_no_file_without_force_and_never_a_runs_own(cli, finished, tmp_path):
    """export --out onto an existing file is refused unless --force; onto a run's own file (its tables,
    config.toml, best.json, anything under checkpoint/) always; nothing is changed."""
    before = tree(finished)
    existing = tmp_path / "mine.xml"
    existing.write_text("keep me")
    one_line_error(brachiate(cli, "export", str(finished / runs.BEST), "--out", str(existing)),
                   f"{existing}: exists", "--force")
    assert existing.read_text() == "keep me"
    for own in (runs.INDIVIDUALS, runs.part("populations", 2)):
        one_line_error(brachiate(cli, "export", str(finished / runs.BEST), "--out", str(finished / own),
                                 "--force"), "one of the files of the run folder")
    assert tree(finished) == before
    r = brachiate(cli, "export", str(finished / runs.BEST), "--out", str(existing), "--force")
    assert r.returncode == 0 and "<mujoco" in existing.read_text(), r.stderr
