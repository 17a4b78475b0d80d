"""The pre-registered primary analysis (docs/study.md, Pre-registration): the primary arms against their
controls, across the sweeps that hold them, Holm over the family; into results/study/primary/ and
docs/study.md.

    .venv/bin/python -m studies.study.primary                  # reads runs/study/*/study/claims_by_run.parquet
    .venv/bin/python -m studies.study.primary --out DIR        # the sweeps' parent folder

Each sweep must have been studied first (`brachiate study SWEEP_DIR`, or `python -m studies.study`). An arm
whose sweep is not there drops its tests from the family, as the pre-registration says; nothing is added.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import pyarrow as pa

from brachiate import runs
from brachiate.docsection import write_section

ROOT = Path(__file__).resolve().parents[2]
SECTION = "study-primary"  # of docs/study.md
_GA = "stable_rule={}"
#: The primary arms: label -> (sweep, cell), as the pre-registration lists them. The GA arms are the readings
#: sweep's ±1 N·m, no-mutation cells, run again by studies/study/paper_arms.toml (whose folders are kept).
ARMS = {
    "GA literal": ("paper_arms", _GA.format("literal")),
    "GA complete": ("paper_arms", _GA.format("complete")),
    "GA reserve": ("paper_arms", _GA.format("reserve")),
    "nsga2": ("optimisers", "algorithm=nsga2"),
    "epscma": ("optimisers", "algorithm=epscma"),
    "best": ("best", "all"),
}
NEUTRAL = ("controls", "selection.objective=neutral")
DISTANCE = ("controls", "selection.objective=distance")
SELECTION_ARM = "GA literal"


def _rows(out: Path, where: tuple[str, str]) -> list[dict] | None:
    path = out / where[0] / "study" / "claims_by_run.parquet"
    if not path.is_file():
        return None
    return [r for r in runs.read_table(path).to_pylist() if r["cell"] == where[1]] or None


def main() -> None:
    from brachiate.analysis.study import compare, tests_markdown

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "study", help="the sweeps' parent folder")
    parser.add_argument("--calibration", type=Path, default=ROOT / "results" / "study" / "calibration"
                        / "calibration.parquet", help="the full calibration's table")
    parser.add_argument("--no-doc", action="store_true")
    args = parser.parse_args()
    arms = {label: rows for label, where in ARMS.items() if (rows := _rows(args.out, where))}
    neutral, distance = _rows(args.out, NEUTRAL), _rows(args.out, DISTANCE)
    calibration = runs.read_table(args.calibration).to_pylist() if args.calibration.is_file() else []
    missing = [label for label in ARMS if label not in arms] + (["neutral control"] if neutral is None else [])
    lines = ["", f"Written by `python -m studies.study.primary` on {time.strftime('%Y-%m-%d')} from {args.out}; "
             "the calibrated rates from results/study/calibration/."]
    if missing:
        lines.append(f"Not there (their tests leave the family): {', '.join(missing)}.")
    if not arms or neutral is None:
        lines += ["", "Not run yet: the primary arms and the neutral control must be run and studied first.", ""]
        rows = []
    else:
        rows = compare(arms, neutral, distance=distance, selection_arm=SELECTION_ARM, calibration=calibration)
        lines += [""] + tests_markdown(rows) + [""]
    kept = ROOT / "results" / "study" / "primary"
    if rows:
        runs.make_dirs(kept)
        runs.write_parquet(kept / "primary.parquet", pa.Table.from_pylist(rows))
        (kept / "provenance.json").write_text(json.dumps({
            "command": "python -m studies.study.primary", "arms": {k: list(v) for k, v in ARMS.items()},
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}, indent=1) + "\n")
    if not args.no_doc:
        write_section(ROOT / "docs" / "study.md", SECTION, "\n".join(lines), missing="error")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
