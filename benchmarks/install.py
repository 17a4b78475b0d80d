"""What each of the README's two commands installs: the venv's size and the install's wall time
(results/performance/install.json).

    .venv/bin/python -m benchmarks.install

Creates two fresh virtual environments in a temporary folder with the
Python that runs this script, as the Makefile does (`python -m venv`, pip
upgraded, then `pip install -e .` for `make run` and `pip install -e '.[test]'`
for `make test`), from whatever package index pip is configured with, and
measures each install's wall time and the environment's size on disk. The
times depend on the index and the network; the sizes do not.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "performance"  # the numbers; the tables go in docs/performance.md
TARGETS = {"make run": ".", "make test": ".[test]"}


def _size(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file() and not f.is_symlink())


def main() -> None:
    res = {"date": time.strftime("%Y-%m-%d"), "python": sys.version.split()[0],
           "load_average_1min_before": os.getloadavg()[0], "targets": {}}
    with tempfile.TemporaryDirectory() as d:
        for name, spec in TARGETS.items():
            venv = Path(d) / name.replace(" ", "-")
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
            pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet"]
            subprocess.run([*pip, "--upgrade", "pip"], check=True)
            subprocess.run([*pip, "-e", spec], cwd=ROOT, check=True)
            wall = time.perf_counter() - t
            res["targets"][name] = {"install": f"pip install -e '{spec}'", "wall_s": round(wall, 1),
                                    "size_mb": round(_size(venv) / 1e6, 1)}
            print(name, res["targets"][name], flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "install.json").write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
