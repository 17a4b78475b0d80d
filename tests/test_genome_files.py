"""A GENOME.json that says what it was simulated with is simulated with that (its body and simulation
settings, not the defaults); a flag that contradicts the file is an error; a bare genome takes the flags."""

from __future__ import annotations

import dataclasses
import json
import subprocess

import pytest

import brachiate
from brachiate.evolution import preset


@pytest.mark.parametrize("name", ["paper", "default", "gibbon"])
def test_every_presets_best_json_round_trips_through_simulate(cli, tmp_path, name):
    config = dataclasses.replace(preset(name), population=12, generations=2, seed=2)
    if name == "default":  # and a custom body and simulation, which no flag could reproduce
        config = dataclasses.replace(config, body=dataclasses.replace(config.body, arm_length=1.1),
                                     simulation=dataclasses.replace(config.simulation, max_swings=30))
    run = brachiate.evolve(config, out=tmp_path / "run")
    best = tmp_path / "run" / "best.json"
    r = subprocess.run([cli, "simulate", str(best), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    for k, v in run.best["measures"].items():
        assert got[k] == v, k
    r = subprocess.run([cli, "periodic", str(best), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_a_flag_that_contradicts_the_file_is_an_error(cli, tmp_path):
    config = dataclasses.replace(preset("gibbon"), population=8, generations=1)
    brachiate.evolve(config, out=tmp_path / "run")
    best = str(tmp_path / "run" / "best.json")
    for args, words in ((["--body", "paper"], "--body paper conflicts"), (["--dt", "0.001"], "--dt 0.001 conflicts")):
        for cmd in (["simulate"], ["periodic"]) if args[0] == "--body" else (["simulate"],):
            r = subprocess.run([cli, *cmd, best, *args], capture_output=True, text=True)
            assert r.returncode == 2 and r.stdout == "", r.stderr
            assert r.stderr.count("\n") == 1 and words in r.stderr, r.stderr
    r = subprocess.run([cli, "simulate", best, "--body", "gibbon", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr  # agreeing with the file is fine


def test_a_bare_genome_takes_the_flags(cli, tmp_path):
    g = tmp_path / "g.json"
    g.write_text(json.dumps({"genome": [0.5, 0.0, 0.0] + [0.0] * 22}))
    for body in ("paper", "gibbon"):
        r = subprocess.run([cli, "simulate", str(g), "--body", body, "--json"], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["distance"] == brachiate.simulate(json.loads(g.read_text())["genome"],
                                                                      body=body).distance
    g.write_text(json.dumps({"genome": [0.5, 0.0, 0.0] + [0.0] * 22, "body": {"arm_length": -1}}))
    r = subprocess.run([cli, "simulate", str(g)], capture_output=True, text=True)
    assert r.returncode == 2 and '"body" is not a body' in r.stderr and r.stderr.count("\n") == 1
