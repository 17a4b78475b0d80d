"""The shape of the code (docs/architecture.md): imports run one way, and the pymoo contact is guarded.

The laboratory stands on the library: studies/ and benchmarks/ import the package, never the reverse, and
no test but the studies' own imports them."""

from __future__ import annotations

import ast
import importlib
import importlib.util
import pkgutil
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "brachiate"
#: The folders of the laboratory: run on demand, on top of the package.
LABORATORY = ("studies", "benchmarks", "tools")
#: The tests that may import the laboratory: the tests of the studies' own science.
STUDY_TESTS = ("test_fronts.py", "test_front_gaits.py", "test_optimisers_benchmark.py", "test_frontier.py",
               "test_study_command.py", "test_best_preset_study.py")

#: Each module's layer: a module imports only from its own layer or lower ones (docs/architecture.md).
LAYERS = (
    ("body", "runs", "docsection", "environment", "limits", "children"),
    ("dynamics", "jitcache"),
    ("genome",),
    ("lanes", "gpu"),
    ("simulation", "validation", "genome_file", "periodicity", "return_map", "orbit_periodicity"),
    ("evolution", "cluster"),
    ("sweep",),
    ("analysis",),
    ("cli", "__main__", ""),  # "" is the package itself, whose __init__ gathers the API
)


def _name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_name(p): p for p in SRC.rglob("*.py")}


def imports(module: str) -> set[str]:
    """The brachiate modules that `module` imports, anywhere in it (functions included), by name under SRC."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".") if package else []
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                target = ".".join([*base, *([node.module] if node.module else [])])
            elif node.module and node.module.split(".")[0] == "brachiate":
                target = node.module.partition(".")[2]
            else:
                continue
            subs = {f"{target}.{a.name}".lstrip(".") for a in node.names} & MODULES.keys()
            found |= subs or {target}
        elif isinstance(node, ast.Import):
            found |= {a.name.partition(".")[2] for a in node.names if a.name.split(".")[0] == "brachiate"}
    return {m for m in found if m in MODULES and m != module}


def layer(module: str) -> int:
    top = module.split(".")[0]
    for i, names in enumerate(LAYERS):
        if top in names:
            return i
    raise AssertionError(f"module {module!r} has no layer in LAYERS (and in docs/architecture.md)")


def test_every_module_has_a_layer():
    for m in MODULES:
        layer(m)


def test_imports_run_one_way():
    wrong = [f"{m} (layer {layer(m)}) imports {d} (layer {layer(d)})"
             for m in sorted(MODULES) for d in sorted(imports(m)) if layer(d) > layer(m)]
    assert not wrong, "\n".join(wrong)


def test_no_import_cycle():
    graph = {m: imports(m) - {""} for m in MODULES}  # the package's __init__ is imported by every submodule
    state: dict[str, int] = {}

    def visit(m, path):
        state[m] = 1
        for d in graph[m]:
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*path[path.index(d):], d]))
            if d not in state:
                visit(d, [*path, d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_the_import_reader_sees_relative_and_absolute_imports():
    assert "runs" in imports("evolution.run") and "evolution.checkpoint" in imports("evolution.run")
    assert "simulation" in imports("cluster")



def test_no_module_shares_its_name_with_another_public_attribute():
    """Modules are named for what they hold, functions for what they do: in the package and in each of its
    subpackages, a public attribute named as a submodule is that submodule, so `import a.b as m` gives the
    module b, whatever a's __init__ imports (`brachiate.simulate` is the function, of `brachiate.simulation`)."""
    packages = ["brachiate", *sorted(f"brachiate.{m}" for m, p in MODULES.items() if m and p.name == "__init__.py")]
    wrong = []
    for name in packages:
        package = importlib.import_module(name)
        for sub in pkgutil.iter_modules(package.__path__):
            attr = getattr(package, sub.name, None)
            if attr is not None and not (isinstance(attr, types.ModuleType) and attr.__name__ == f"{name}.{sub.name}"):
                wrong.append(f"{name}.{sub.name} is a module and {name}'s attribute {sub.name} is {attr!r}")
    assert not wrong, "\n".join(wrong)
    import brachiate

    for function in ("simulate", "evolve"):
        assert callable(getattr(brachiate, function)) and function in brachiate.__all__
        assert not isinstance(getattr(brachiate, function), types.ModuleType), function
        assert importlib.util.find_spec(f"brachiate.{function}") is None, f"a module brachiate.{function}"
    import brachiate.evolution as evolution
    import brachiate.simulation as simulation

    assert isinstance(simulation, types.ModuleType) and simulation.__name__ == "brachiate.simulation"
    assert simulation.simulate is brachiate.simulate and simulation.evaluate is brachiate.evaluate
    assert isinstance(evolution, types.ModuleType) and evolution.__name__ == "brachiate.evolution"
    assert evolution.evolve is brachiate.evolve and evolution.resume is brachiate.resume

def test_an_unsupported_pymoo_is_refused_loudly(monkeypatch):
    from brachiate.evolution import pymoo_adapter

    pymoo_adapter.check_version()  # the installed one is supported
    monkeypatch.setattr(pymoo_adapter.metadata, "version", lambda name: "0.7.1")
    with pytest.raises(RuntimeError, match="found pymoo 0.7.1"):
        pymoo_adapter.check_version()


