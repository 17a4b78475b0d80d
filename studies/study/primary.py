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
from studies import shown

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
    "best (epscma)": ("best", "all"),  # the preset best as it was when the grid ran (studies/study/best.toml)
    "orbitcma": ("orbitcma", "all"),  # the preset best as it is now; added by the amendment, before its runs
}
NEUTRAL = ("controls", "selection.objective=neutral")
DISTANCE = ("controls", "selection.objective=distance")
SELECTION_ARM = "GA literal"


#: The sensitivity family (docs/study.md, the amendment): label -> (sweep, study folder, cell); each cell's
#: fig5 against the neutral cell of the controls' study in the same folder (the same measure).
SENSITIVITY = {
    "complete, max_swings 30": ("sensitivity", "study", "simulation.max_swings=30"),
    "complete, max_swings 120": ("sensitivity", "study", "simulation.max_swings=120"),
    "complete, swing_time_max 1.5 s": ("sensitivity_time", "study", "simulation.swing_time_max=1.5"),
    "complete, swing_time_max 3 s": ("sensitivity_time", "study", "simulation.swing_time_max=3.0"),
    "complete, inversion stop off": ("sensitivity_inversion", "study", "all"),
    "complete, measure steady": ("paper_arms", "study-steady", _GA.format("complete")),
    "complete, measure scaled": ("paper_arms", "study-scaled", _GA.format("complete")),
    "complete, measure fixed_point": ("paper_arms", "study-fixed_point", _GA.format("complete")),  # a departure
}
#: The verdicts that decide; a flip is a change between these two.
DECISIONS = ("rejects the null", "does not reject the null")
#: Fewest runs for a sensitivity cell's verdict (the amendment).
MIN_RUNS = 10
SENSITIVITY_SECTION = "study-sensitivity"  # of docs/study.md
REFERENCE_ARM = "GA complete"  # whose primary verdicts the sensitivity cells are compared with
#: The 10× budget family (the pre-registration's secondary families): label -> (sweep, study folder, cell),
#: each cell compared with its own algorithm's arm at the paper's budget (`BUDGET_REFERENCE`).
BUDGET = {
    "nsga2 at 10×": ("optimisers_10x", "study", "algorithm=nsga2"),
    "epscma at 10×": ("optimisers_10x", "study", "algorithm=epscma"),
    "best (epscma) at 10×": ("best_10x", "study", "all"),
}
BUDGET_REFERENCE = {"nsga2 at 10×": "nsga2", "epscma at 10×": "epscma", "best (epscma) at 10×": "best (epscma)"}
BUDGET_SECTION = "study-budget"  # of docs/study.md
#: 10× cells added after the family's other runs were seen: each its own Holm family, labelled exploratory.
BUDGET_EXPLORATORY = {"orbitcma at 10×": ("orbitcma_10x", "study", "all")}
BUDGET_EXPLORATORY_REFERENCE = {"orbitcma at 10×": "orbitcma"}
#: Amendment 2's confirmatory family (docs/study.md): beats_chance with each match from a lineage of its own, on
#: seeds 60-89, run after the amendment was committed; label -> (sweep, cell).
CONFIRM = {
    "GA literal": ("confirm", _GA.format("literal")),
    "GA complete": ("confirm", _GA.format("complete")),
    "GA reserve": ("confirm", _GA.format("reserve")),
    "nsga2": ("confirm_nsga2", "all"),
}
CONFIRM_SECTION = "study-confirm"  # of docs/study.md


def _rows(out: Path, where: tuple[str, str], folder: str = "study") -> list[dict] | None:
    path = out / where[0] / folder / "claims_by_run.parquet"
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
           "(their claims_by_run.parquet, where the trend's value is Kendall τ of the movers' mean P). Exploratory "
           "(these sweeps were not pre-registered): the sign test of τ > 0, the trend's primary test since the "
           "amendment, asks whether mean P rises, not whether selection makes it rise. Holm over the "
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


def trend_against_neutral(arms: dict[str, list[dict]], neutral: list[dict], random: list[dict] | None) -> list[str]:
    """The trend's test as first declared (Brunner-Munzel of τ, arm > neutral), secondary since the amendment,
    with random search beside as a check of what it measures; Holm over its rows."""
    import numpy as np

    from brachiate.analysis import calibration as cal
    from brachiate.analysis import stats
    from brachiate.analysis.study import run_test

    def tau(rows):
        return [r for r in rows if r["claim"] == "trend"]

    rows = dict(arms, **({"random search (not an arm)": random} if random else {}))
    ps = [run_test(cal.BM_NEUTRAL, tau(v), tau(neutral)) for v in rows.values()]
    adj = stats.holm(ps)
    out = ["| arm | median τ | runs with τ > 0 | p (arm > neutral) | p (Holm) |", "|---|---|---|---|---|"]
    for (label, v), p, q in zip(rows.items(), ps, adj, strict=True):
        t = np.array([r["value"] for r in tau(v) if np.isfinite(r["value"])], float)
        out.append(f"| {label} | {np.median(t):.2f} | {int((t > 0).sum())}/{t.size} | {p:.2g} | {q:.2g} |")
    t = np.array([r["value"] for r in tau(neutral) if np.isfinite(r["value"])], float)
    out.append(f"| neutral control (the reference) | {np.median(t):.2f} | {int((t > 0).sum())}/{t.size} | – | – |")
    return out


