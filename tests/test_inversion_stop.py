"""The setting inversion_stop (docs/model.md, Stops): on, a torso that turns over stops the run as `inverted`;
off, it may turn over, and a grab with its hip above its shoulder is a grab."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess

import numpy as np
import pytest

import brachiate
from brachiate import Settings
from brachiate.evolution import ConfigError
from brachiate.evolution import config as cfg
from brachiate.simulation import SettingsError

from .test_stops import genome

OFF = Settings(inversion_stop=False)
#: Arms 0.8 rad apart, torso hanging but turning at −3 rad/s, motor A at a constant 3 N m: the torso turns
#: over in the first swing (the stop, with the setting on); without the stop the brachiator makes 11 grabs,
#: the second with its hip above its shoulder, before a swing times out.
TURNS_OVER = genome(0.8, 0.0, -3.0, a=3.0)


def test_a_torso_that_turns_over_stops_inverted_by_default_and_swings_on_without_the_stop():
    on = brachiate.simulate(TURNS_OVER)
    assert on.stop_reason == "inverted" and on.swings == 0 and 0.0 < on.sim_time < 2.0
    off = brachiate.simulate(TURNS_OVER, settings=OFF)
    assert off.stop_reason == "timeout" and off.swings == 11
    assert off.distance == off.grabs[-1].x > 8.0 and off.energy > 0.0
    assert off.sim_time > on.sim_time


def test_without_the_stop_a_grab_with_its_hip_above_its_shoulder_is_a_grab():
    off = brachiate.simulate(TURNS_OVER, settings=OFF)
    inverted = [k for k, g in enumerate(off.grabs) if math.cos(g.theta) < 0.0]
    assert inverted == [1]  # counted as a swing, and the run goes on from it
    assert off.grabs[1].x > off.grabs[0].x and len(off.grabs) > 2
    # Three grabs, every one of them inverted (a torso swung over from the start): each is a swing.
    flipped = brachiate.simulate(genome(0.8, 0.5, 3.0, a=3.0, b=3.0), settings=OFF)
    assert flipped.swings == 3 and all(math.cos(g.theta) < 0.0 for g in flipped.grabs)
    assert brachiate.simulate(genome(0.8, 0.5, 3.0, a=3.0, b=3.0)).stop_reason == "inverted"


def test_without_the_stop_a_starting_pose_turned_over_starts():
    g = genome(0.8, 2.0, 0.0)  # the torso starts past horizontal
    assert brachiate.simulate(g).sim_time == 0.0
    off = brachiate.simulate(g, settings=OFF)
    assert off.stop_reason != "inverted" and off.sim_time > 0.0 and off.swings > 0


def test_without_the_stop_the_measures_converge_as_the_step_shrinks():
    dts = (5e-3, 2.5e-3, 1.25e-3, 6.25e-4)
    results = [brachiate.simulate(TURNS_OVER, settings=dataclasses.replace(OFF, dt=dt)) for dt in dts]
    assert {(r.stop_reason, r.swings) for r in results} == {("timeout", 11)}
    for name in ("distance", "energy", "periodicity"):
        v = np.array([getattr(r, name) for r in results])
        gaps = np.abs(np.diff(v)) / abs(v[-1])
        assert np.all(gaps[1:] < gaps[:-1] / 4), (name, gaps)  # each halving at least 4× closer
        assert gaps[-1] < 1e-7, (name, gaps)


def test_lanes_and_the_gpu_kernels_body_give_each_brachiator_its_own_result_without_the_stop_too():
    from brachiate import dynamics as dyn
    from brachiate import lanes

    rows = np.array([TURNS_OVER, genome(0.8, 0.5, 3.0, a=3.0, b=3.0), genome(0.8, 2.0, 0.0)])
    batch = brachiate.evaluate(rows, settings=OFF)
    k, s = dyn.model_constants(brachiate.get_body("paper")), OFF.vector(0)
    z, n = np.zeros(lanes.Z_SIZE * len(rows)), len(rows)
    for i, g in enumerate(rows):
        one = brachiate.simulate(g, settings=OFF)
        assert (batch["distance"][i], batch["energy"][i], batch["stop_reason"][i]) == \
            (one.distance, one.energy, one.stop_reason)
        row = np.zeros(dyn.R_SIZE)  # run_lane: what each CUDA thread runs, in lane i of a stride-n array
        lanes.run_lane(g, k, s, row, np.zeros((0, dyn.G_SIZE)), np.zeros((0, dyn.T_SIZE)), z, i, n)
        assert (row[dyn.R_DISTANCE], row[dyn.R_ENERGY], row[dyn.R_SWINGS]) == (one.distance, one.energy, one.swings)


def test_the_setting_is_a_boolean_and_written_only_where_it_is_off():
    assert Settings(inversion_stop=np.bool_(False)).inversion_stop is False
    with pytest.raises(SettingsError, match="inversion_stop must be true or false, got 1"):
        Settings(inversion_stop=1)
    assert "inversion_stop" not in Settings().to_dict()  # config.toml and best.json as before the setting
    assert OFF.to_dict()["inversion_stop"] is False and Settings(**OFF.to_dict()) == OFF
    assert "inversion_stop" not in cfg.preset("paper").to_dict()["simulation"]
    run = cfg.resolve(assignments=["simulation.inversion_stop=false"])
    assert run.simulation.inversion_stop is False and run.to_dict()["simulation"]["inversion_stop"] is False
    assert cfg.from_dict(run.to_dict(), "config.toml") == run
    with pytest.raises(ConfigError, match=r"\[simulation\] inversion_stop must be true or false, got 'no'"):
        cfg.resolve(assignments=["simulation.inversion_stop=no"])


def _simulate(cli, *args):
    return subprocess.run([cli, "simulate", *args], capture_output=True, text=True, timeout=120)


def test_simulate_takes_the_setting_and_refuses_one_that_conflicts_with_the_file(cli, tmp_path):
    path = tmp_path / "g.json"
    path.write_text(json.dumps({"genome": TURNS_OVER.tolist()}))
    r = _simulate(cli, str(path), "--json", "--set", "simulation.inversion_stop=false")
    assert r.returncode == 0 and json.loads(r.stdout)["swings"] == 11
    assert json.loads(_simulate(cli, str(path), "--json").stdout)["stop_reason"] == "inverted"
    held = tmp_path / "held.json"
    held.write_text(json.dumps({"genome": TURNS_OVER.tolist(), "simulation": {"inversion_stop": False}}))
    assert json.loads(_simulate(cli, str(held), "--json").stdout)["swings"] == 11
    for wrong, says in ((["--set", "simulation.inversion_stop=true"], "conflicts with them"),
                        (["--set", "mutation.rate=0.2"], "simulation.KEY=VALUE only")):
        r = _simulate(cli, str(held), *wrong)
        assert r.returncode == 2 and r.stdout == "" and says in r.stderr and r.stderr.count("\n") == 1


@pytest.mark.real_cli
def test_a_setting_that_is_not_a_boolean_is_one_line_and_exit_2_from_the_installed_command(cli, tmp_path):
    r = subprocess.run([cli, "evolve", "--set", "simulation.inversion_stop=1", "--out", str(tmp_path / "run")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr == "brachiate: error: --set: [simulation] inversion_stop must be true or false, got 1\n"
    assert not (tmp_path / "run").exists()
