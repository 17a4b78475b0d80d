"""The studies: the science behind the docs, run on demand (not tests, not the package).

Each study is a package of its own (`python -m studies.NAME`); it imports `brachiate`, never the reverse,
and writes its data into results/ (results/README.md says where each records the command, commit and
wall time that made them) and its tables into the pages of docs/. docs/architecture.md, "The library and
the laboratory", says where a new one goes.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def git_commit() -> str:
    """The commit of the checkout the studies run from (their results' provenance), or "unknown"."""
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def shown(path: str | Path) -> str:
    """`path` as results and docs may name it: relative to the repository where it lies inside it; otherwise
    its last part only, marked as outside (a machine's own folders stay out of committed files)."""
    path = Path(path).resolve()
    try:
        return path.relative_to(ROOT).as_posix()
    except ValueError:
        return f"{path.name} (a folder outside the repository)"


def seed_ranges(seeds, dash: str = "–") -> str:
    """Seeds as runs of consecutive numbers: [30, 31, 32, 35] -> "30–32, 35" (`dash` between a run's ends)."""
    parts, run = [], []
    for s in sorted(seeds):
        if run and s != run[-1] + 1:
            parts.append(f"{run[0]}" if len(run) == 1 else f"{run[0]}{dash}{run[-1]}")
            run = []
        run.append(s)
    if run:
        parts.append(f"{run[0]}" if len(run) == 1 else f"{run[0]}{dash}{run[-1]}")
    return ", ".join(parts)
