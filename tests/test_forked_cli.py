"""The suite's forked `brachiate` commands (tests/forked_cli.py) do what the installed command does as written."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from . import forked_cli
from .conftest import ROOT
from .test_crash import same_tree

REFERENCE = str(ROOT / "examples" / "reference.json")


def both(cli, args, **kw):
    """The command run as written and forked: (as written, forked)."""
    assert forked_cli._forkable([cli, *args], kw), args
    forked_cli.enabled(False)
    try:
        written = subprocess.run([cli, *args], **kw)
    finally:
        forked_cli.enabled(True)
    return written, forked_cli.run([cli, *args], **kw)


@pytest.mark.parametrize("args", [
    ["--version"],
    ["simulate", REFERENCE, "--json"],
    ["simulate", REFERENCE],
    ["simulate", "no-such-genome.json"],
    ["evolve", "--population", "abc"],
    ["frobnicate"],
    ["periodic", REFERENCE],
], ids=lambda a: " ".join(Path(x).name for x in a))
def test_a_forked_command_prints_and_exits_as_the_command_as_written(cli, tmp_path, args):
    written, forked = both(cli, args, capture_output=True, text=True, cwd=tmp_path)
    assert forked.returncode == written.returncode
    assert forked.stdout == written.stdout
    assert forked.stderr == written.stderr


def test_a_forked_run_writes_the_same_folder_and_reads_its_input_and_environment(cli, tmp_path):
    args = ["evolve", "--preset", "default", "--population", "8", "--generations", "2", "--seed", "5", "--quiet",
            "--no-report", "--out"]
    written, forked = both(cli, args + ["w"], capture_output=True, text=True, cwd=tmp_path)
    assert written.returncode == 0, written.stderr
    forked_again = forked_cli.run([cli, *args, "f"], capture_output=True, text=True, cwd=tmp_path)
    assert forked_again.returncode == 0, forked_again.stderr
    same_tree(tmp_path / "w", tmp_path / "f")
    # standard input given (the command reads none), and a variable the command reads as it runs (a crash point)
    given = forked_cli.run([cli, "--version"], input="ignored", capture_output=True, text=True)
    assert given.returncode == 0 and given.stdout.startswith("brachiate "), given
    env = {**os.environ, "BRACHIATE_CRASH_AT": "1"}
    crashed = forked_cli.run([cli, *args, "c"], capture_output=True, text=True, cwd=tmp_path, env=env)
    assert crashed.returncode == 137 and "BRACHIATE_CRASH_AT" not in os.environ


def test_what_a_fork_could_get_wrong_runs_as_written(cli):
    here = dict(os.environ)
    assert forked_cli._forkable([cli, "simulate", "g.json"], {"capture_output": True})
    assert not forked_cli._forkable([cli, "simulate", "g.json"], {"env": {**here, "NUMBA_NUM_THREADS": "1"}})
    assert not forked_cli._forkable([cli, "simulate", "g.json"], {"env": {"PATH": here.get("PATH", "")}})
    assert not forked_cli._forkable([cli, "simulate", "g.json"], {"preexec_fn": lambda: None})
    assert not forked_cli._forkable([cli, "sweep", "s.toml", "--local", "2"], {})
    assert not forked_cli._forkable([cli, "evolve", "--scheduler", "tcp://x:1"], {})
    assert not forked_cli._forkable(["sh", "-c", f"{cli} --version"], {})
    assert forked_cli._forkable([cli, "simulate", "g.json"], {"env": {**here, "BRACHIATE_CRASH_AT": "3"}})


@pytest.mark.real_cli
def test_a_test_marked_real_cli_runs_its_commands_as_written(cli):
    assert not forked_cli._forkable([cli, "--version"], {})


def test_a_timeout_kills_the_forked_command(cli, tmp_path):
    args = ["evolve", "--preset", "default", "--population", "2000", "--generations", "50", "--quiet", "--no-report",
            "--out", str(tmp_path / "slow")]
    with pytest.raises(subprocess.TimeoutExpired):
        forked_cli.run([cli, *args], capture_output=True, timeout=0.5)
