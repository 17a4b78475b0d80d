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
