"""`brachiate export --format mjcf`: MuJoCo loads the file, its viewer has geoms to show, and the
model driven as the file says replays the genome's first swing as `brachiate.simulate` runs it."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import brachiate
from brachiate.genome import split
from brachiate.validation import export

from .conftest import load_vectors

CASES = {c["name"]: c for c in load_vectors()["cases"]}
REPLAY_TOL = 1e-6  # the bar; MuJoCo's RK4 on the same model agrees to about 1e-14 (test_mujoco: 1e-9)


def first_swing(genome, body, settings):
    """Our trajectory of the first swing (every step's end up to the grab) and the grab's time."""
    ours = brachiate.simulate(genome, body=body, settings=settings, record=True, record_every=1)
    assert ours.grabs, "the case must make at least one grab"
    tr, t_grab = ours.trajectory, ours.grabs[0].t
    n = int(np.sum(tr.t < t_grab))  # samples before the grab: all at step ends
    return tr, n, t_grab


@pytest.mark.parametrize("name, body", [("complete_paperlike_T2", "paper"), ("complete_longest_T10", "paper"),
                                        ("random_21_T1", "paper"), ("random_134_T2", "gibbon")])
def test_the_exported_model_replays_the_first_swing(tmp_path, name, body):
    mujoco = pytest.importorskip("mujoco")
    genome = CASES[name]["genome"]
    settings = brachiate.Settings()
    path = tmp_path / "model.xml"
    path.write_text(export.mjcf_of(genome, body=body, settings=settings))
    model = mujoco.MjModel.from_xml_path(str(path))  # loaded from the file alone
    assert model.opt.timestep == settings.dt and model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    rp = export.replay(model)
    tr, n, t_grab = first_swing(genome, body, settings)
    assert n > 100
    np.testing.assert_array_equal(rp.t[:n], tr.t[:n])
    ours = np.stack([tr.phi_s[:n], tr.theta[:n], tr.phi_f[:n]], axis=1)
    rates = np.stack([tr.omega_s[:n], tr.omega_t[:n], tr.omega_f[:n]], axis=1)
    assert np.max(np.abs(rp.angles[:n] - ours)) < REPLAY_TOL
    assert np.max(np.abs(rp.rates[:n] - rates)) < REPLAY_TOL
    # the swing ends in the same step: the free hand, having been below the ceiling, comes back up to it
    h = rp.free_hand_height
    assert (h[1:n] < 0).any() and h[n - 1] < 0 <= h[n] and rp.t[n - 1] < t_grab <= rp.t[n]


def test_the_model_has_geoms_to_show_and_the_bodys_inertia(tmp_path):
    mujoco = pytest.importorskip("mujoco")
    body = brachiate.get_body("gibbon")
    model = mujoco.MjModel.from_xml_string(export.mjcf_of(CASES["random_21_T1"]["genome"], body=body))
    geoms = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i): int(model.geom_type[i])
             for i in range(model.ngeom)}
    capsule, box = int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_BOX)
    assert geoms == {"ceiling": box, "support_arm": capsule, "torso": capsule, "free_arm": capsule}
    assert (model.geom_rgba[:, 3] > 0).all() and (model.geom_size[:, 0] > 0).all()  # drawn, not invisible
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "support_arm")
    assert np.isclose(2 * model.geom_size[i, 1], body.arm_length)  # a capsule's half-length
    assert np.isclose(model.body_mass.sum(), body.total_mass)  # the geoms add no mass
    torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso")
    assert np.isclose(model.body_inertia[torso][1], body.torso_inertia)
    assert model.nkey == 1 and model.nu == 2 and model.na == 2


def test_the_file_holds_the_gait_as_data():
    genome = np.array(CASES["complete_paperlike_T2"]["genome"])
    settings = brachiate.Settings()
    table = export.schedule(genome, settings)
    assert table.shape == (11, 5)
    _, a, b = split(genome)
    h = settings.knot_dt
    # on every knot interval the row's line reaches the next knot's torque
    np.testing.assert_allclose(table[:-1, 1] + h * table[:-1, 3], a[1:], rtol=0, atol=1e-15)
    np.testing.assert_allclose(table[:-1, 2] + h * table[:-1, 4], b[1:], rtol=0, atol=1e-15)
    assert (table[-1, 1:] == 0).all() and table[-1, 0] == pytest.approx(1.5)  # zero after the last knot
    xml = export.mjcf_of(genome, settings=settings)
    assert f'data="{" ".join(repr(float(x)) for x in genome)}"' in xml  # the genome, to the bit


def test_writing_needs_no_mujoco():
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "from brachiate.validation.export import mjcf_of\n"
            "print(len(mjcf_of([0.5] + [0.0] * 24)))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and int(r.stdout) > 1000, r.stderr


def test_the_api_refuses_a_bad_genome():
    with pytest.raises(brachiate.GenomeError):
        export.mjcf_of([0.5] * 24)
    with pytest.raises(brachiate.GenomeError):
        export.mjcf_of([float("nan")] + [0.0] * 24)
    with pytest.raises(brachiate.BodyError):
        export.mjcf_of([0.5] + [0.0] * 24, body="orangutan")


def test_the_command_exports_the_files_body_and_step(cli, tmp_path, small_best):
    mujoco = pytest.importorskip("mujoco")
    r = subprocess.run([cli, "export", str(small_best), "--format", "mjcf", "--out", str(tmp_path / "g.xml")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert r.stdout.strip() == f"export: {tmp_path / 'g.xml'}"
    doc = json.loads(small_best.read_text())
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "g.xml"))
    body = brachiate.Body.from_dict(doc["body"])
    assert np.isclose(model.body_mass.sum(), body.total_mass) and body.arm_length == 0.92  # gibbon, not paper
    assert model.opt.timestep == doc["simulation"]["dt"]
    # by default, beside the genome file
    r = subprocess.run([cli, "export", str(small_best)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and small_best.with_suffix(".xml").is_file(), r.stderr


@pytest.fixture
def small_best(tmp_path):
    """A best.json of the gibbon body, as a run writes it (its body and simulation settings)."""
    genome = CASES["complete_paperlike_T2"]["genome"]
    doc = {"genome": genome, "body": brachiate.get_body("gibbon").to_dict(),
           "simulation": brachiate.Settings(dt=0.001).to_dict()}
    p = tmp_path / "best.json"
    p.write_text(json.dumps(doc))
    return p


BAD = {
    "missing file": (["absent.json"], "absent.json: no such file"),
    "not JSON": (["bad.json"], "bad.json: not JSON"),
    "no genome": (["empty.json"], 'expected an object with key "genome"'),
    "short genome": (["short.json"], "has 24 numbers, expected 25"),
    "unknown format": (["g.json", "--format", "urdf"], "'urdf' is not one of 'mjcf'"),
    "out is a folder": (["g.json", "--out", "."], "is a folder"),
    "out under a file": (["g.json", "--out", "g.json/m.xml"], "cannot be written"),
    "body conflicts": (["gibbon.json", "--body", "paper"], "--body paper conflicts"),
}


@pytest.mark.parametrize("case", BAD)
def test_bad_input_is_one_line_and_exit_2(cli, tmp_path, case):
    (tmp_path / "bad.json").write_text('{"genome": [0.5,')
    (tmp_path / "empty.json").write_text("{}")
    (tmp_path / "short.json").write_text(json.dumps({"genome": [0.5] * 24}))
    (tmp_path / "g.json").write_text(json.dumps({"genome": [0.5] + [0.0] * 24}))
    (tmp_path / "gibbon.json").write_text(json.dumps({"genome": [0.5] + [0.0] * 24,
                                                      "body": brachiate.get_body("gibbon").to_dict()}))
    before = sorted(p.name for p in tmp_path.iterdir())
    args, words = BAD[case]
    r = subprocess.run([cli, "export", *args], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert r.returncode == 2 and r.stdout == "", (r.returncode, r.stderr)
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("brachiate: error: ") and words in lines[0], r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
