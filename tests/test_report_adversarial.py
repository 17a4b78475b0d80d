"""`brachiate report` against a hostile user, through the installed command: an --out that holds other
things or the runs themselves, signals and kills mid-way, a crash between the two renames that put a new
report in place of an old one, a long run, a low open-file limit, a path that is not UTF-8, and runs of
different settings pooled into one claims table.

Every test checks that nothing but what a report wrote was removed or changed (the tests run as root, so
no permission stands in the way: only the report's own checks do).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import resource
import shutil
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

import brachiate
from brachiate.analysis import figures, placement
from brachiate.analysis import report as rep
from brachiate.analysis.data import load_run
from brachiate.evolution import preset

SECONDS = "0.5"  # the GIF of the old reports; the new ones are made with NEW_SECONDS, so their bytes differ
NEW_SECONDS = "0.4"


def tree(folder: Path) -> dict[str, bytes | None]:
    """Every path under `folder` (hidden ones too): a file's bytes, None for a folder, "->" + target for a link."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            p = Path(root) / name
            key = p.relative_to(folder).as_posix()
            out[key] = ("->" + os.readlink(p)).encode() if p.is_symlink() else (p.read_bytes() if p.is_file()
                                                                              else None)
    return out


def report(cli, *args, cwd, env=None, timeout=300):
    return subprocess.run([cli, "report", *args], check=False, cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=None if env is None else {**os.environ, **env})


def refused(cli, cwd: Path, *args: str, root: Path | None = None) -> str:
    """`brachiate report ARGS` in `cwd`: one line on stderr, exit status 2, and nothing under `root` (default
    `cwd`) removed, changed or added."""
    root = root or cwd
    before = tree(root)
    r = report(cli, *args, "--animation-seconds", SECONDS, cwd=cwd)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("brachiate: error: "), r.stderr[-2000:]
    assert tree(root) == before, "something was written or removed"
    return r.stderr


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("adversarial")


@pytest.fixture(scope="module")
def run_a(base) -> Path:
    folder = base / "run"
    brachiate.evolve(dataclasses.replace(preset("paper"), population=6, generations=2), out=folder)
    return folder


@pytest.fixture(scope="module")
def old_report(cli, base, run_a) -> Path:
    """A report of run_a written by the command: a folder a later report may replace."""
    r = report(cli, str(run_a), "--out", str(base / "old"), "--animation-seconds", SECONDS, cwd=base)
    assert r.returncode == 0, r.stderr[-2000:]
    assert rep._not_a_report(base / "old") is None and (base / "old" / rep.MANIFEST).is_file()
    return base / "old"


# 1. An --out that a report may not replace.


def _layout(case: str, tmp: Path, run: Path, old: Path) -> tuple[Path, list[str], str]:
    """Lay out `case` in `tmp`: (the folder to run in, the arguments, words of the refusal)."""
    if case == "out holds the run and notes":  # report r1 --out results; evolve --out results/b; notes.md
        shutil.copytree(old, tmp / "results")
        shutil.copytree(run, tmp / "results" / "b")
        (tmp / "results" / "notes.md").write_text("notes\n")
        return tmp, ["results/b", "--out", "results"], "holds the run folder results/b"
    if case == "out is a report with notes beside":
        shutil.copytree(old, tmp / "results")
        (tmp / "results" / "notes.md").write_text("notes\n")
        shutil.copytree(run, tmp / "r1")
        return tmp, ["r1", "--out", "results"], "holds notes.md, which no report wrote"
    if case == "out is . holding a report.html and the run":
        (tmp / "report.html").write_bytes((old / "report.html").read_bytes())
        shutil.copytree(run, tmp / "myrun")
        return tmp, ["myrun", "--out", "."], "holds the run folder myrun"
    if case == "out is a report folder, the run inside it":
        shutil.copytree(old, tmp / "W")
        shutil.copytree(run, tmp / "W" / "deep" / "er" / "myrun")
        return tmp / "W" / "deep", ["er/myrun", "--out", "../.."], "holds the run folder er/myrun"
    if case == "out is the run":
        shutil.copytree(run, tmp / "r1")
        return tmp, ["r1", "--out", "r1"], "is the run folder r1"
    if case == "out is inside the run":
        shutil.copytree(run, tmp / "r1")
        return tmp, ["r1", "--out", "r1/checkpoint"], "inside the run folder r1"
    if case == "a file of the report was changed":
        shutil.copytree(old, tmp / "results")
        (tmp / "results" / "claims.md").write_text("my edits\n")
        shutil.copytree(run, tmp / "r1")
        return tmp, ["r1", "--out", "results"], "claims.md changed since the report wrote it"
    raise AssertionError(case)  # pragma: no cover