def sensitivity(out: Path, family: list[dict], calibration: list[dict]) -> tuple[list[dict], list[str]]:
    """The sensitivity family (`SENSITIVITY`): each cell's primary tests, Holm over the family, and whether
    its verdict differs from the `REFERENCE_ARM`'s in the primary family (a flip)."""
    return secondary_family(out, family, calibration, SENSITIVITY, "sensitivity",
                            {label: REFERENCE_ARM for label in SENSITIVITY})


def budget(out: Path, family: list[dict], calibration: list[dict]) -> tuple[list[dict], list[str]]:
    """The 10× budget family (`BUDGET`): each cell's primary tests, Holm over the family, and whether its
    verdict differs from its own algorithm's at the paper's budget in the primary family (a flip)."""
    rows, lines = secondary_family(out, family, calibration, BUDGET, "10× budget", BUDGET_REFERENCE)
    more, more_lines = secondary_family(out, family, calibration, BUDGET_EXPLORATORY, "10× budget, exploratory",
                                        BUDGET_EXPLORATORY_REFERENCE)
    if more:
        lines += ["Exploratory, not in the family above (added after its results were seen), Holm over its own "
                  "tests:", *more_lines]
    return rows + more, lines


def secondary_family(out: Path, family: list[dict], calibration: list[dict], cells: dict, role: str,
                     reference: dict[str, str]) -> tuple[list[dict], list[str]]:
    """A secondary family: `cells` (label -> sweep, study folder, cell), each cell's fig5 against the neutral
    cell of the controls' study in the same folder, Holm over the family, each verdict set beside that of
    the primary arm `reference[label]` (a flip where they differ)."""
    from brachiate.analysis.study import _attach_calibration, compare, holm_families, tests_markdown

    arms, missing = {}, []
    for label, (sweep, folder, cell) in cells.items():
        rows = _rows(out, (sweep, cell), folder)
        (arms.__setitem__(label, rows) if rows else missing.append(label))
    lines = [""]
    if not arms:
        return [], lines + [f"Not run yet: no cell of the {role} family has been studied.", ""]
    neutral_of = {f: _rows(out, NEUTRAL, f) for f in {v[1] for v in cells.values()}}
    rows = []
    for folder in dict.fromkeys(cells[k][1] for k in arms):
        group = {k: v for k, v in arms.items() if cells[k][1] == folder}
        if neutral_of.get(folder):
            rows += compare(group, neutral_of[folder], calibration=calibration)
    holm_families(rows)  # one family over every cell and claim
    for r in rows:
        r["role"] = f"secondary ({role})"
    _attach_calibration(rows, calibration)
    verdict = {(r["cell"], r["claim"]): r["verdict"] for r in family}
    for r in rows:
        runs_ = r["runs"]
        ref = verdict.get((reference[r["cell"]], r["claim"]))
        if runs_ < MIN_RUNS:
            r["verdict"] = f"no verdict ({runs_} runs, fewer than {MIN_RUNS})"
            r["flip"] = ""
        elif ref not in DECISIONS or r["verdict"] not in DECISIONS:
            r["flip"] = "nothing to compare"  # a flagged or untestable test decides nothing either side
        else:
            r["flip"] = "flips" if r["verdict"] != ref else "same"
    lines += tests_markdown(rows)
    lines += ["", "Against the primary verdicts of " + ", ".join(dict.fromkeys(
        reference[k] for k in arms)) + ": " + "; ".join(
        f"{r['cell']} {r['claim']}: {r['flip']}" for r in rows if r["flip"]) + "."]
    if missing:
        lines.append(f"Not run or not studied: {', '.join(missing)}.")
    return rows, lines + [""]


def confirm(out: Path, calibration: list[dict]) -> tuple[list[dict], list[str]]:
    """Amendment 2's confirmatory family (`CONFIRM`: beats_chance_lineage's sign test, Holm over its arms), and
    beside it, exploratory and labelled so, the same test on the primary arms' runs (seen before the
    amendment)."""
    from brachiate.analysis.study import compare, tests_markdown

    arms = {label: rows for label, where in CONFIRM.items() if (rows := _rows(out, where))}
    missing = [label for label in CONFIRM if label not in arms]
    lines = [""]
    rows = compare(arms, [], calibration=calibration, role="confirmatory") if arms else []
    if rows:
        lines += ["The confirmatory family (seeds 60–89, run after amendment 2 was committed), Holm over its "
                  f"{len(rows)} tests:", "", *tests_markdown(rows), ""]
    else:
        lines += ["Not run yet: the confirmation sweeps (studies/study/confirm.toml, confirm_nsga2.toml).", ""]
    if missing:
        lines += [f"Not run or not studied: {', '.join(missing)}.", ""]
    seen = {label: rows_ for label, where in ARMS.items() if (rows_ := _rows(out, where))}
    if seen:
        again = compare(seen, [], calibration=calibration, role="confirmatory")
        for r in again:
            r["role"] = "exploratory (seen before amendment 2)"
            r["verdict"] = f"exploratory: {r['verdict']}"
        lines += ["Exploratory, not a verdict: the same test on the primary arms' runs (seeds 0–29 and 30–59), "
                  "whose plain beats_chance results were seen before amendment 2; Holm over these rows:", "",
                  *tests_markdown(again), ""]
        rows = rows + again
    return rows, lines


