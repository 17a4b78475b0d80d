"""The algorithms' registry (src/brachiate/evolution/registry.py): every list of the algorithms is built from the
declarations of their classes, so a new algorithm is one new module of `brachiate.evolution.algorithms`."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import brachiate
from brachiate.evolution import registry
from brachiate.evolution.algorithms.pymoo_base import NSGA2
from brachiate.evolution.config import (
    ALGORITHM_SETTINGS,
    ALGORITHMS,
    ConfigError,
    EvolveConfig,
    algorithm_settings,
)

ROOT = Path(__file__).resolve().parents[1]

#: One new module, and nothing else: an algorithm placed between two others, that reads the [nsga2] section
#: and brings a section of its own, [dummy], with its options, their defaults and their check.
DUMMY = '''
from dataclasses import dataclass, field

from ..registry import register
from .random_search import RandomSearch


@dataclass(frozen=True)
class Dummy:
    """The [dummy] section."""

    width: float = field(default=0.5, metadata={"unit": "1", "doc": "a stand-in option"})

    def check_options(self) -> None:
        if not 0.0 < self.width <= 1.0:
            raise ValueError(f"width must lie within (0, 1], got {self.width:g}")


@register
class DummyAlgorithm(RandomSearch):
    """A stand-in: random search that declares the pymoo operators' section and its own."""

    name = "dummy"
    order = 25
    settings = ("nsga2", "dummy")
    options = {"dummy": Dummy}
'''

PROBE = '''
import importlib.util, sys
import brachiate
from brachiate.evolution import ConfigError, EvolveConfig, resolve
from brachiate.evolution.config import ALGORITHMS

assert brachiate.__file__.startswith(sys.argv[1]), brachiate.__file__  # the copy, not the worktree
print("algorithms", ",".join(ALGORITHMS))
print("config", EvolveConfig(algorithm="dummy").algorithm)
c = resolve(assignments=["algorithm=dummy", "nsga2.crossover_prob=0.5", "dummy.width=0.25"])
print("set", c.algorithm, c.nsga2.crossover_prob, c.dummy.width)
for name, assignment in (("refused", "mutation.rate=0.3"), ("bad", "dummy.width=2"), ("unknown", "dummy.height=1")):
    try:
        resolve(assignments=["algorithm=dummy", assignment])
    except ConfigError as e:
        print(name, e)
try:
    resolve(assignments=["dummy.width=0.25"])
except ConfigError as e:
    print("other", e)
