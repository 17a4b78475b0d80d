"""`brachiate evolve` through the installed command: configs, bad input, the progress and the folder."""

from __future__ import annotations

import subprocess
import tomllib

import pytest

from brachiate.evolution import ConfigError, resolve


def run(cli, *args, cwd=None, report=False):
    extra = [] if report else ["--no-report"]
    return subprocess.run([cli, "evolve", *extra, *args], capture_output=True, text=True, cwd=cwd)


def test_config_file_overrides_the_preset_and_the_command_line_overrides_both(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('preset = "gibbon"\nseed = 4\npopulation = 30\n[mutation]\nrate = 0.2\n[genome]\ntorque_max = 2\n')
    c = resolve(config_file=f, overrides={"seed": 9})
    assert c.preset == "gibbon" and c.body.arm_length == 0.92
    assert (c.seed, c.population, c.generations) == (9, 30, 53)
    assert c.mutation.kind == "gaussian" and c.mutation.rate == 0.2
    assert c.genome.torque_max == 2.0 and c.genome.alpha0 == (0.05, 1.55)


def test_presets():
    assert resolve(preset_name="paper").mutation.kind == "none"
    assert resolve(preset_name="default").mutation.kind == "gaussian"
    g = resolve(preset_name="gibbon")
    assert g.body.arm_length == 0.92 and g.mutation.kind == "gaussian"
    p = resolve()
    assert (p.population, p.generations, p.algorithm) == (100, 53, "paper")


def test_changing_torso_mass_keeps_the_uniform_rod(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[body]\ntorso_mass = 8.0\n")
    assert resolve(config_file=f).body.torso_inertia == pytest.approx(8.0 * 0.5**2 / 12)
    f.write_text("[body]\ntorso_mass = 8.0\ntorso_inertia = 0.3\n")
    assert resolve(config_file=f).body.torso_inertia == 0.3


@pytest.mark.parametrize(
    "text, words",
    [
        ("mutaton = 1\n", ["unknown key 'mutaton'", "mutation"]),
        ("[mutation]\nsigma = 0.1\n", ["unknown key 'sigma' in [mutation]"]),
        ("population = 2\n", ["population must be >= 4"]),
        ("population = 'many'\n", ["population must be an integer"]),
        ("[mutation]\nrate = 1.5\n", ["rate must be within [0, 1]"]),
        ("[genome]\ntorque_max = -1\n", ["torque_max"]),
        ("[genome]\nalpha0 = [1.0, 0.2]\n", ["alpha0"]),
        ("[body]\narm_length = 0\n", ["arm_length"]),
        ("[simulation]\ndt = 0.0007\n", ["must divide"]),
        ("algorithm = 'cmaes'\n", ["algorithm must be one of"]),
        ("[crossover]\nkind = 'sbx'\n", ["[crossover] kind"]),
        ("preset = 'fast'\n", ["unknown preset"]),
        ("population = \n", ["not valid TOML"]),
    ],
)
def test_bad_config_is_one_line_exit_2_and_nothing_written(cli, tmp_path, text, words):
    f = tmp_path / "c.toml"
    f.write_text(text)
    r = run(cli, "--config", str(f), "--out", str(tmp_path / "out"))
    assert r.returncode == 2, r.stderr
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("brachiate: error: "), r.stderr
    for w in words:
        assert w in lines[0]
    assert not (tmp_path / "out").exists()
    with pytest.raises(ConfigError):
        resolve(config_file=f)


def test_bad_command_line_is_one_line_exit_2_and_nothing_written(cli, tmp_path):
    out = tmp_path / "out"
    cases = [
        (["--preset", "fast"], "'fast' is not one of 'paper', 'default', 'gibbon'"),  # a typer choice
        (["--algorithm", "simplex"], "'simplex' is not one of 'paper'"),
        (["--population", "1"], "population must be >= 4"),
        (["--generations", "0"], "generations must be >= 1"),
        (["--seed", "-1"], "seed must be >= 0"),
        (["--config", str(tmp_path / "missing.toml")], "no such file"),
    ]
    for args, words in cases:
        r = run(cli, *args, "--out", str(out))
        assert r.returncode == 2 and r.stdout == "", (args, r.stderr)
        assert r.stderr.count("\n") == 1 and words in r.stderr, (args, r.stderr)
        assert not out.exists()


def test_out_folder_must_be_new_or_empty_and_writable(cli, tmp_path):
    full = tmp_path / "full"
    full.mkdir()
    (full / "notes.txt").write_text("mine")
    r = run(cli, "--out", str(full))
    assert r.returncode == 2 and "not empty" in r.stderr and r.stderr.count("\n") == 1
    assert [p.name for p in full.iterdir()] == ["notes.txt"]
    a_file = tmp_path / "file"
    a_file.write_text("")
    r = run(cli, "--out", str(a_file / "run"))
    assert r.returncode == 2 and "cannot be created" in r.stderr and r.stderr.count("\n") == 1


def test_resume_needs_a_run_folder_and_no_other_settings(cli, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    r = run(cli, "--resume", str(empty))
    assert r.returncode == 2 and "not a run folder" in r.stderr and r.stderr.count("\n") == 1
    assert list(empty.iterdir()) == []
    r = run(cli, "--resume", str(tmp_path / "nowhere"))
    assert r.returncode == 2 and "no such folder" in r.stderr
    r = run(cli, "--resume", str(empty), "--seed", "3")
    assert r.returncode == 2 and "--resume takes no other settings" in r.stderr


def test_evolve_writes_the_run_and_shows_progress(cli, tmp_path):
    out = tmp_path / "run"
    r = run(cli, "--preset", "gibbon", "--algorithm", "nsga2", "--population", "12", "--generations", "3",
            "--seed", "1", "--out", str(out), report=True)
    assert r.returncode == 0, r.stderr
    assert 'data-chart="0"' in (out / "report" / "report.html").read_text()  # its figures, drawn by the page
    assert "gen" in r.stderr and "3/3" in r.stderr and "60-swing" in r.stderr  # progress on stderr
    assert "gen" not in r.stdout.split("\n")[0] and "report:" in r.stdout
    cfg = tomllib.loads((out / "config.toml").read_text())
    assert cfg["algorithm"] == "nsga2" and cfg["body"]["arm_length"] == 0.92 and cfg["seed"] == 1
    assert set(cfg["versions"]) >= {"brachiate", "numpy", "numba", "pymoo", "pyarrow", "python"}
    # a finished run resumed: nothing to do, still exit 0
    r = run(cli, "--resume", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "already finished" in r.stdout


def test_default_out_folder_names_the_run(cli, tmp_path):
    r = run(cli, "--population", "8", "--generations", "1", "--seed", "7", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "runs" / "paper-seed7" / "individuals.parquet").is_file()
