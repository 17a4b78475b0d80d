"""The repository's top level holds only what is declared here, and its metadata agrees with itself.

A blanket ``git add`` once committed forty stray stderr files at the root; a
new top-level entry has to be added to TOP_LEVEL on purpose.
"""

from __future__ import annotations

import re
import subprocess
import tomllib
from pathlib import Path

import brachiate
from brachiate import runs

ROOT = Path(__file__).resolve().parents[1]

#: Every entry git may track at the repository's root, and what it is for.
TOP_LEVEL = {
    ".ci": "the CI script, which runs the README's test command",
    ".gitignore": "what a run of the tool leaves that git must not take",
    "CHANGELOG.md": "changes for users, and the run-folder formats",
    "LICENSE": "the licence that pyproject.toml names",
    "Makefile": "the README's two commands and the quick tier",
    "README.md": "the first page",
    "benchmarks": "speed measurements, run on demand",
    "docs": "prose and the figures it shows",
    "examples": "small input files the docs use",
    "pyproject.toml": "the package, its dependencies and tools' settings",
    "results": "what the studies and benchmarks computed, with its provenance (results/README.md)",
    "src": "the package",
    "studies": "the science behind the docs, run on demand: one package a study",
    "tests": "the test suite",
    "tools": "doc tooling: the report screenshots of docs/report.md",
}


def tracked_top_level() -> set[str]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=False)
    assert out.returncode == 0, f"the tests need the repository's git checkout: {out.stderr.decode().strip()}"
    return {name.split("/", 1)[0] for name in out.stdout.decode().split("\0") if name}


def test_the_top_level_holds_only_declared_entries():
    stray = tracked_top_level() - set(TOP_LEVEL)
    assert not stray, f"tracked at the root but not declared in tests/test_tree.py: {sorted(stray)}"


def test_the_licence_file_is_the_one_pyproject_names():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT"
    assert "LICENSE" in project["license-files"]
    assert (ROOT / "LICENSE").read_text().startswith("MIT License")


def test_the_version_has_one_source():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert brachiate.__version__ == project["version"]
    assert not re.search(r"__version__\s*=\s*['\"]\d", (ROOT / "src/brachiate/__init__.py").read_text())


def test_the_changelog_names_the_current_run_folder_format():
    text = (ROOT / "CHANGELOG.md").read_text()
    assert f"**Format {runs.FORMAT}** (current" in text


#: The size budget of results/ (results/README.md says where larger archives go).
RESULTS_BUDGET = 8 * 2**20
RESULTS_FILE_BUDGET = 2**20


def tracked(under: str) -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z", "--", under], cwd=ROOT, capture_output=True, check=False)
    assert out.returncode == 0, f"the tests need the repository's git checkout: {out.stderr.decode().strip()}"
    return [ROOT / name for name in out.stdout.decode().split("\0") if name]


def test_the_results_keep_to_their_size_budget():
    files = [f for f in tracked("results") if f.is_file()]
    assert files, "results/ holds nothing"
    big = [f"{f.relative_to(ROOT)} ({f.stat().st_size} bytes)" for f in files if f.stat().st_size > RESULTS_FILE_BUDGET]
    assert not big, f"over {RESULTS_FILE_BUDGET} bytes a file (results/README.md, Size budget): {big}"
    total = sum(f.stat().st_size for f in files)
    assert total <= RESULTS_BUDGET, f"results/ holds {total} bytes, over its budget of {RESULTS_BUDGET}"


def test_every_results_folder_names_its_provenance():
    index = (ROOT / "results" / "README.md").read_text()
    folders = {f.relative_to(ROOT / "results").parts[0] for f in tracked("results") if f.parent != ROOT / "results"}
    missing = [d for d in sorted(folders) if f"| `{d}/` |" not in index]
    assert not missing, f"results/README.md has no provenance row for: {missing}"


#: Where code and prose live (results/ holds what the studies computed, and is left out).
SOURCE_TREES = ("src", "tests", "studies", "benchmarks", "tools", "docs", "README.md", "CHANGELOG.md")
TEXT_SUFFIXES = {".py", ".md", ".toml", ".html", ".txt", ".cfg", ".sh"}

#: A reference to this project's tracker by number ("issue N", "Issues N.M", "issue #N", "PR #N", "(#N)"):
#: the number means nothing to a reader of the repository, so say what the thing is instead. Another
#: project's tracker, cited as owner/repo#N (apache/arrow#34314) or by its URL (…/issues/N), is allowed.
ISSUE_REF = re.compile(r"(?i:\bissues?)(?:\s+#?|#)\d+(?:\.\d+)*|\bPRs?\s*#\d+|(?i:\bpull requests?)\s+#?\d+|\(#\d+\)")


def test_the_issue_reference_pattern_finds_references_and_spares_citations():
    found = ["issue N", "Issue N.3", "(issue N)", "issues N and 3", "see\nissue N", "Issue #N", "PR #N", "(#N)",
             "pull request N"]
    spared = ["apache/arrow#N", "github.com/numba/numba/issues/N", "an issue of N ms", "tissue N", "color: #N;",
              "issue_N", "the issueN variable"]
    for text in found:
        assert ISSUE_REF.search(text.replace("N", "14")), text
    for text in spared:
        assert not ISSUE_REF.search(text.replace("N", "14")), text


def found_in(files: list[Path], pattern: re.Pattern) -> list[str]:
    """Every match of `pattern` in `files`, as ``path:line: match``."""
    hits = []
    for f in files:
        text = f.read_text(encoding="utf-8", errors="replace")
        for m in pattern.finditer(text):
            hits.append(f"{f.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}: {m.group(0)!r}")
    return hits


def test_no_code_or_prose_refers_to_an_issue_by_number():
    files = [f for under in SOURCE_TREES for f in tracked(under) if f.suffix in TEXT_SUFFIXES and f.is_file()]
    assert len(files) > 100, f"found only {len(files)} files to read"
    hits = found_in(files, ISSUE_REF)
    assert not hits, "an issue number means nothing to a reader; say what the thing is: " + "; ".join(hits)


#: A path of one machine: a home, the root's home, or a work folder (a clone elsewhere has none of them).
MACHINE_PATH = re.compile(r"(?<![\w.])/(?:home|Users|root|work)/[A-Za-z0-9_.-]+")


def test_no_tracked_file_names_a_folder_of_one_machine():
    files = [f for f in tracked(".") if f.is_file() and f.suffix in TEXT_SUFFIXES | {".json", ".js", ".css", ""}]
    assert len(files) > 100, f"found only {len(files)} files to read"
    hits = found_in(files, MACHINE_PATH)
    assert not hits, "a path of this machine means nothing in a clone; name it relative to the repo: " + \
        "; ".join(hits[:20])
    machine = "from " + "/".join(["", "work", "wt", "study2", "runs"])  # written so, lest this file hold one itself
    assert MACHINE_PATH.search(machine) and not MACHINE_PATH.search("docs/work/x.md")
