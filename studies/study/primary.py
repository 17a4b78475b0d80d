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
EARLIER = "study-earlier"  # of docs/study.md: secondary readings of the earlier sweeps' stored statistics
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


def earlier(results: Path = ROOT / "results" / "study") -> list[str]:
    """The trend's secondary test (sign test of the per-run τ against 0, Holm over the cells) on the earlier
    sweeps' stored per-run statistics (their claims_by_run.parquet, where `trend` is the movers' τ)."""
    import numpy as np

    from brachiate.analysis import stats

    rows = []
    for sweep in ("readings", "long"):
        path = results / sweep / "claims_by_run.parquet"
        if not path.is_file():
            continue
        by_run = [r for r in runs.read_table(path).to_pylist() if r["claim"] == "trend"]
        for cell in dict.fromkeys(r["cell"] for r in by_run):
            v = np.array([r["value"] for r in by_run if r["cell"] == cell], float)
            v = v[np.isfinite(v)]
            rows.append({"sweep": sweep, "cell": cell, "runs": int(v.size), "positive": int((v > 0).sum()),
                         "median": float(np.median(v)), "p": stats.sign_test(v, 0.0)})
    for r, q in zip(rows, stats.holm([r["p"] for r in rows]), strict=True):
        r["p_holm"] = float(q)
    out = ["", "Written by `python -m studies.study.primary` from results/study/readings/ and results/study/long/ "
           "(their claims_by_run.parquet, where the trend's value is Kendall τ of the movers' mean P). Secondary "
           "and exploratory: a sign test of τ > 0 asks whether mean P rises, not whether selection makes it rise "
           "(the primary test compares with the neutral control, which these sweeps lack). Holm over the "
           f"{len(rows)} cells.", "", "| sweep | cell | runs with τ > 0 | median τ | p (sign test) | p (Holm) |",
           "|---|---|---|---|---|---|"]
    out += [f"| {r['sweep']} | {r['cell']} | {r['positive']}/{r['runs']} | {r['median']:.2f} | {r['p']:.2g} | "
            f"{r['p_holm']:.2g} |" for r in rows]
    return out + [""]


DRY = "study-dry-run"  # of docs/study.md


def dry_run(calib: Path = ROOT / "runs" / "calib") -> list[str]:
    """The primary family's tests on the calibration seeds (10000-10019; exploratory, not the verdict): the
    paper's GA and random search (studies/study/calibration_random.toml) against the neutral runs
    (calibration_neutral.toml), each sweep studied first by `brachiate study`."""
    import numpy as np

    from brachiate.analysis.study import compare, read_by_run, tests_markdown

    sweep, neutral = read_by_run(calib / "sweep" / "study"), read_by_run(calib / "neutral" / "study")
    arms = {f"{label} (seeds 10000-10019)": [r for r in sweep if r["cell"] == f"algorithm={name}"]
            for label, name in (("GA paper", "paper"), ("random search", "random"))}
    cal = runs.read_table(ROOT / "results" / "study" / "calibration" / "calibration.parquet").to_pylist()
    rows = compare(arms, neutral, calibration=cal)

    def med(claim):
        v = np.array([r["value"] for r in neutral if r["claim"] == claim and r["testable"]], float)
        return f"{np.median(v):.2f} ({int((v > 0.5 if claim == 'beats_chance' else v > 0).sum())} of {v.size} above " \
               f"{'0.5' if claim == 'beats_chance' else '0'})"
    return ["", "Written by `python -m studies.study.primary --dry-run` after `brachiate study runs/calib/neutral "
            "--null-samples 10000 --calibration-samples 100` and the same for runs/calib/sweep. Exploratory: 20 runs "
            "an arm on the calibration seeds, a check of the pipeline and of what the tests mean, not a verdict.",
            "", *tests_markdown(rows), "",
            f"The neutral runs themselves: fig5 r median {med('fig5')}, trend τ median {med('trend')}, "
            f"beats_chance AUC median {med('beats_chance')}.", ""]


def main() -> None:
    from brachiate.analysis.study import compare, tests_markdown

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "study", help="the sweeps' parent folder")
    parser.add_argument("--calibration", type=Path, default=ROOT / "results" / "study" / "calibration"
                        / "calibration.parquet", help="the full calibration's table")
    parser.add_argument("--no-doc", action="store_true")
    parser.add_argument("--dry-run", action="store_true", help="the family on the calibration seeds (runs/calib)")
    args = parser.parse_args()
    if args.dry_run:
        lines = dry_run()
        if not args.no_doc:
            write_section(ROOT / "docs" / "study.md", DRY, "\n".join(lines), missing="error")
        print("\n".join(lines))
        return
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
    before = earlier()
    if not args.no_doc:
        write_section(ROOT / "docs" / "study.md", SECTION, "\n".join(lines), missing="error")
        write_section(ROOT / "docs" / "study.md", EARLIER, "\n".join(before), missing="error")
    print("\n".join(lines + before))


if __name__ == "__main__":
    main()
