"""The `brachiate simulate` contract, run as the installed command in a subprocess."""

from __future__ import annotations

import json
import subprocess

import pytest

from .conftest import load_vectors

CASES = {c["name"]: c for c in load_vectors()["cases"]}
KEYS = {"distance", "energy", "energy_total", "efficiency", "periodicity", "cost_of_transport", "swings",
        "stop_reason", "sim_time", "grabs"}


def run(cli, *args):
    return subprocess.run([cli, *args], capture_output=True, text=True, timeout=120)


def write(tmp_path, content, name="g.json"):
    p = tmp_path / name
    p.write_text(content if isinstance(content, str) else json.dumps(content))
    return str(p)


def test_json_output_is_the_contract(cli, tmp_path):
    case = CASES["fails_backward"]
    out = run(cli, "simulate", write(tmp_path, {"genome": case["genome"], "note": "ignored"}), "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert set(doc) == KEYS
    assert doc["stop_reason"] == "backward" and doc["swings"] == 3
    assert abs(doc["distance"] - case["expected"]["distance"]) < 1e-6
    assert [set(g) for g in doc["grabs"]] == [{"t", "x", "alpha", "theta", "omega"}] * 3
    assert out.stdout.count("\n") == 1  # exactly one JSON object


def test_non_finite_numbers_are_strings(cli, tmp_path):
    out = run(cli, "simulate", write(tmp_path, {"genome": CASES["fails_ceiling"]["genome"]}), "--json")
    doc = json.loads(out.stdout)
    assert doc["cost_of_transport"] == "inf" and doc["stop_reason"] == "ceiling"


def test_gibbon_body_and_table_output(cli, tmp_path):
    path = write(tmp_path, {"genome": CASES["complete_paperlike_T2"]["genome"]})
    paper = json.loads(run(cli, "simulate", path, "--json").stdout)
    gibbon = json.loads(run(cli, "simulate", path, "--body", "gibbon", "--json").stdout)
    assert paper["distance"] != gibbon["distance"]
    table = run(cli, "simulate", path)
    assert table.returncode == 0 and "distance" in table.stdout and "complete" in table.stdout


BAD = {
    "missing file": (None, "no such file"),
    "not json": ("{genome: [1, 2", "not JSON"),
    "no genome": ({"genes": [0] * 25}, '"genome"'),
    "not an object": ([0] * 25, '"genome"'),
    "wrong length": ({"genome": [0.0] * 24}, "24 numbers"),
    "a non-number": ({"genome": [0.0] * 24 + ["x"]}, "[24] is not a number"),
    "a boolean": ({"genome": [True] + [0.0] * 24}, "[0] is not a number"),
    "a non-finite number": ('{"genome": [0.5, NaN' + ", 0" * 23 + "]}", "[1] is not finite"),
    "an infinite number": ('{"genome": [Infinity' + ", 0" * 24 + "]}", "[0] is not finite"),
}


@pytest.mark.parametrize("name", BAD)
def test_bad_input_is_one_line_and_exit_2(cli, tmp_path, name):
    content, words = BAD[name]
    path = str(tmp_path / "absent.json") if content is None else write(tmp_path, content)
    out = run(cli, "simulate", path, "--json")
    assert out.returncode == 2
    assert out.stdout == ""
    assert out.stderr.count("\n") == 1 and words in out.stderr, out.stderr
    assert "Traceback" not in out.stderr


def test_unknown_body_is_one_line_and_exit_2(cli, tmp_path):
    out = run(cli, "simulate", write(tmp_path, {"genome": [0.5] + [0.0] * 24}), "--body", "orangutan")
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.count("\n") == 1 and "orangutan" in out.stderr


def test_cli_habits(cli, tmp_path):
    """--version, -h, python -m brachiate, --set, --json with a clean stdout."""
    import json as _json
    import subprocess
    import sys

    r = subprocess.run([cli, "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.startswith("brachiate ")
    r = subprocess.run([sys.executable, "-m", "brachiate", "-h"], capture_output=True, text=True)
    assert r.returncode == 0 and "evolve" in r.stdout
    out = tmp_path / "run"
    r = subprocess.run([cli, "evolve", "--population", "8", "--generations", "2", "--no-report", "--json",
                        "--set", "mutation.kind=gaussian", "--set", "mutation.rate=0.3", "--set", "genome.torque_max=2",
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = _json.loads(r.stdout)  # stdout is the JSON alone: the progress went to stderr
    assert doc["config"]["mutation"] == {"kind": "gaussian", "rate": 0.3, "scale": 0.05}
    assert doc["config"]["genome"]["torque_max"] == 2.0 and doc["folder"] == str(out)
    assert doc["best"]["measures"]["distance"] == doc["last_generation"]["max_distance"]
    r = subprocess.run([cli, "evolve", "--set", "mutation.rte=0.3", "--out", str(tmp_path / "x")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "unknown key 'rte' in [mutation]" in r.stderr and r.stderr.count("\n") == 1
    r = subprocess.run([cli, "evolve", "--set", "mutation", "--out", str(tmp_path / "x")], capture_output=True,
                       text=True)
    assert r.returncode == 2 and "expected KEY=VALUE" in r.stderr
    assert not (tmp_path / "x").exists()


def test_evolve_help_lists_every_algorithm(cli):
    import subprocess

    from brachiate.evolution import ALGORITHMS
    from brachiate.evolution.algorithms import ALGORITHM_CLASSES

    out = " ".join(subprocess.run([cli, "evolve", "--help"], capture_output=True, text=True).stdout.split())
    assert f"--algorithm <{'|'.join(ALGORITHM_CLASSES)}>" in out  # the typer choice, from the registry
    assert set(ALGORITHMS) == set(ALGORITHM_CLASSES)


def test_the_cli_imports_neither_the_analysis_nor_rich_until_a_command_needs_them():
    """cli.py imports the package at its top but keeps `analysis` (matplotlib) and rich inside the commands
    that draw or print, so that `brachiate --help` and a command that needs neither start fast."""
    import sys

    probe = ("import sys\nimport brachiate.cli\n"
             "print(sorted({m.split('.')[0] if m.split('.')[0] != 'brachiate' else '.'.join(m.split('.')[:2])"
             " for m in sys.modules} & {'brachiate.analysis', 'rich', 'matplotlib', 'distributed'}))")
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "[]", (r.stdout, r.stderr)
