"""The periodicity–efficiency frontier's parts: the capped ε-constraint objective on a case where the cap
binds, the MAP-Elites adapter on a tiny archive (deterministic given its seed), and a cap or descriptor
out of range, through the API and through the study's command."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from brachiate.evolution.algorithms.epscma import cap_excess, check_periodicity_cap, eps_constraint_fitness
from brachiate.evolution.illumination import DescriptorError, Grid, Illumination
from brachiate.genome import GenomeBounds

ROOT = Path(__file__).resolve().parents[1]
C = 164.4

# three genomes at D >= 0.9 C and one short: A the most efficient but above the cap, B below it
D = np.array([0.99, 0.95, 0.92, 0.5]) * C
ETA = np.array([8.8, 6.0, 2.0, 20.0])
P = np.array([550.0, 25.0, 3.0, 2.0])


def best(**kw) -> int:
    return int(np.argmin(eps_constraint_fitness(("level", 0.9), D, ETA, C, **kw)))


def test_the_cap_binds_where_the_best_is_above_it():
    assert best() == 0  # no cap: A
    assert best(periodicity=P, periodicity_cap=math.inf) == 0  # +inf is no cap
    assert best(periodicity=P, periodicity_cap=600.0) == 0  # a cap above A's P does not bind
    assert best(periodicity=P, periodicity_cap=30.0) == 1  # it binds: B, the best below it
    assert best(periodicity=P, periodicity_cap=10.0) == 2
    f = eps_constraint_fitness(("level", 0.9), D, ETA, C, periodicity=P, periodicity_cap=10.0)
    # every genome above the cap ranks below every feasible one, and the further above, the lower
    assert f[2] < 0 < 1 < f[1] < f[0]
    # the short genome under the cap ranks below all of them: a run cut short does not win by its low P
    assert f[3] > f[0]


def test_without_a_cap_the_objective_is_unchanged_to_the_bit():
    for kind in (("distance", None), ("product", None), ("level", 0.95)):
        a = eps_constraint_fitness(kind, D, ETA, C)
        b = eps_constraint_fitness(kind, D, ETA, C, periodicity=P)
        assert a.tobytes() == b.tobytes()


def test_a_periodicity_that_is_not_a_number_is_above_every_cap():
    x = cap_excess([np.nan, np.inf, 5.0, 50.0], 10.0)
    assert x[0] == x[1] > x[3] > x[2] == 0.0


@pytest.mark.parametrize("cap", [0.0, -1.0, float("nan"), "ten", True])
def test_a_cap_out_of_range_names_the_value_and_its_range(cap):
    with pytest.raises(ValueError, match=r"periodicity cap .* is out of range: it must be a number > 0"):
        check_periodicity_cap(cap)
    with pytest.raises(ValueError, match="periodicity cap"):
        eps_constraint_fitness(("level", 0.9), D, ETA, C, periodicity=P, periodicity_cap=cap)


def test_a_cap_needs_the_periodicities():
    with pytest.raises(ValueError, match="periodicity="):
        eps_constraint_fitness(("level", 0.9), D, ETA, C, periodicity_cap=10.0)


# --- MAP-Elites on a tiny archive: a made-up brachiator, measured without simulation -------------------

BOUNDS = GenomeBounds()


def fake_evaluate(X):
    """Distance, efficiency and periodicity as smooth functions of the genome (no simulation)."""
    u = (np.asarray(X) - BOUNDS.lower) / (BOUNDS.upper - BOUNDS.lower)
    d = C * np.clip(u[:, 3], 0, 1)
    return {"distance": d, "efficiency": 10 * u[:, 4] * (1 - u[:, 5]), "periodicity": 10 ** (4 * u[:, 5]),
            "swings": np.full(len(X), 60), "stop_reason": np.full(len(X), "complete", dtype=object)}


def illuminate(seed: int, budget: int = 240):
    rng = np.random.default_rng(0)
    X0 = BOUNDS.lower + rng.uniform(size=(6, 25)) * (BOUNDS.upper - BOUNDS.lower)
    il = Illumination(fake_evaluate, BOUNDS, C, start=(X0, fake_evaluate(X0)), seed=seed,
                      grid=Grid(log_periodicity=(0.0, 4.0), distance=(0.0, 1.0), cells=(4, 4)), batch=12)
    il.run(budget)
    return il


def test_map_elites_is_deterministic_given_its_seed():
    a, b, c = illuminate(1), illuminate(1), illuminate(2)
    Xa, ma = a.elites()
    Xb, mb = b.elites()
    Xc, _ = c.elites()
    assert Xa.tobytes() == Xb.tobytes() and ma["efficiency"].tobytes() == mb["efficiency"].tobytes()
    assert Xa.shape != Xc.shape or Xa.tobytes() != Xc.tobytes()
    assert a.evaluations == 240 and 6 + 240 == len(a.evaluated()[0])


def test_the_elites_are_the_best_of_their_cells_as_simulated():
    il = illuminate(3)
    X, m = il.elites()
    assert 1 < len(X) <= 16
    again = fake_evaluate(X)
    assert np.array_equal(again["efficiency"], m["efficiency"])  # each elite's measures are its own
    cells = il.archive.index_of(il.grid.descriptors(m["periodicity"], m["distance"], C))
    assert len(set(cells.tolist())) == len(X)  # one a cell
    Xall, mall = il.evaluated()
    call = il.archive.index_of(il.grid.descriptors(mall["periodicity"], mall["distance"], C))
    u = mall["efficiency"] / (mall["efficiency"] + 1)
    for cell, e in zip(cells, m["efficiency"], strict=True):
        assert e / (e + 1) == pytest.approx(u[call == cell].max())  # nothing better was found in its cell


@pytest.mark.parametrize("grid, word", [
    ({"log_periodicity": (2.0, 1.0)}, "log10 periodicity range"),
    ({"log_periodicity": (0.0, float("inf"))}, "log10 periodicity range"),
    ({"distance": (0.5, 1.2)}, "distance range"),
    ({"cells": (0, 4)}, "grid cells"),
])
def test_a_descriptor_out_of_range_names_the_value_and_its_range(grid, word):
    with pytest.raises(DescriptorError, match=f"{word} .* is out of range"):
        Grid(**grid)


@pytest.mark.parametrize("args, says", [
    (["--caps", "inf,0"], "periodicity cap 0.0 is out of range: it must be a number > 0"),
    (["--bands", "1.5"], "band 1.5 is out of range"),
])
def test_the_study_command_refuses_a_cap_or_band_out_of_range_in_one_line(args, says, tmp_path):
    env = {**os.environ, "PYTHONPATH": f"{ROOT / 'src'}{os.pathsep}{ROOT}"}
    r = subprocess.run([sys.executable, "-m", "studies.frontier", *args, "--work", str(tmp_path / "w"),
                        "--out", str(tmp_path / "o")], cwd=ROOT, env=env, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and lines[0].startswith("python -m studies.frontier: error:")
    assert not (tmp_path / "o").exists() and not (tmp_path / "w").exists()


# --- the cap on the spectral radius of the gait's fixed point ----------------------------------------------

# A efficient but unstable (ρ 1.2), B and C stable, the most efficient of all without a fixed point (NaN)
D4 = np.array([0.99, 0.95, 0.92, 0.98]) * C
ETA4 = np.array([8.8, 6.0, 2.0, 9.5])
RHO4 = np.array([1.2, 0.8, 0.45, np.nan])


def test_the_stability_cap_binds_where_the_best_is_unstable():
    def best_rho(cap):
        return int(np.argmin(eps_constraint_fitness(("level", 0.9), D4, ETA4, C, spectral_radius=RHO4,
                                                    spectral_radius_cap=cap)))

    assert best_rho(math.inf) == 3  # no cap: the most efficient, fixed point or not
    assert best_rho(1.0) == 1 and best_rho(0.9) == 1 and best_rho(0.5) == 2
    f = eps_constraint_fitness(("level", 0.9), D4, ETA4, C, spectral_radius=RHO4, spectral_radius_cap=0.9)
    assert f[1] < f[2] < 0 < 1 < f[0] < f[3]  # above the cap below every feasible one; no fixed point lowest
    # the periodicity cap and the stability cap together: both must hold
    g = eps_constraint_fitness(("level", 0.9), D4, ETA4, C, periodicity=np.array([500.0, 500.0, 5.0, 5.0]),
                               periodicity_cap=100.0, spectral_radius=RHO4, spectral_radius_cap=0.9)
    assert int(np.argmin(g)) == 2 and (g[[0, 1, 3]] > 1).all()


def test_without_a_stability_cap_the_objective_is_unchanged_to_the_bit():
    for kind in (("distance", None), ("product", None), ("level", 0.95)):
        a = eps_constraint_fitness(kind, D4, ETA4, C)
        b = eps_constraint_fitness(kind, D4, ETA4, C, spectral_radius=RHO4)
        assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("cap", [0.0, -1.0, float("nan"), "one", True])
def test_a_stability_cap_out_of_range_names_the_value_and_its_range(cap):
    from brachiate.evolution.algorithms.epscma import check_spectral_radius_cap

    with pytest.raises(ValueError, match=r"spectral radius cap .* is out of range: it must be a number > 0"):
        check_spectral_radius_cap(cap)
    with pytest.raises(ValueError, match="spectral radius cap"):
        eps_constraint_fitness(("level", 0.9), D4, ETA4, C, spectral_radius=RHO4, spectral_radius_cap=cap)
    with pytest.raises(ValueError, match="spectral_radius="):
        eps_constraint_fitness(("level", 0.9), D4, ETA4, C, spectral_radius_cap=0.9)


def test_the_study_refuses_a_stability_cap_out_of_range_in_one_line(tmp_path, capsys):
    from studies.frontier import main

    rc = main(["--measures", "spectral_radius", "--caps", "inf,1.5,-0.5", "--work", str(tmp_path / "w"),
               "--out", str(tmp_path / "o")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1
    assert "spectral radius cap -0.5 is out of range: it must be a number > 0" in lines[0]
    assert not (tmp_path / "o").exists() and not (tmp_path / "w").exists()


def test_map_elites_elites_round_trip_in_the_reference_fronts_format(tmp_path):
    """Elites confirmed at dt/4, kept in a part's JSON, written as a front file: load_front reads them back
    with their genomes, measures, confirm columns and the part they came from."""
    import json
    from types import SimpleNamespace

    from studies.frontier import elites_doc, write_elites
    from studies.frontier.search import confirmed_elites

    import brachiate
    from brachiate.analysis.fronts import load_front

    ref = load_front(ROOT / "results" / "fronts" / "torque_max_1.parquet")
    X = ref.X[[0, 3, 6, 9]]  # short runs: cheap to confirm
    m = brachiate.evaluate(X, body=ref.body, settings=ref.settings)
    e = confirmed_elites((X, m), body=ref.body, settings=ref.settings)
    assert len(e["X"]) + e["rejected"] == 4 and len(e["X"]) >= 1
    part = json.loads(json.dumps({"spec": {"measure": "paper", "seed": 7}, "elites": elites_doc(e)}))
    args = SimpleNamespace(front="torque_max_1", out=tmp_path, table="t")
    path = write_elites([part], args, {"command": "test", "commit": "none"})
    back = load_front(path)
    order = np.lexsort((-e["measures"]["efficiency"], e["measures"]["distance"]))
    assert back.X.tobytes() == e["X"][order].tobytes()
    for k in ("distance", "efficiency", "periodicity", "swings"):
        assert np.array_equal(back.measures[k], np.asarray(e["measures"][k])[order])
    assert list(back.columns["method"]) == ["map-elites paper s7"] * len(e["X"])
    assert back.columns["confirmed"].all() and back.metadata["parts"][0]["elites"] == len(e["X"])
