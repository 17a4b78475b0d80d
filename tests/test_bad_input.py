"""Bad input to the installed command: one line on stderr, exit status 2, nothing on stdout, nothing written.

Each case is run as `brachiate ...` in a subprocess from a scratch folder;
the folder must hold exactly what it held before (its run folders
untouched, no report, no run folder, no temporary files).
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

import brachiate
from brachiate import runs
from brachiate.analysis.data import load_run
from brachiate.evolution import ConfigError, preset
from brachiate.evolution.config import EvolveConfig, Mutation
from brachiate.runs import RunFolderError

ZEROS = ", 0" * 24
GENOME = {"genome": [0.5] + [0.0] * 24}


def snapshot(root: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


def refused(cli, tmp_path: Path, *args: str, timeout: float = 60) -> str:
    """Run `brachiate ARGS` in tmp_path; assert the one-line refusal; return its line."""
    before = snapshot(tmp_path)
    r = subprocess.run([cli, *args], check=False, cwd=tmp_path, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert r.stdout == ""
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("brachiate: error: "), r.stderr[-2000:]
    assert snapshot(tmp_path) == before, "something was written"
    return r.stderr


# 1. Numbers of a genome file that do not fit a float.

GENOMES = {
    "int too big for a float": ('{"genome": [1' + "0" * 400 + ZEROS + "]}", "too large for a float"),
    "5000-digit integer": ('{"genome": [1' + "0" * 5000 + ZEROS + "]}", "integer too long"),
    "100000-deep nesting": ('{"genome": ' + "[" * 100_000 + "]" * 100_000 + "}", "nested too deeply"),
    "1e400 is inf": ('{"genome": [1e400' + ZEROS + "]}", "[0] is not finite"),
}


@pytest.mark.parametrize("command", ["simulate", "periodic"])
@pytest.mark.parametrize("name", GENOMES)
def test_genome_numbers_that_are_no_float(cli, tmp_path, command, name):
    text, words = GENOMES[name]
    (tmp_path / "g.json").write_text(text)
    assert words in refused(cli, tmp_path, command, "g.json")


# 2-4. Settings that overflow, sizes that cannot be allocated, steps that hang.

CONFIGS = {
    "torque_max": ("[genome]\ntorque_max = 1e308\n", "torque_max must lie within [0, 1000] N m"),
    "theta0": ("[genome]\ntheta0 = [-1e308, 1e308]\n", "theta0 bounds must lie within"),
    "omega0": ("[genome]\nomega0 = [-1e3, 1e3]\n", "omega0 bounds must lie within [-100, 100] rad/s"),
    "walk_slope": ("[genome]\nwalk_slope = 1e308\n", "walk_slope must lie within [0, 10]"),
    "arm_length": ("[body]\narm_length = 1e300\n", "arm_length must lie within (0, 100] m"),
    "torso_mass": ("[body]\ntorso_mass = 1e300\n", "torso_mass must lie within (0, 10000] kg"),
    "an integer beyond a float": ("[body]\narm_mass = 1" + "0" * 400 + "\n", "too large for a float"),
    "mutation scale": ("[mutation]\nscale = 1e308\n", "scale must lie within [0, 1]"),
    "population": ("population = 10000000000\n", "population must lie within [4, 10,000,000]"),
    "generations": ("generations = 10000000000\n", "generations must lie within [1, 1,000,000]"),
    "max_swings": ("[simulation]\nmax_swings = 10000000000\n", "max_swings must lie within [1, 10000]"),
    "dt tiny": ("[simulation]\ndt = 1e-20\n", "dt must lie within [1e-06, 0.05] s"),
    "dt too small to finish": ("[simulation]\ndt = 1e-9\n", "dt must lie within"),
    "dt huge": ("[simulation]\ndt = 1.0\n", "dt must lie within"),
    "swing_time_max": ("[simulation]\nswing_time_max = 1e300\n", "swing_time_max must lie within (0, 60] s"),
    "another algorithm's setting": ('algorithm = "nsga2"\n[mutation]\nrate = 0.2\n',
                                    "[mutation] rate does not belong to algorithm 'nsga2'; [mutation] is for paper"),
    "the pymoo operators for epscma": ('algorithm = "epscma"\n[nsga2]\ncrossover_eta = 5\n',
                                       "[nsga2] crossover_eta does not belong to algorithm 'epscma'; [nsga2] is for "
                                       "nsga2, smsemoa, agemoea2, moead"),
    "epscma step": ('algorithm = "epscma"\n[epscma]\nsigma0 = 2.0\n', "[epscma] sigma0 must lie within (0, 1]"),
    "an unknown algorithm": ('algorithm = "cmaes"\n', "algorithm must be one of paper, nsga2, random, smsemoa, "
                             "agemoea2, moead, epscma, orbitcma, got 'cmaes'"),
}


@pytest.mark.parametrize("name", CONFIGS)
def test_config_out_of_range(cli, tmp_path, name):
    text, words = CONFIGS[name]
    (tmp_path / "c.toml").write_text(text)
    line = refused(cli, tmp_path, "evolve", "--config", "c.toml", "--out", "X", "--quiet")
    assert words in line, line


ARGS = {
    "--population": (["evolve", "--population", "10000000000", "--out", "X"], "population must lie within"),
    "--generations": (["evolve", "--generations", "10000000000", "--out", "X"], "generations must lie within"),
    "--seed": (["evolve", "--seed", str(2**64), "--out", "X"], "seed must lie within [0, 2^63 - 1]"),
    "--basin": (["periodic", "g.json", "--basin", "1000000000000"], "--basin must lie within [0, 1,000,000]"),
    "--steps": (["periodic", "g.json", "--steps", "1000000000"], "--steps must lie within [1, 10,000]"),
    "--continue-arm-length": (["periodic", "g.json", "--continue-arm-length", "1e300"], "within (0, 100] m"),
    "--dt 1e-20": (["simulate", "g.json", "--dt", "1e-20"], "dt must lie within [1e-06, 0.05] s"),
    "--dt 1e-9": (["simulate", "g.json", "--dt", "1e-9"], "dt must lie within [1e-06, 0.05] s"),
    "--dt nan": (["simulate", "g.json", "--dt", "nan"], "dt must be a finite number"),
    "--local": (["sweep", "s.toml", "--local", "1000000000", "--out", "X"], "--local must lie within [1, 256]"),
}


@pytest.mark.parametrize("name", ARGS)
def test_option_out_of_range(cli, tmp_path, name):
    args, words = ARGS[name]
    (tmp_path / "g.json").write_text(json.dumps(GENOME))
    (tmp_path / "s.toml").write_text("[grid]\nseed = [0]\n")
    line = refused(cli, tmp_path, *args)
    assert words in line, line


def test_the_api_refuses_the_same():
    import dataclasses

    with pytest.raises(brachiate.SettingsError, match="dt must lie within"):
        brachiate.simulate(GENOME["genome"], dt=1e-9)
    with pytest.raises(brachiate.SettingsError, match="max_swings"):
        brachiate.Settings(max_swings=10**10)
    with pytest.raises(brachiate.BodyError, match="arm_length"):
        brachiate.Body(arm_length=1e300)
    with pytest.raises(ConfigError, match="scale"):
        EvolveConfig(mutation=Mutation(kind="gaussian", scale=1e308))
    with pytest.raises(ConfigError, match="population"):
        dataclasses.replace(preset("paper"), population=10**10)


def test_the_limits_leave_the_defaults_and_the_presets_alone():
    for name in ("paper", "default", "gibbon"):
        cfg = preset(name)
        assert cfg.simulation == brachiate.Settings() and cfg.simulation.dt == 0.002
    # the largest values allowed are still simulated
    r = brachiate.simulate(GENOME["genome"], settings=brachiate.Settings(max_swings=10_000, dt=0.05))
    assert r.stop_reason in brachiate.STOP_REASONS


# 5. Scheduler addresses.

ADDRESSES = {
    "garbage": ("garbage", "needs a host and a port"),
    "http": ("http://127.0.0.1:1", "unknown scheme 'http'"),
    "ucx": ("ucx://127.0.0.1:1", "unknown scheme 'ucx'"),
    "refused": ("tcp://127.0.0.1:1", "does not answer (connection refused)"),
}


@pytest.mark.parametrize("command", ["evolve", "sweep"])
@pytest.mark.parametrize("name", ADDRESSES)
def test_bad_scheduler_address(cli, tmp_path, command, name):
    address, words = ADDRESSES[name]
    if command == "evolve":
        args = ["evolve", "--population", "8", "--generations", "1", "--out", "X", "--quiet"]
    else:
        (tmp_path / "s.toml").write_text('preset = "paper"\npopulation = 8\ngenerations = 1\n[grid]\nseed = [0, 1]\n')
        args = ["sweep", "s.toml", "--out", "X", "--quiet"]
    line = refused(cli, tmp_path, *args, "--scheduler", address)
    assert words in line, line
    assert "tcp://HOST:PORT" in line or name == "refused"


@pytest.mark.parametrize("command", ["evolve", "sweep"])
@pytest.mark.parametrize("name", ADDRESSES)
def test_a_bad_scheduler_address_waits_only_for_the_connect_timeout(tmp_path, monkeypatch, command, name):
    """What bounds a refused --scheduler is a limit of the code, not a clock of this machine: no Dask client is
    made (so neither its retries for its whole timeout nor its __del__ hanging), and at most one connection is
    tried, bounded by cluster.CONNECT_TIMEOUT_S. The command, run in this process, refuses the address."""
    import socket

    import distributed
    from typer.testing import CliRunner

    from brachiate import cli, cluster

    address, words = ADDRESSES[name]
    tried = []
    connect = socket.create_connection

    def counted(where, timeout=None, *args, **kwargs):
        tried.append(timeout)
        return connect(where, timeout, *args, **kwargs)

    def no_client(*args, **kwargs):
        raise AssertionError("a Dask client was made for an address that is refused")

    monkeypatch.setattr(socket, "create_connection", counted)
    monkeypatch.setattr(distributed, "Client", no_client)
    monkeypatch.chdir(tmp_path)
    if command == "evolve":
        args = ["evolve", "--population", "8", "--generations", "1", "--out", "X", "--quiet"]
    else:
        (tmp_path / "s.toml").write_text('preset = "paper"\npopulation = 8\ngenerations = 1\n[grid]\nseed = [0, 1]\n')
        args = ["sweep", "s.toml", "--out", "X", "--quiet"]
    r = CliRunner().invoke(cli.app, [*args, "--scheduler", address])
    assert r.exit_code == 2 and words in r.output, r.output
    assert tried == ([cluster.CONNECT_TIMEOUT_S] if name == "refused" else []), tried
    assert sorted(p.name for p in tmp_path.iterdir()) == (["s.toml"] if command == "sweep" else [])


# 6. Damaged run folders.


@pytest.fixture(scope="module")
def small_run(tmp_path_factory) -> Path:
    import dataclasses

    folder = tmp_path_factory.mktemp("run") / "small"
    brachiate.evolve(dataclasses.replace(preset("paper"), population=6, generations=2), out=folder)
    return folder


def _damage(run: Path, how: str) -> None:
    best = run / "best.json"
    if how == "best {}":
        best.write_text("{}")
    elif how == "best []":
        best.write_text("[]")
    elif how == "best truncated":
        best.write_text(best.read_text()[:40])
    elif how == "best NaN":
        doc = json.loads(best.read_text())
        doc["genome"][3] = float("nan")
        best.write_text(json.dumps(doc))
    elif how == "best genome short":
        doc = json.loads(best.read_text())
        doc["genome"] = doc["genome"][:24]
        best.write_text(json.dumps(doc))
    elif how == "tables swapped":
        a, b = run / "individuals.parquet", run / "generations.parquet"
        data = a.read_bytes()
        a.write_bytes(b.read_bytes())
        b.write_bytes(data)
    elif how == "table truncated":
        p = run / "generations.parquet"
        p.write_bytes(p.read_bytes()[:100])
    elif how == "config damaged":
        (run / "config.toml").write_text("population = 'many'\n")
    else:  # pragma: no cover
        raise AssertionError(how)
    _forge_record(run)


def _forge_record(run: Path) -> None:
    """The commit record rewritten to name the damaged files' hashes: past the readers' hash check
    (tests/test_readers_adversarial.py), to the checks of what the files hold."""
    record = json.loads((run / runs.CHECKPOINT_STATE).read_text())
    record["config_sha256"] = runs.sha256((run / runs.CONFIG).read_bytes())
    record["files"] = {name: runs.sha256((run / name).read_bytes()) for name in record["files"]}
    (run / runs.CHECKPOINT_STATE).write_text(json.dumps(record))


DAMAGE = {
    "best {}": '"genome"',
    "best []": '"genome"',
    "best truncated": "unreadable",
    "best NaN": "is not finite",
    "best genome short": "25 numbers",
    "tables swapped": "not this table",
    "table truncated": "unreadable",
    "config damaged": "population must be an integer",
}


@pytest.mark.parametrize("how", DAMAGE)
def test_damaged_run_folder(cli, tmp_path, small_run, how):
    run = tmp_path / "run"
    shutil.copytree(small_run, run)
    _damage(run, how)
    line = refused(cli, tmp_path, "report", "run", "--animation-seconds", "0.5")
    assert DAMAGE[how] in line, line
    with pytest.raises(RunFolderError):
        load_run(run)


# 7. Where the report goes.


def test_report_out_is_a_file(cli, tmp_path, small_run):
    shutil.copytree(small_run, tmp_path / "run")
    (tmp_path / "F").write_text("mine")
    assert "exists and is not a folder" in refused(cli, tmp_path, "report", "run", "--out", "F")


def test_report_out_is_a_folder_of_other_things(cli, tmp_path, small_run):
    shutil.copytree(small_run, tmp_path / "run")
    (tmp_path / "D").mkdir()
    (tmp_path / "D" / "notes.txt").write_text("mine")
    assert "not a report folder" in refused(cli, tmp_path, "report", "run", "--out", "D")


def test_report_replaces_an_old_one_whole_and_names_dotdot_runs_safely(cli, tmp_path, small_run):
    import socket

    from brachiate.analysis import report as rep

    shutil.copytree(small_run, tmp_path / "run")
    shutil.copytree(small_run, tmp_path / "run2")
    (tmp_path / "run" / "inside").mkdir()
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.html").write_text("old")
    (out / "stale.png").write_text("old")
    rep.write_manifest(out)  # an old report: it replaces only what its manifest names
    # a crashed report's leftover (its process is gone), and one of a report going on another host
    dead = tmp_path / f".out{rep.TMP_TAG}{socket.gethostname()}-999999999-x"
    elsewhere = tmp_path / f".out{rep.TMP_TAG}another-host-1-x"
    dead.mkdir()
    elsewhere.mkdir()
    r = subprocess.run([cli, "report", "..", "../../run2", "--out", "../../out", "--animation-seconds", "0.5"],
                       check=False, cwd=tmp_path / "run" / "inside", capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (out / "report.html").read_text() != "old" and not (out / "stale.png").exists()
    # each run named after the folder itself: `..` is "run", not out/.. (and nothing written outside --out)
    from brachiate.analysis.charts import page_charts

    titles = [c["title"] for c in page_charts((out / "report.html").read_text())["history"]]
    assert [t.split(":")[0] for t in titles] == ["History of run", "History of run2"], titles
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([elsewhere.name, "out", "run", "run2"])
    assert {p.name for p in (tmp_path / "run").iterdir()} == {p.name for p in small_run.iterdir()} | {"inside"}
    assert rep._unique_names([Path("/")]) == ["run"]


def test_a_report_that_fails_midway_leaves_nothing(small_run, tmp_path, monkeypatch):
    from brachiate.analysis import report as rep

    def boom(*a, **k):
        raise RuntimeError("crash while drawing")

    monkeypatch.setattr(rep, "linked_scatter", boom)  # after the claims are written, before the page
    with pytest.raises(RuntimeError):
        rep.write_report([small_run], tmp_path / "rep", animation_seconds=0.5)
    assert list(tmp_path.iterdir()) == []


# 8. Usage errors and folded messages.

USAGE = {
    "no argument": (["simulate"], "Missing argument"),
    "not an integer": (["evolve", "--population", "abc"], "--population"),
    "unknown option": (["simulate", "--frob", "g.json"], "No such option: --frob"),
    "unknown command": (["frobnicate"], "No such command"),
    "report without a folder": (["report"], "Missing argument"),
}


@pytest.mark.parametrize("name", USAGE)
def test_usage_errors_are_one_line(cli, tmp_path, name):
    args, words = USAGE[name]
    line = refused(cli, tmp_path, *args)
    assert words in line and "--help" in line, line


def test_help_still_works(cli, tmp_path):
    for args in (["--help"], ["simulate", "--help"], ["evolve", "--help"]):
        r = subprocess.run([cli, *args], check=False, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0 and "Usage" in r.stdout and r.stderr == ""


def test_messages_with_newlines_are_folded():
    from brachiate.cli import one_line

    assert one_line("bad table:\n  column x\n\nnot found\n") == "bad table: column x not found"
