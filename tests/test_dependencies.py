"""Every import is declared: each third-party module that a file of src/, tests/ or benchmarks/ imports comes from
a distribution that pyproject.toml names, in the part of it that installs that file's needs.

- src/: the main dependencies, or, for an import on an optional code path (a command that needs Dask, the
  study's statistics, the video writer, MuJoCo), the extra that `OPTIONAL` names for it;
- tests/: the main dependencies and the `test` extra;
- benchmarks/: those and the `bench` extra.

A module is matched to its distributions by `importlib.metadata.packages_distributions()`; one that is not
installed here (a benchmark's, say) by its own name. Requirements that name extras (`dask[distributed]`,
`brachiate[study]`) bring in what those extras declare.
"""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from functools import cache
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = ROOT / "pyproject.toml"
#: The folders whose imports are checked, and the extras (beside the main dependencies) that install their needs.
FOLDERS = {"src": (), "tests": ("test",), "benchmarks": ("test", "bench"), "studies": ("test", "bench"),
           "tools": ("test", "bench")}

#: Imports of src/ that only an optional code path makes, and the extra that installs each.
OPTIONAL = {
    "distributed": "cluster",  # brachiate.cluster: --scheduler and sweep --local
    "dask": "cluster",  # brachiate.cluster: the workers' environment before they start
    "cma": "study",  # algorithm epscma (EvolveConfig says to install it)
    "statsmodels": "study",  # brachiate study
    "ribs": "study",  # brachiate.evolution.illumination: MAP-Elites (studies/frontier)
    "imageio_ffmpeg": "video",  # animate and report --video
    "mujoco": "test",  # brachiate.validation.mujoco_model: the MuJoCo twin, for the tests and benchmarks
    "starlette": "explore",  # brachiate explore: the local web app
    "uvicorn": "explore",  # brachiate explore: its server
}


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def first_party() -> set[str]:
    """Top-level names of this repository: the packages under src/ and the folders beside it."""
    names = {p.stem for p in (ROOT / "src").iterdir() if p.suffix == ".py" or (p / "__init__.py").is_file()}
    return names | {p.name for p in ROOT.iterdir() if (p / "__init__.py").is_file()}


def imported(path: Path) -> set[str]:
    """The top-level modules that a Python file imports, anywhere in it (functions included); relative imports
    are the file's own package."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name.partition(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.partition(".")[0])
    return found


def third_party(path: Path) -> set[str]:
    return imported(path) - set(sys.stdlib_module_names) - first_party() - {"__future__"}


@cache
def project() -> dict:
    return tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]


def _requirements(extra: str | None) -> list[Requirement]:
    p = project()
    return [Requirement(r) for r in (p["dependencies"] if extra is None else p["optional-dependencies"][extra])]


def declared(extras: tuple[str, ...]) -> set[str]:
    """The canonical names of the distributions that the main dependencies and `extras` install, with the
    distributions that the extras they name (`brachiate[study]`, `dask[distributed]`) declare."""
    own = canonical(project()["name"])
    names, todo, seen = set(), [None, *extras], set()
    while todo:
        extra = todo.pop()
        if extra in seen:
            continue
        seen.add(extra)
        for req in _requirements(extra):
            if canonical(req.name) == own:
                todo.extend(req.extras)
                continue
            names.add(canonical(req.name))
            for sub in req.extras:  # an extra of another distribution: what it declares for that extra
                names |= _extra_of(req.name, sub)
    return names


def _extra_of(distribution: str, extra: str) -> set[str]:
    try:
        requires = metadata.requires(distribution) or []
    except metadata.PackageNotFoundError:
        return set()
    got = set()
    for r in map(Requirement, requires):
        if r.marker is not None and r.marker.evaluate({"extra": extra}) and not r.marker.evaluate({"extra": ""}):
            got.add(canonical(r.name))
    return got


@cache
def _distributions() -> dict[str, list[str]]:
    return metadata.packages_distributions()


def distributions(module: str) -> set[str]:
    """The distributions that provide top-level `module` here; if none is installed, the one named like it."""
    return {canonical(d) for d in _distributions().get(module, [])} or {canonical(module)}


def undeclared(path: Path, folder: str) -> list[str]:
    """`module (distribution)` for each third-party import of `path` that pyproject.toml does not declare for
    `folder`."""
    allowed = declared(FOLDERS[folder])
    bad = []
    for module in sorted(third_party(path)):
        extras = FOLDERS[folder] + ((OPTIONAL[module],) if folder == "src" and module in OPTIONAL else ())
        ok = allowed | declared(extras)
        if not distributions(module) & ok:
            where = f"the extra {OPTIONAL[module]!r}" if folder == "src" and module in OPTIONAL else (
                "the main dependencies" if folder == "src" else f"the extras {', '.join(FOLDERS[folder])}")
            bad.append(f"{module} ({' or '.join(sorted(distributions(module)))}) is not declared in {where}")
    return bad


def python_files(folder: str) -> list[Path]:
    return sorted(p for p in (ROOT / folder).rglob("*.py") if "__pycache__" not in p.parts)


@pytest.mark.parametrize("folder", FOLDERS)
def test_every_import_is_declared_in_pyproject(folder):
    files = python_files(folder)
    assert files, folder
    problems = [f"{p.relative_to(ROOT)}: {line}" for p in files for line in undeclared(p, folder)]
    assert not problems, "declare these in pyproject.toml:\n" + "\n".join(problems)


def test_the_optional_imports_are_declared_where_the_mapping_says_and_used():
    extras = project()["optional-dependencies"]
    src_imports = set().union(*(third_party(p) for p in python_files("src")))
    for module, extra in OPTIONAL.items():
        assert extra in extras, f"{module}: no extra {extra!r} in pyproject.toml"
        assert distributions(module) & declared((extra,)), f"{module} is not declared in the extra {extra!r}"
        assert not distributions(module) & declared(()), f"{module} is a main dependency: drop it from OPTIONAL"
        assert module in src_imports, f"{module}: src/ no longer imports it: drop it from OPTIONAL"


def test_a_benchmark_only_dependency_stays_out_of_the_main_install():
    assert "comocma" in declared(("bench",))
    assert "comocma" not in declared(())
    assert "comocma" not in declared(("test",))


def test_an_undeclared_import_is_found(tmp_path):
    """The check finds what it should, on synthetic files (each fails for the reason named beside it)."""
    f = tmp_path / "mod.py"
    f.write_text("from __future__ import annotations\nimport os, json\nimport numpy as np\n"
                 "from brachiate import simulate\n\n\ndef later():\n    import llvmlite.binding\n"
                 "    from not_a_distribution_anywhere.sub import x\n    from . import sibling\n")
    found = undeclared(f, "src")
    assert [line.split()[0] for line in found] == ["llvmlite", "not_a_distribution_anywhere"], found
    # a test-only dependency is not a dependency of the package; a benchmark's is not one of the tests
    f.write_text("import hypothesis\nimport comocma\n")
    assert [line.split()[0] for line in undeclared(f, "src")] == ["comocma", "hypothesis"]
    assert [line.split()[0] for line in undeclared(f, "tests")] == ["comocma"]
    assert undeclared(f, "benchmarks") == []
    # an optional code path's import, declared in its extra: allowed in src/, not through the main dependencies
    f.write_text("def scheduler():\n    import distributed\n")
    assert undeclared(f, "src") == []
    assert "distributed" in OPTIONAL and "distributed" not in declared(())
