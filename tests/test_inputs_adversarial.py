"""Inputs that once misled: genome files that are no files, too large or ambiguous; settings that change
nothing; a progress line too narrow for its statistics; errors that named the wrong fix.

The command line's cases run the installed command in a subprocess and check its exit status, its one
line on stderr and that nothing was written; the API's raise exceptions that speak of the API.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import brachiate
from brachiate.evolution import ConfigError, preset, resolve
from brachiate.evolution.config import EvolveConfig, Mutation, Selection
from brachiate.genome_file import MAX_BYTES, GenomeFileError, read_genome_file
from brachiate.runs import RunFolderError

from .test_bad_input import GENOME, refused, snapshot


def small_run(folder: Path) -> Path:
    """A finished run of 4 brachiators over 1 generation, in `folder`."""
    brachiate.evolve(dataclasses.replace(preset("paper"), population=4, generations=1), out=folder)
    return folder


# --- genome files that are no regular file, too large, or hold a key twice ---------------------------------

def test_a_sparse_genome_file_of_2_gb_is_refused_by_its_size_before_it_is_read(cli, tmp_path):
    big = tmp_path / "big" / "g.json"  # beside the command's folder, whose every file `refused` reads
    big.parent.mkdir()
    with open(big, "wb") as f:
        f.truncate(2**31)  # sparse: no disk used
    (tmp_path / "work").mkdir()
    line = refused(cli, tmp_path / "work", "simulate", str(big))
    assert f"{big}: is 2.15 GB, too large for a genome file (at most 1 MB" in line
    assert big.stat().st_size == 2**31


def test_the_size_bound_leaves_a_real_best_json_far_below_it(tmp_path):
    doc = {**GENOME, "body": brachiate.Body().to_dict(), "simulation": brachiate.Settings().to_dict(),
           "measures": {"distance": 1.0}, "generation": 52, "index": 3}
    assert len(json.dumps(doc, indent=2)) < MAX_BYTES / 100
    (tmp_path / "g.json").write_text("{" + " " * (MAX_BYTES - 2) + "}")  # just at the bound: read, then judged
    with pytest.raises(GenomeFileError, match='expected an object with key "genome"'):
        read_genome_file(tmp_path / "g.json")
    (tmp_path / "g.json").write_text("{" + " " * (MAX_BYTES - 1) + "}")  # one byte more
    with pytest.raises(GenomeFileError, match="is 1 MB, too large for a genome file"):
        read_genome_file(tmp_path / "g.json")


@pytest.mark.parametrize("command", ["simulate", "periodic"])
def test_a_fifo_is_named_and_never_blocks(cli, tmp_path, command):
    os.mkfifo(tmp_path / "g.json")  # no writer: opening it to read would wait for ever
    line = refused(cli, tmp_path, command, "g.json", timeout=120)
    assert "g.json: not a regular file (a FIFO)" in line


def test_a_device_is_named(cli, tmp_path):
    assert "/dev/zero: not a regular file (a character device)" in refused(cli, tmp_path, "simulate", "/dev/zero")


def test_a_folder_is_named_and_a_run_folders_best_json_offered(cli, tmp_path):
    (tmp_path / "plain").mkdir()
    assert refused(cli, tmp_path, "simulate", "plain").endswith("plain: is a folder, not a genome file\n")
    run = tmp_path / "runs" / "small"
    run.mkdir(parents=True)
    (run / "config.toml").write_text("")
    assert "a run folder with no best.json yet" in refused(cli, tmp_path, "simulate", "runs/small")
    (run / "best.json").write_text(json.dumps(GENOME))
    line = refused(cli, tmp_path, "simulate", "runs/small")
    assert "runs/small: is a folder, not a genome file (its best brachiator is runs/small/best.json)" in line
    r = subprocess.run([cli, "simulate", "runs/small/best.json", "--json"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and "distance" in json.loads(r.stdout), r.stderr  # the advice is right


@pytest.mark.parametrize("where, text", [
    ("genome", '{"genome": [1, 2], "genome": ' + json.dumps(GENOME["genome"]) + "}"),
    ("arm_length", '{"genome": ' + json.dumps(GENOME["genome"]) + ', "body": {"arm_length": 1.37, '
                   '"arm_length": 0.92}}'),
])
def test_a_key_given_twice_is_refused_by_name(cli, tmp_path, where, text):
    (tmp_path / "g.json").write_text(text)
    assert f'g.json: duplicate key "{where}"' in refused(cli, tmp_path, "simulate", "g.json")


def test_the_api_reads_a_genome_file_as_the_command_does(tmp_path):
    path = tmp_path / "g.json"
    path.write_text(json.dumps({**GENOME, "body": brachiate.get_body("gibbon").to_dict()}))
    gf = brachiate.read_genome_file(path)
    assert gf.genome == tuple(GENOME["genome"]) and gf.body.arm_length == 0.92 and gf.settings is None
    with pytest.raises(brachiate.GenomeFileError, match="is a folder"):
        brachiate.read_genome_file(tmp_path)


# --- settings that would change nothing ---------------------------------------------------------------------

def test_a_mutation_rate_without_mutation_is_refused_as_one_line(cli, tmp_path):
    line = refused(cli, tmp_path, "evolve", "--preset", "paper", "--set", "mutation.rate=0.3", "--out", "run")
    assert ("--set: [mutation] rate changes nothing: it is read only with [mutation] kind gaussian, and kind "
            "is 'none'") in line


@pytest.mark.parametrize("assignment, words", [
    ("mutation.scale=0.2", "[mutation] scale changes nothing"),
    ("selection.tournament_size=4", "[selection] tournament_size changes nothing: it is read only with "
                                    "[selection] parents tournament, and parents is 'uniform'"),
    ("selection.reserve_share=0.5", "[selection] reserve_share changes nothing"),
])
def test_every_switched_off_setting_is_refused(assignment, words):
    with pytest.raises(ConfigError, match=words.replace("[", r"\[").replace("]", r"\]")):
        resolve(preset_name="paper", assignments=[assignment])


def test_a_switched_setting_is_taken_with_its_switch_and_at_the_presets_value():
    on = resolve(preset_name="paper", assignments=["mutation.kind=gaussian", "mutation.rate=0.3"])
    assert on.mutation.rate == 0.3
    assert resolve(preset_name="default", assignments=["mutation.kind=none"]).mutation.kind == "none"
    assert resolve(preset_name="paper", assignments=["mutation.rate=0.1"]).mutation.rate == 0.1  # the preset's
    t = resolve(assignments=["selection.parents=tournament", "selection.tournament_size=4"])
    assert t.selection.tournament_size == 4


def test_the_api_and_a_sweep_refuse_it_too(tmp_path):
    before = snapshot(tmp_path)
    with pytest.raises(ConfigError, match=r"config: \[mutation\] rate changes nothing"):
        brachiate.evolve(EvolveConfig(mutation=Mutation(rate=0.3), population=4, generations=1),
                         out=tmp_path / "run")
    with pytest.raises(ConfigError, match=r"\[selection\] tournament_size changes nothing"):
        brachiate.evolve(EvolveConfig(selection=Selection(tournament_size=5), population=4, generations=1))
    assert snapshot(tmp_path) == before
    from brachiate import sweep

    f = tmp_path / "s.toml"
    f.write_text('preset = "paper"\n[mutation]\nrate = 0.2\n[grid]\nseed = [0, 1]\n')
    with pytest.raises(ConfigError, match=r"\[mutation\] rate changes nothing"):
        sweep.read_sweep(f)


@pytest.mark.parametrize("name", ["paper", "default", "gibbon", "best"])
def test_every_presets_config_toml_is_taken_again(tmp_path, name):
    """A run's config.toml holds every key, the switched-off ones at the preset's values: `evolve --config`
    of it starts the same run."""
    from brachiate.evolution.run import config_toml

    config = dataclasses.replace(preset(name), population=8, generations=2)
    (tmp_path / "config.toml").write_bytes(config_toml(config))
    assert resolve(config_file=tmp_path / "config.toml") == config


# --- the progress line, and the default folder's name ---------------------------------------------------------

def on_a_terminal(cli, cwd: Path, *args: str, columns: int) -> tuple[int, str]:
    """`brachiate ARGS` with its stderr on a pseudo-terminal `columns` wide (COLUMNS too, which rich reads
    first): its exit status and what the terminal shows, escape sequences left out."""
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, columns, 0, 0))
    env = {**os.environ, "COLUMNS": str(columns), "LINES": "24"}
    with subprocess.Popen([cli, *args], cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                          stderr=slave) as p:
        os.close(slave)
        shown = b""
        while True:  # read as it comes: a full terminal buffer would stop the command
            try:
                chunk = os.read(master, 65536)
            except OSError:  # EIO: the command has closed the terminal
                break
            if not chunk:
                break
            shown += chunk
        status = p.wait(timeout=300)
    os.close(master)
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b\][^\x07]*\x07", "", shown.decode("utf-8", "replace"))
    return status, text


def test_at_80_columns_the_generation_count_stays_and_the_statistics_are_cut(cli, tmp_path):
    status, text = on_a_terminal(cli, tmp_path, "evolve", "--population", "4", "--generations", "2", "--seed", "7",
                                 "--no-report", columns=80)
    assert status == 0, text
    lines = [line for line in re.split(r"[\r\n]+", text) if line.startswith("gen")]
    assert lines and all(re.match(r"gen [012]/2 ", line) for line in lines), text
    assert lines[-1].startswith("gen 2/2 "), text
    assert all(len(line) <= 80 for line in lines), text
    assert "longest" in lines[-1] and re.search(r"… \d+:\d\d:\d\d *$", lines[-1]), lines[-1]  # cut, time kept
    # the default folder: the preset and the seed, no repeated algorithm
    assert (tmp_path / "runs" / "paper-seed7" / "best.json").is_file()
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["paper-seed7"]


def test_the_default_folder_names_the_algorithm_only_where_it_is_not_the_presets():
    assert preset("paper").name == "paper-seed0"
    assert dataclasses.replace(preset("best"), seed=3).name == "best-seed3"
    assert dataclasses.replace(preset("default"), algorithm="nsga2").name == "default-nsga2-seed0"
    assert dataclasses.replace(preset("paper"), algorithm="random", seed=2).name == "paper-random-seed2"


# --- the API's errors name the API's fix -----------------------------------------------------------------------

def test_evolve_into_a_run_folder_names_resume_and_resume_takes_it(tmp_path):
    run = small_run(tmp_path / "run")
    before = snapshot(tmp_path)
    with pytest.raises(RunFolderError) as e:
        brachiate.evolve(dataclasses.replace(preset("paper"), population=4, generations=1), out=run)
    text = str(e.value)
    assert f"brachiate.evolution.resume({str(run)!r})" in text and "out=" in text, text
    assert "--out" not in text and "--resume" not in text, text  # no command-line flag
    assert snapshot(tmp_path) == before
    assert brachiate.evolution.resume(run).evaluations == 4  # the advice works: the finished run read back


def test_the_command_line_still_names_its_flags(cli, tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "x").write_text("")
    line = refused(cli, tmp_path, "evolve", "--out", "run")
    assert "run: not empty (choose another --out, or --resume it if it is a run)" in line


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