def analyse(out: Path = ROOT / "runs" / "study", *, calibration_path: Path = ROOT / "results" / "study" / "calibration"
            / "calibration.parquet", doc: bool = True) -> list[dict]:
    """The primary family, the trend's first-declared test, the sensitivity family and the earlier sweeps'
    sign tests, from the sweeps' studies in `out`; into results/study/primary/ and (with `doc`) docs/study.md."""
    from brachiate.analysis.study import compare, tests_markdown

    arms = {label: rows for label, where in ARMS.items() if (rows := _rows(out, where))}
    neutral, distance = _rows(out, NEUTRAL), _rows(out, DISTANCE)
    random = _rows(out, ("random", "all"))
    calibration = runs.read_table(calibration_path).to_pylist() if calibration_path.is_file() else []
    missing = [label for label in ARMS if label not in arms] + (["neutral control"] if neutral is None else [])
    lines = ["", f"Written by `python -m studies.study` (its primary step, studies/study/primary.py) on "
             f"{time.strftime('%Y-%m-%d %H:%M')} UTC from {shown(out)}; the calibrated rates from "
             "results/study/calibration/."]
    if missing:
        lines.append(f"Not there (their tests leave the family): {', '.join(missing)}.")
    if not arms or neutral is None:
        lines += ["", "Not run yet: the primary arms and the neutral control must be run and studied first.", ""]
        rows = []
    else:
        rows = compare(arms, neutral, distance=distance, selection_arm=SELECTION_ARM, calibration=calibration)
        n = {label: len([r for r in v if r["claim"] == "trend"]) for label, v in arms.items()}
        lines += ["", "Runs a primary arm: " + ", ".join(f"{k} {v}" for k, v in n.items()) + ".", ""]
        lines += tests_markdown(rows) + [""]
        lines += ["The trend's test as first declared (Brunner–Munzel of τ against the neutral control; secondary "
                  "since the amendment), random search beside it, Holm over these rows:", ""]
        lines += trend_against_neutral(arms, neutral, random) + [""]
    sens_rows, sens_lines = sensitivity(out, rows, calibration) if rows else ([], ["", "Not run yet.", ""])
    budget_rows, budget_lines = budget(out, rows, calibration) if rows else ([], ["", "Not run yet.", ""])
    confirm_rows, confirm_lines = confirm(out, calibration)
    kept = ROOT / "results" / "study" / "primary"
    if rows:
        runs.make_dirs(kept)
        runs.write_parquet(kept / "primary.parquet", pa.Table.from_pylist(rows))
        if sens_rows:
            runs.write_parquet(kept / "sensitivity.parquet", pa.Table.from_pylist(sens_rows))
        if budget_rows:
            runs.write_parquet(kept / "budget.parquet", pa.Table.from_pylist(budget_rows))
        if confirm_rows:
            runs.write_parquet(kept / "confirm.parquet", pa.Table.from_pylist(confirm_rows))
        (kept / "provenance.json").write_text(json.dumps({
            "command": "python -m studies.study (its primary step)", "arms": {k: list(v) for k, v in ARMS.items()},
            "sensitivity": {k: list(v) for k, v in SENSITIVITY.items()},
            "budget": {k: list(v) for k, v in {**BUDGET, **BUDGET_EXPLORATORY}.items()},
            "confirm": {k: list(v) for k, v in CONFIRM.items()},
            "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}, indent=1) + "\n")
    before = earlier()
    if doc:
        write_section(ROOT / "docs" / "study.md", SECTION, "\n".join(lines), missing="error")
        write_section(ROOT / "docs" / "study.md", EARLIER, "\n".join(before), missing="error")
        write_section(ROOT / "docs" / "study.md", SENSITIVITY_SECTION, "\n".join(sens_lines), missing="error")
        write_section(ROOT / "docs" / "study.md", BUDGET_SECTION, "\n".join(budget_lines), missing="error")
        write_section(ROOT / "docs" / "study.md", CONFIRM_SECTION, "\n".join(confirm_lines), missing="error")
    print("\n".join(lines + sens_lines + budget_lines + confirm_lines + before))
    return rows


def main() -> None:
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
    analyse(args.out, calibration_path=args.calibration, doc=not args.no_doc)


if __name__ == "__main__":
    main()