doc = c.to_dict()
print("toml", ",".join(doc), doc["dummy"])
print("back", EvolveConfig.__module__, brachiate.evolution.config.from_dict(doc, "config.toml") == c)
spec = importlib.util.spec_from_file_location("crash_tests", sys.argv[2])
crash = importlib.util.module_from_spec(spec)
spec.loader.exec_module(crash)
print("crash", ",".join(crash.ALGORITHMS))
'''


def test_the_registry_is_the_config_s_list_in_its_order():
    assert registry.names() == ALGORITHMS == ("paper", "nsga2", "random", "smsemoa", "agemoea2", "moead", "epscma",
                                                "orbitcma")
    for name, cls in registry.classes().items():
        assert cls.name == name and cls.__module__.startswith("brachiate.evolution.algorithms."), cls


def test_each_section_s_owners_come_from_the_declarations():
    assert ALGORITHM_SETTINGS == {"selection": ("paper", "random"), "crossover": ("paper",), "mutation": ("paper",),
                                  "nsga2": ("nsga2", "smsemoa", "agemoea2", "moead"), "epscma": ("epscma", "orbitcma")}


def test_the_nsga2_section_s_documents_name_the_algorithms_that_read_it():
    """The [nsga2] section keeps its name (every run's config.toml holds it), so its docstring and
    docs/evolution.md say which algorithms it configures: exactly those whose class declares it."""
    readers = set(algorithm_settings()["nsga2"])
    doc = " ".join(NSGA2.__doc__.split())
    said = doc.partition("It configures ")[2].partition(":")[0]
    assert {a for a in ALGORITHMS if a in said.replace(",", " ").split()} == readers, said
    page = " ".join((ROOT / "docs" / "evolution.md").read_text(encoding="utf-8").split())
    said = page.partition("(it configures ")[2].partition(", and is named")[0]
    assert {a for a in ALGORITHMS if a in said.replace(",", " ").split()} == readers, said


def test_a_wrong_declaration_is_refused(monkeypatch):
    monkeypatch.setattr(registry, "_DECLARED", dict(registry._DECLARED))

    class Nameless:
        order, settings = 1, ()

    class Twice:
        name, order, settings = "paper", 1, ()

    class Unordered:
        name, order, settings = "unordered", "first", ()

    class Listed:
        name, order, settings = "listed", 1, ["nsga2"]

    class Unread:
        name, order, settings, options = "unread", 1, (), {"nsga2": NSGA2}

    class Loose:
        name, order, settings, options = "loose", 1, ("loose",), {"loose": dict}

    class Again:
        name, order, settings, options = "again", 1, ("nsga2",), {"nsga2": type("Other", (NSGA2,), {})}

    class Needy:
        name, order, settings, needs = "needy", 1, (), ("cma",)

    for cls, message in ((Nameless, "declares no algorithm name"), (Twice, "'paper' is declared twice"),
                         (Unordered, "declares no integer order"), (Listed, "must be a tuple"),
                         (Unread, r"brings the options of \[nsga2\] but does not read them"),
                         (Loose, "must be a frozen dataclass with a check_options method"),
                         (Again, r"\[nsga2\] is declared twice"), (Needy, "needs must be a dict")):
        with pytest.raises(registry.RegistryError, match=message):
            registry.register(cls)
    assert registry.names() == ALGORITHMS  # nothing of them was entered

    class Shared:
        name, order, settings = "shared", 1, ("body",)

    registry.register(Shared)
    with pytest.raises(registry.RegistryError, match="'shared' declares body: not a section that only some"):
        algorithm_settings()


def test_an_algorithm_not_declared_is_no_algorithm():
    assert "dummy" not in registry.names()
    with pytest.raises(ConfigError, match="algorithm must be one of paper, nsga2, random, .*, got 'dummy'"):
        EvolveConfig(algorithm="dummy")


def test_one_new_module_makes_an_algorithm_everywhere(tmp_path, cli):
    """A copy of the package with one module added: the algorithm is a CLI choice, in its declared place,
    a valid config whose declared sections --set accepts (and another algorithm's it refuses), its own
    section of options a section of the config (checked, with a bad value one line naming it, and written to
    config.toml in its place), and a parametrisation of the crash tests."""
    src = tmp_path / "src"
    shutil.copytree(Path(brachiate.__file__).parent, src / "brachiate",
                    ignore=shutil.ignore_patterns("*.nbi", "*.nbc"))  # numba's cache: not needed
    (src / "brachiate" / "evolution" / "algorithms" / "dummy.py").write_text(textwrap.dedent(DUMMY))
    env = {**os.environ, "PYTHONPATH": str(src)}

    r = subprocess.run([cli, "evolve", "--help"], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    out = " ".join(r.stdout.split())
    assert "--algorithm <paper|nsga2|dummy|random|smsemoa|agemoea2|moead|epscma|orbitcma>" in out, out
    r = subprocess.run([cli, "evolve", "--algorithm", "dummy", "--set", "dummy.width=2", "--out",
                        str(tmp_path / "run")], capture_output=True, text=True, env=env, timeout=120)
    assert (r.returncode, r.stderr) == (2, "brachiate: error: [dummy] width must lie within (0, 1], got 2\n")
    assert not (tmp_path / "run").exists()

    r = subprocess.run([sys.executable, "-c", PROBE, str(src), str(ROOT / "tests" / "test_crash.py")],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = dict(line.split(" ", 1) for line in r.stdout.splitlines())
    assert lines["algorithms"] == "paper,nsga2,dummy,random,smsemoa,agemoea2,moead,epscma,orbitcma"
    assert lines["config"] == "dummy"
    assert lines["set"] == "dummy 0.5 0.25"
    assert lines["refused"] == ("--set: [mutation] rate does not belong to algorithm 'dummy'; "
                                "[mutation] is for paper")
    assert lines["bad"] == "[dummy] width must lie within (0, 1], got 2"
    assert lines["unknown"] == "--set: unknown key 'height' in [dummy]"
    assert lines["other"] == "--set: [dummy] width does not belong to algorithm 'paper'; [dummy] is for dummy"
    assert lines["toml"] == ("preset,algorithm,seed,population,generations,body,simulation,genome,selection,"
                             "crossover,mutation,nsga2,dummy,epscma,hypervolume {'width': 0.25}")  # its place
    assert lines["back"] == "brachiate.evolution.config True"
    assert lines["crash"] == lines["algorithms"]


def test_an_algorithm_s_own_options_are_checked_by_their_section():
    """The sections of algorithms' own options are those their modules declare (`registry.sections`), in
    the algorithms' order, between the shared sections and [hypervolume]; each is checked by its class, and
    the config names the section."""
    import dataclasses

    from brachiate.evolution.algorithms.epscma import EpsCMA
    from brachiate.evolution.config import ALGORITHM_OPTIONS, SECTIONS

    assert registry.sections() == {"nsga2": NSGA2, "epscma": EpsCMA}
    assert ALGORITHM_OPTIONS == ("nsga2", "epscma") and set(ALGORITHM_OPTIONS) <= set(ALGORITHM_SETTINGS)
    assert list(SECTIONS) == [f.name for f in dataclasses.fields(EvolveConfig)
                              if f.default_factory is not dataclasses.MISSING]
    assert list(SECTIONS) == ["body", "simulation", "genome", "selection", "crossover", "mutation", "nsga2",
                              "epscma", "hypervolume", "budget"]  # the order of every run's config.toml
    for section, key, bad in (("nsga2", "crossover_prob", 1.5), ("epscma", "levels", 0)):
        options = dataclasses.replace(SECTIONS[section](), **{key: bad})
        with pytest.raises(ValueError, match=rf"^{key} must"):
            options.check_options()
        with pytest.raises(ConfigError, match=rf"^\[{section}\] {key} must"):
            EvolveConfig(**{section: options})


def test_the_checkpoint_s_state_columns_come_from_the_algorithms_declarations():
    """A pymoo algorithm's checkpoint keeps the attributes of its class's STATE as columns NAME_ATTRIBUTE
    (`state_columns`), and the checkpoint's schema of them is built from the registry, not from a list of
    names; an algorithm that keeps no column adds none."""
    import numpy as np
    import pyarrow as pa

    from brachiate.evolution.tables import EXTRA_SCHEMA

    assert EXTRA_SCHEMA == {"nsga2_rank": pa.int64(), "nsga2_crowding": pa.float64(), "smsemoa_rank": pa.int64(),
                            "agemoea2_rank": pa.int64(), "agemoea2_crowding": pa.float64()}
    for name, cls in registry.classes().items():
        assert set(cls.state_columns()) == {f"{name}_{a}" for a in getattr(cls, "STATE", ())}, name
    assert registry.classes()["moead"].state_columns() == {} == registry.classes()["paper"].state_columns()
    assert registry.classes()["nsga2"].state_columns()["nsga2_crowding"] is np.float64