def top_imports(path: Path) -> set[str]:
    """The top-level names of every absolute import in the file `path`, anywhere in it (functions included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and not node.level and node.module:
            found.add(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
    return found


def test_the_package_never_imports_the_laboratory():
    wrong = [f"{p.relative_to(ROOT)} imports {sorted(top_imports(p) & set(LABORATORY))}"
             for p in sorted(SRC.rglob("*.py")) if top_imports(p) & set(LABORATORY)]
    assert not wrong, "\n".join(wrong)


def test_only_the_studies_tests_import_the_laboratory():
    wrong = [f"{p.name} imports {sorted(top_imports(p) & set(LABORATORY))}"
             for p in sorted((ROOT / "tests").rglob("*.py"))
             if p.name not in STUDY_TESTS and top_imports(p) & set(LABORATORY)]
    assert not wrong, "\n".join(wrong) + f" (only {', '.join(STUDY_TESTS)} may)"


def test_the_laboratory_stands_on_the_package():
    """Every study and the benchmarks import brachiate (not a copy of it); the speed measurements never
    import the studies, and nothing of the laboratory is a second package beside src/."""
    units = [p for p in sorted((ROOT / "studies").iterdir()) if (p / "__init__.py").is_file()]
    assert {u.name for u in units} >= {"fronts", "optimisers", "study", "front_gaits", "best_preset"}
    for unit in [*units, ROOT / "benchmarks"]:
        names = set().union(*(top_imports(p) for p in unit.rglob("*.py")))
        assert "brachiate" in names, f"{unit.relative_to(ROOT)} does not import brachiate"
    for p in (ROOT / "benchmarks").rglob("*.py"):
        assert "studies" not in top_imports(p), f"{p.relative_to(ROOT)} imports studies"
    assert not (ROOT / "studies" / "brachiate").exists() and not (ROOT / "benchmarks" / "brachiate").exists()


def test_the_laboratory_import_reader_sees_what_it_must():
    assert "studies" in top_imports(ROOT / "tests" / "test_fronts.py")  # inside a function
    assert "brachiate" in top_imports(ROOT / "studies" / "fronts" / "search.py")


#: The layers inside the two subpackages, lowest first, by the same rule as LAYERS: a module imports only
#: from its own layer or lower ones of its subpackage (the subpackage's __init__, which gathers its API, may
#: import any of them).
INNER_LAYERS = {
    "evolution": (
        ("registry", "operators", "problem", "pymoo_adapter", "selection", "confirm"),
        ("config", "hv", "illumination"),
        ("algorithms.base",),
        ("algorithms.*",),  # each algorithm's module (one may build on another: no cycle, test_no_import_cycle)
        ("algorithms",),
        ("tables",),
        ("checkpoint",),
        ("run",),
    ),
    "analysis": (
        ("data", "fronts", "geometry", "indicators", "linked", "placement", "stats", "calibration"),
        ("animation", "archive", "claims"),
        ("figures", "charts", "study"),
        ("report", "explore"),
        ("sweep_report",),
    ),
}


def _inner_layer(package: str, name: str) -> int:
    for i, names in enumerate(INNER_LAYERS[package]):
        if name in names or any(n.endswith(".*") and name.startswith(n[:-1]) and name.count(".") == n.count(".")
                                for n in names):
            return i
    raise AssertionError(f"module {package}.{name} has no layer in INNER_LAYERS of tests/test_architecture.py")


@pytest.mark.parametrize("package", sorted(INNER_LAYERS))
def test_imports_inside_a_subpackage_run_one_way(package):
    inside = [m for m in MODULES if m.startswith(package + ".")]
    bad = []
    for m in inside:
        here = _inner_layer(package, m[len(package) + 1:])
        for target in imports(m):
            if target.startswith(package + ".") and _inner_layer(package, target[len(package) + 1:]) > here:
                bad.append(f"{m} imports {target}, a higher layer")
    assert not bad, "\n".join(bad)


def test_the_inner_layer_check_finds_an_upward_import():
    assert _inner_layer("evolution", "run") > _inner_layer("evolution", "checkpoint")
    assert _inner_layer("evolution", "algorithms.base") < _inner_layer("evolution", "algorithms.a_new_one") \
        == _inner_layer("evolution", "algorithms.epscma") < _inner_layer("evolution", "algorithms")
    assert "evolution.checkpoint" in imports("evolution.run")  # allowed: downward
    with pytest.raises(AssertionError, match="no layer"):
        _inner_layer("analysis", "no_such_module")


def test_the_architecture_page_says_once_where_each_kind_of_change_goes():
    """docs/architecture.md, "Where a change goes": one entry for each kind of change (an algorithm, a claim,
    a measure, a figure, a study, a stop rule), and no second entry for one elsewhere on the page."""
    import re

    page = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    where = page.partition("## Where a change goes")[2].partition("\n## ")[0]
    entries = re.findall(r"^- \*\*A new ([a-z ]+?)\*\*", where, re.M)
    everywhere = re.findall(r"^- \*\*A new ([a-z ]+?)\*\*", page, re.M)
    for kind in ("algorithm", "claim of the paper", "measure", "figure", "study", "stop rule"):
        assert entries.count(kind) == 1 == everywhere.count(kind), (kind, entries, everywhere)
