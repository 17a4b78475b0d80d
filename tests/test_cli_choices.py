"""Presets, bodies and algorithms are typer choices: `--help` lists them, and any other value is
one line naming them, exit status 2, nothing written. The algorithms are the registry's, whatever it holds."""

from __future__ import annotations

import subprocess

import pytest

from brachiate.body import PRESETS
from brachiate.evolution.algorithms import ALGORITHM_CLASSES
from brachiate.evolution.config import PRESET_NAMES

CHOICES = {
    ("evolve", "--preset"): tuple(PRESET_NAMES),
    ("evolve", "--algorithm"): tuple(ALGORITHM_CLASSES),
    ("simulate", "--body"): tuple(PRESETS),
    ("periodic", "--body"): tuple(PRESETS),
    ("passive", "--body"): tuple(PRESETS),
}


@pytest.mark.parametrize("command, option", CHOICES)
def test_help_lists_the_choices(cli, command, option):
    r = subprocess.run([cli, command, "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert f"{option} <{'|'.join(CHOICES[command, option])}>" in r.stdout, r.stdout


@pytest.mark.parametrize("command, option", CHOICES)
def test_an_unknown_choice_is_one_line_naming_the_allowed_values(cli, tmp_path, command, option):
    (tmp_path / "g.json").write_text('{"genome": [0.5' + ", 0" * 24 + "]}")
    args = {"evolve": ["--out", "X", "--quiet"], "simulate": ["g.json"], "periodic": ["g.json"], "passive": []}
    r = subprocess.run([cli, command, *args[command], option, "orangutan"], capture_output=True, text=True,
                       cwd=tmp_path, timeout=60)
    assert r.returncode == 2 and r.stdout == "", r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("brachiate: error: "), r.stderr
    allowed = ", ".join(repr(name) for name in CHOICES[command, option])
    assert f"Invalid value for '{option}': 'orangutan' is not one of {allowed}." in lines[0], lines[0]
    assert "Value error" not in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.json"]  # nothing written


def test_a_listed_choice_is_taken(cli, tmp_path):
    (tmp_path / "g.json").write_text('{"genome": [0.5' + ", 0" * 24 + "]}")
    r = subprocess.run([cli, "simulate", "g.json", "--body", "gibbon", "--json"], capture_output=True, text=True,
                       cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr


def test_the_command_lines_synopsis_names_every_algorithm():
    import re
    from pathlib import Path

    from brachiate.evolution.config import ALGORITHMS

    synopsis = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text(encoding="utf-8")
    listed = re.search(r"--algorithm ([a-z0-9|]+)\]", synopsis)
    assert listed is not None and listed.group(1).split("|") == list(ALGORITHMS)
