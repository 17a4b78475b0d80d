"""Byte identity against another commit: the same small runs, cases and fronts, written by both, compared.

    .venv/bin/python -m tools.identity --against REV [--keep DIR]

A change that should not change any output (a refactoring, a faster kernel) is checked by running the
same fixed set of small computations with the package of this working tree and with that of commit REV
(checked out in a temporary `git worktree`), each in its own process, and comparing what they wrote
file by file (sha256):

- one run of every algorithm of both commits (`brachiate.evolve`, population 8, 3 generations, seed 0;
  ``paper`` with ``confirm_dt`` as well): individuals.parquet, generations.parquet, best.json and
  front.parquet, the files of its run folder that hold results (config.toml also records the versions);
- the reference cases (tests/data/simulate_cases.json) simulated: every measure and grab, as JSON;
- the stored reference fronts (results/fronts/*.parquet) read back (`analysis.fronts.load_front`) and
  their genomes evaluated again at their own body and settings, as JSON.

The inputs (the cases, the fronts) are this working tree's for both sides, so only the code differs.
Both sides run the same Python and libraries, so parquet's own bytes (which name pyarrow's version)
compare too. Exit status 0 when every file is identical, 1 otherwise (the differing files listed); each
side compiles numba's kernels for its own tree once (a cold cache takes minutes on a shared machine).
docs/architecture.md, "Checking that a change changes nothing", says when to run it.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The small runs: every algorithm at this size, and the paper's with its dt/4 check.
POPULATION, GENERATIONS, SEED = 8, 3, 0
#: The files of a run folder compared: those that hold its results.
RUN_FILES = ("individuals.parquet", "generations.parquet", "best.json", "front.parquet")


def _json(obj) -> str:
    """JSON in which every float is its repr (so that equal text is equal bits), inf and nan as strings."""
    def plain(v):
        if isinstance(v, dict):
            return {str(k): plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if hasattr(v, "tolist"):
            return plain(v.tolist())
        if isinstance(v, float):
            return repr(v)
        return v

    return json.dumps(plain(obj), indent=1, sort_keys=True)


def emit(out: Path) -> None:
    """Write the fixed set of outputs into `out` with the `brachiate` this process imports (one side)."""
    import dataclasses

    import brachiate
    from brachiate.analysis.fronts import load_front
    from brachiate.evolution import preset, registry

    out.mkdir(parents=True, exist_ok=True)
    base = dataclasses.replace(preset("paper"), population=POPULATION, generations=GENERATIONS, seed=SEED)
    runs = {name: dataclasses.replace(base, algorithm=name) for name in registry.names()}
    runs["paper-confirm"] = dataclasses.replace(base, confirm_dt=True)
    for name, config in runs.items():
        brachiate.evolve(config, out=out / "runs" / name)
    cases = json.loads((ROOT / "tests" / "data" / "simulate_cases.json").read_text())
    simulated = [brachiate.simulate(case["genome"], body=cases["body"]).measures() for case in cases["cases"]]
    (out / "cases.json").write_text(_json(simulated))
    fronts = {}
    for path in sorted((ROOT / "results" / "fronts").glob("*.parquet")):
        front = load_front(path)
        fronts[path.name] = {"read": front.columns,
                             "evaluated": brachiate.evaluate(front.X, body=front.body, settings=front.settings)}
    (out / "fronts.json").write_text(_json(fronts))


def digests(folder: Path) -> dict[str, str]:
    """sha256 of every compared file under `folder`, by its path there."""
    files = [p for p in folder.rglob("*") if p.is_file()
             and (p.name in RUN_FILES if "runs" in p.relative_to(folder).parts else p.suffix == ".json")]
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(files)}


def run_side(src: Path, out: Path, log: Path) -> None:
    """`emit` into `out` in a process that imports brachiate from `src` (a tree's src/)."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    with log.open("w") as f:
        r = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--emit", str(out)], env=env,
                           stdout=f, stderr=subprocess.STDOUT, check=False)
    if r.returncode != 0:
        sys.exit(f"tools.identity: the side of {src.parent} failed (exit {r.returncode}); see {log}")


def compare(against: str, keep: Path | None) -> int:
    work = Path(tempfile.mkdtemp(prefix="identity-")) if keep is None else keep
    work.mkdir(parents=True, exist_ok=True)
    tree = work / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--force", str(tree), against],
                   check=True, capture_output=True)
    try:
        sides = {"this tree": ROOT / "src", against: tree / "src"}
        found = {}
        for i, (name, src) in enumerate(sides.items()):
            out = work / f"side{i}"
            print(f"{name}: running ({out})", flush=True)
            run_side(src, out, work / f"side{i}.log")
            found[name] = digests(out)
    finally:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False,
                       capture_output=True)
    mine, theirs = found.values()
    differ = sorted(k for k in mine.keys() | theirs.keys() if mine.get(k) != theirs.get(k))
    for k in sorted(mine.keys() | theirs.keys()):
        print(f"{'same  ' if k not in differ else 'DIFFER'} {k}")
    print(f"{len(mine.keys() | theirs.keys()) - len(differ)} identical, {len(differ)} differ "
          f"(this tree against {against}; outputs in {work})")
    return 1 if differ else 0


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m tools.identity", description=__doc__.splitlines()[0])
    parser.add_argument("--against", metavar="REV", help="the commit to compare this working tree with")
    parser.add_argument("--keep", metavar="DIR", type=Path, help="write both sides' outputs here (default: a "
                        "temporary folder, named at the end)")
    parser.add_argument("--emit", metavar="DIR", type=Path, help=argparse.SUPPRESS)  # one side, in its process
    args = parser.parse_args()
    if args.emit is not None:
        emit(args.emit)
        return
    if args.against is None:
        parser.error("--against REV is required")
    sys.exit(compare(args.against, args.keep))


if __name__ == "__main__":
    main()