CASES = ("out holds the run and notes", "out is a report with notes beside",
         "out is . holding a report.html and the run", "out is a report folder, the run inside it",
         "out is the run", "out is inside the run", "a file of the report was changed")


@pytest.mark.parametrize("case", CASES)
def test_report_replaces_only_what_a_report_wrote(cli, tmp_path, run_a, old_report, case):
    cwd, args, words = _layout(case, tmp_path, run_a, old_report)
    line = refused(cli, cwd, *args, root=tmp_path)
    assert words in line, line


def test_a_sweep_report_refuses_an_out_holding_the_sweep(cli, tmp_path):
    """The sweep's folder holds its runs: a report there would replace them."""
    from brachiate import sweep

    f = tmp_path / "s.toml"
    f.write_text('preset = "default"\npopulation = 4\ngenerations = 1\n[grid]\nseed = [1]\n')
    sweep.run(sweep.read_sweep(f), tmp_path / "sw")
    assert "holds the run folder" in refused(cli, tmp_path, "sw", "--out", "sw")


# 2. Signals: the figures' process ends with the report; every stop is one line and 128 + the signal.


def _children(pid: int) -> list[int]:
    out = []
    for p in os.listdir("/proc"):
        if p.isdigit():
            try:
                stat = Path(f"/proc/{p}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(p))
    return out


def _alive(pid: int) -> bool:
    """Running (a zombie, not reaped by an init that reaps nothing, is not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _figure_worker(proc: subprocess.Popen, timeout: float = 120) -> int | None:
    """The pid of the report's forked figures' process (a child with the report's own command line), or None
    if the report ended before one was seen."""
    me = Path(f"/proc/{proc.pid}/cmdline").read_bytes()
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout and proc.poll() is None:
        for c in _children(proc.pid):
            with contextlib.suppress(OSError):
                if Path(f"/proc/{c}/cmdline").read_bytes() == me:
                    return c
        time.sleep(0.02)
    return None


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: the report draws its figures itself")
def _said(err: str) -> list[str]:
    """The lines of a report's stderr but its progress ("report: STEP", one a step)."""
    return [line for line in err.splitlines() if not line.startswith("report: ")]


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGTERM", "SIGHUP", "SIGINT"])
def test_a_stopped_report_leaves_no_process_and_its_old_report(cli, tmp_path, run_a, old_report, sig):
    out = tmp_path / "rep"
    shutil.copytree(run_a, tmp_path / "r1")
    for _attempt in range(3):  # a report that ends before its worker is seen is started again, as it was
        shutil.rmtree(out, ignore_errors=True)
        shutil.copytree(old_report, out)
        before = tree(tmp_path)
        proc = subprocess.Popen([cli, "report", "r1", "--out", "rep", "--animation-seconds", NEW_SECONDS],
                                cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        worker = _figure_worker(proc)
        if worker is not None:
            break
        assert proc.wait(timeout=60) == 0, proc.stderr.read()
    else:
        raise AssertionError("in three reports no figures' process was seen")
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    t0 = time.monotonic()
    while _alive(worker) and time.monotonic() - t0 < 5:
        time.sleep(0.02)
    assert not _alive(worker), f"the figures' process outlived the report ({sig})"
    number = getattr(signal, sig).value
    if sig == "SIGKILL":
        assert proc.returncode == -number
    else:
        assert proc.returncode == 128 + number, err
        said = _said(err)  # what it says beside its progress lines
        assert len(said) == 1 and said[0].startswith(f"brachiate: report stopped by {sig}; "), err
    after = tree(tmp_path)
    if sig != "SIGKILL":  # stopped by a signal: nothing left behind, the old report as it was
        assert after == before
    else:  # killed: a hidden unfinished folder may be left, which the next report removes; the rest as it was
        hidden = {k for k in after if k.startswith(f".rep{rep.TMP_TAG}")}
        assert {k: v for k, v in after.items() if k not in hidden} == before


def test_a_crash_between_the_renames_leaves_the_old_report_for_the_next_to_recover(cli, tmp_path, run_a,
                                                                                   old_report):
    """The crash is injected (BRACHIATE_CRASH_AT) at the report's counted renames of --out: between the two
    renames of the systems without an atomic exchange (forced here), and right after the exchange."""
    out = tmp_path / "rep"
    shutil.copytree(run_a, tmp_path / "r1")
    old = tree(old_report)
    log = tmp_path.parent / f"{tmp_path.name}-ops.log"
    args = ["r1", "--out", "rep", "--animation-seconds", NEW_SECONDS]
    two = {"BRACHIATE_REPORT_NO_EXCHANGE": "1"}

    shutil.copytree(old_report, out)
    r = report(cli, *args, cwd=tmp_path, env={**two, "BRACHIATE_FILE_OPS_LOG": str(log)})
    assert r.returncode == 0, r.stderr[-2000:]
    new = tree(out)
    assert new != old and rep._not_a_report(out) is None
    renames = [int(n) for n, what, path in (line.split(" ", 2) for line in log.read_text().splitlines())
               if what == "rename" and path == "rep"]
    assert len(renames) == 2, renames  # out aside, the new one in

    shutil.rmtree(out)
    shutil.copytree(old_report, out)
    r = report(cli, *args, cwd=tmp_path, env={**two, "BRACHIATE_CRASH_AT": str(renames[1])})
    assert r.returncode == 137, r.stderr[-2000:]
    assert not out.exists()  # between the renames: the old report is aside, whole
    (aside,) = [p for p in tmp_path.iterdir() if p.name.startswith(f".rep{rep.OLD_TAG}")]
    assert tree(aside / "rep") == old
    rep._check_out(out, runs_in=[tmp_path / "r1"])  # what the next report does first: it puts it back,
    rep._remove_leftovers(tmp_path, "rep")  # then removes the unfinished new one
    assert tree(out) == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r1", "rep"]

    r = report(cli, *args, cwd=tmp_path, env={"BRACHIATE_CRASH_AT": f"after:{renames[0]}"})
    assert r.returncode == 137, r.stderr[-2000:]
    assert tree(out) == new  # right after the exchange: the new report in place, the old at the hidden name
    (swapped,) = [p for p in tmp_path.iterdir() if p.name.startswith(f".rep{rep.TMP_TAG}")]
    assert tree(swapped) == old
    rep._check_out(out, runs_in=[tmp_path / "r1"])  # what the next report does first, then this:
    rep._remove_leftovers(tmp_path, "rep")
    assert tree(out) == new
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r1", "rep"]
    log.unlink()


# 3. A long run: fig. 5's note goes outside the axes, beside the colour bar.


def test_fig5_of_a_run_of_700_generations_is_drawn_without_overlaps(run_a):
    run = load_run(run_a)
    n = 700
    rng = np.random.default_rng(0)
    gens = {k: np.resize(v, n) for k, v in run.generations.items()}
    gens["generation"] = np.arange(n)
    gens["mean_distance"] = np.linspace(0.0, 40.0, n) + rng.random(n)  # points over the whole axes
    gens["mean_periodicity"] = rng.random(n)
    fig = figures.mean_periodicity_vs_mean_distance(dataclasses.replace(run, generations=gens))
    assert fig is not None
    assert placement.annotation_overlaps(fig) == []
    (points,) = [c for c in fig.axes[0].collections if c.get_gid() == "points"]
    assert len(points.get_offsets()) == n


# 4. The open-file limit.


def test_a_low_open_file_limit_is_one_line_naming_it(cli, tmp_path, run_a):
    shutil.copytree(run_a, tmp_path / "r1")
    before = tree(tmp_path)

    def limit():
        resource.setrlimit(resource.RLIMIT_NOFILE, (16, 16))

    r = subprocess.run([cli, "report", "r1", "--out", "rep"], check=False, cwd=tmp_path, capture_output=True,
                       text=True, timeout=120, preexec_fn=limit)
    assert r.returncode == 2, r.stderr[-2000:]
    assert r.stderr.count("\n") == 1 and "open-file limit (ulimit -n) is 16" in r.stderr, r.stderr
    assert tree(tmp_path) == before


# 5 and 6. A run folder whose name is not UTF-8, pooled with a run of other settings.


@pytest.fixture(scope="module")
def pooled(cli, base, run_a):
    """`report BAD OTHER`: BAD named with the byte 0xff; OTHER of the default preset, 8 x 3."""
    bad = base / os.fsdecode(b"run\xff")
    shutil.copytree(run_a, bad)
    other = base / "other"
    brachiate.evolve(dataclasses.replace(preset("default"), population=8, generations=3, seed=3), out=other)
    out = base / "pooled"
    before = {f: tree(f) for f in (bad, other)}
    r = report(cli, str(bad), str(other), "--out", str(out), "--animation-seconds", SECONDS, cwd=base)
    assert {f: tree(f) for f in (bad, other)} == before
    return r, out


def test_a_run_path_that_is_not_utf8_is_shown_with_a_replacement_character(pooled):
    r, out = pooled
    assert r.returncode == 0, r.stderr[-2000:]
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "run\ufffd" in page
    from brachiate.analysis.charts import page_charts

    titles = [c["title"] for c in page_charts(page)["history"]]  # the run's figures, under the name shown
    assert any(t.startswith("History of run\ufffd:") for t in titles), titles


def test_pooling_runs_of_other_settings_warns_in_one_line_and_in_the_report(pooled):
    r, out = pooled
    assert r.returncode == 0, r.stderr[-2000:]
    (line,) = _said(r.stderr)
    assert line.startswith("brachiate: warning: the runs pooled here differ in settings other than the seed: ")
    named = line.split(": ", 3)[3].split(";")[0].split(", ")
    assert {"preset", "population", "generations"} <= set(named) and "seed" not in named, named
    page = (out / "report.html").read_text(encoding="utf-8")
    assert 'id="pooled"' in page and "population" in page.split('id="pooled"')[1].split("</p>")[0]


def test_runs_that_differ_in_the_seed_alone_are_pooled_without_a_warning(run_a):
    a = load_run(run_a)
    b = dataclasses.replace(a, config=dataclasses.replace(a.config, seed=a.config.seed + 1))
    assert rep.pooled_differences([a, b]) == []
    c = dataclasses.replace(a, config=dataclasses.replace(a.config, population=a.config.population + 2))
    assert rep.pooled_differences([a, b, c]) == ["population"]


def test_a_forged_leftover_removes_nothing_but_what_its_report_wrote(tmp_path):
    """A hidden folder named as a dead report's, whose manifest names files outside it, a link out of it,
    and a file changed since: the next report of `rep` removes only the one file still as it was listed."""
    import json
    import socket

    victim = tmp_path / "victim.txt"
    victim.write_text("mine\n")
    (tmp_path / "theirs").mkdir()
    (tmp_path / "theirs" / "x.png").write_text("theirs\n")
    forged = tmp_path / f".rep{rep.TMP_TAG}{socket.gethostname()}-999999999-x"
    forged.mkdir()
    (forged / "link").symlink_to(tmp_path / "theirs")
    (forged / "mine.png").write_text("written\n")
    (forged / "changed.png").write_text("written\n")
    digest = rep._digest(forged / "mine.png")
    (forged / "changed.png").write_text("changed\n")
    (forged / rep.MANIFEST).write_text(json.dumps({"written_by": "brachiate report", "files": {
        "../victim.txt": rep._digest(victim), str(victim): rep._digest(victim), "link/x.png":
        rep._digest(tmp_path / "theirs" / "x.png"), "mine.png": digest, "changed.png": digest}}))
    rep._remove_leftovers(tmp_path, "rep")
    assert victim.read_text() == "mine\n" and (tmp_path / "theirs" / "x.png").read_text() == "theirs\n"
    assert sorted(p.name for p in forged.iterdir()) == ["changed.png", "link"]


def _catches(pid: int, sig: signal.Signals) -> bool:
    """Whether process `pid` has a handler for `sig` now (/proc/PID/status, SigCgt)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    mask = next(int(line.split()[1], 16) for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(mask >> (sig.value - 1) & 1)


def test_any_command_stopped_by_sigterm_says_so_in_one_line_with_143(cli, tmp_path, run_a):
    """Here `periodic --basin` of a million starts: the command's own work, stopped once `main` has set up
    its handlers; the line is `main`'s, which every command shares."""
    proc = subprocess.Popen([cli, "periodic", str(run_a / "best.json"), "--basin", "1000000"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not _catches(proc.pid, signal.SIGHUP) and proc.poll() is None and time.monotonic() - t0 < 60:
        time.sleep(0.01)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err[-2000:]
    assert err == "brachiate: stopped by SIGTERM\n" and out == ""
    assert list(tmp_path.iterdir()) == []
