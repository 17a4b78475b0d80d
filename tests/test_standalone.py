"""The project stands alone: its tests, data and documents need nothing outside the repository.

The model was once specified in a bundle kept beside the project; the project
now documents it itself (docs/model.md) and keeps the reference cases it tests
against in tests/data. Nothing may point outside again.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

from . import conftest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"

# What may not be cited or read: the bundle beside the project, its spec's sections, its env variable.
FORBIDDEN = ("../shared", "SPEC §", "SPEC.md", "BRACHIATE_SHARED")
TEXT_SUFFIXES = {".py", ".md", ".html", ".toml", ".json", ".txt", ".css", ".js", ".cfg", ".ini", ".yml", ".yaml", ""}
SCANNED = ("src", "tests", "docs", "benchmarks", "studies", "results", "tools", "examples", ".ci", "README.md",
           "Makefile", "pyproject.toml")
# Carried over verbatim (its "about" names the bundle's SPEC.md), and its provenance note.
EXEMPT = {DATA / "simulate_cases.json", DATA / "README.md", Path(__file__).resolve()}


def project_text_files() -> list[Path]:
    files = []
    for name in SCANNED:
        p = ROOT / name
        candidates = [p] if p.is_file() else sorted(p.rglob("*"))
        for f in candidates:
            if not f.is_file() or f.suffix not in TEXT_SUFFIXES or f.resolve() in EXEMPT:
                continue
            if any(part in ("__pycache__",) or part.endswith(".egg-info") for part in f.relative_to(ROOT).parts):
                continue
            files.append(f)
    return files


def test_no_file_points_outside_the_repository():
    found = []
    for f in project_text_files():
        text = f.read_text(encoding="utf-8", errors="replace")
        for n, line in enumerate(text.splitlines(), 1):
            for bad in FORBIDDEN:
                if bad in line:
                    found.append(f"{f.relative_to(ROOT)}:{n}: {bad!r}")
    assert not found, "cite docs/model.md (or tests/data) instead:\n" + "\n".join(found)


def test_the_reference_cases_are_read_from_inside_the_repository():
    path = conftest.VECTORS_PATH.resolve()
    assert path.is_relative_to(ROOT), path
    assert path.is_file(), path
    assert conftest.load_vectors()["cases"], "no reference cases"
    source = Path(conftest.__file__).read_text(encoding="utf-8")
    assert "ROOT.parent" not in source and "os.environ" not in source and "getenv" not in source


def test_the_reference_cases_are_the_copy_their_readme_describes():
    readme = (DATA / "README.md").read_text(encoding="utf-8")
    assert "shared/vectors/simulate_cases.json" in readme and "2026-12-14" in readme
    digest = hashlib.sha256((DATA / "simulate_cases.json").read_bytes()).hexdigest()
    assert digest in readme, "tests/data/simulate_cases.json changed: update its provenance in tests/data/README.md"


def github_anchor(heading: str) -> str:
    """The anchor GitHub gives a Markdown heading."""
    slug = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return slug.replace(" ", "-")


def test_every_link_into_the_model_page_finds_its_section():
    model = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    anchors = {github_anchor(m) for m in re.findall(r"^#+ (.+)$", model, flags=re.M)}
    missing = []
    for f in project_text_files() + [DATA / "README.md"]:
        text = f.read_text(encoding="utf-8", errors="replace")
        for anchor in re.findall(r"model\.md#([\w\-]+)", text):
            if anchor not in anchors:
                missing.append(f"{f.relative_to(ROOT)}: model.md#{anchor}")
        if f.name == "model.md":
            for anchor in re.findall(r"\]\(#([\w\-]+)\)", text):
                if anchor not in anchors:
                    missing.append(f"{f.relative_to(ROOT)}: #{anchor}")
    assert not missing, "\n".join(missing)
