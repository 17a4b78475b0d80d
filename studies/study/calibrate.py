"""The study's full calibration (docs/study.md, Calibration): every test's false-positive rate at its α on null
data of the study's shape, written to results/study/calibration/ and docs/study.md.

    .venv/bin/python -m studies.study.calibrate                       # generic nulls and the random pool
    .venv/bin/python -m studies.study.calibrate --sweep runs/study/controls --random runs/study/random
    .venv/bin/python -m studies.study.calibrate --samples 2000 --pool 20000

Besides `brachiate.analysis.calibration.calibrate` (random walks, AR(1) series, arms of different
dependence, and, with --sweep, AR(1) fits and joint phase surrogates of those runs; label permutations of
the random pool for beats_chance; permutations of η for fig6), it measures beats_chance on random-search
runs (--random): every generation of a random-search run holds fresh draws from the first-population
distribution, independent of the other generations', so each generation's fresh 60-swing brachiators are
one null run; disjoint groups of 30 such null runs are null studies, sign-tested as the study's arms are.

    .venv/bin/python -m studies.study.calibrate --strong 100 --samples 200

calibrates beats_chance in the strong range alone (null runs centred at 100 m or beyond, where only the
subset simulation's chains reach; the pool split by state and by lineage) and adds its rows to the table
and the page, keeping every row already there.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time
from pathlib import Path

import numpy as np
import pyarrow as pa

from brachiate import runs
from brachiate.docsection import write_section

ROOT = Path(__file__).resolve().parents[2]
SECTION = "calibration"  # of docs/study.md


def _sweep_data(folder: Path):
    """Each finished run's (mean D, mean P) series and its last generation's distinct 60-swing (P, η)."""
    from brachiate.analysis.claims import Context
    from brachiate.analysis.data import load_run
    from brachiate.analysis.study import read_sweep_runs

    series, last, config = [], [], None
    for name in read_sweep_runs(folder).finished:
        run = load_run(folder / name)
        c = Context(run)
        series.append(c.means(False))
        rows = c.distinct_complete()
        last.append((run.individuals["periodicity"][rows], run.individuals["efficiency"][rows]))
        config = config or run.config
    return series, last, config


def random_search_nulls(folder: Path, pool: dict, *, runs_per_study: int = 30) -> tuple[list[float], np.ndarray]:
    """beats_chance on random-search runs: per generation, the distinct fresh (origin random) 60-swing
    brachiators against the pool; the per-generation AUCs, and the sign test's rejections at α over disjoint
    groups of `runs_per_study` testable generations."""
    from brachiate.analysis import calibration as cal
    from brachiate.analysis import stats
    from brachiate.analysis.claims import beats_chance_reading
    from brachiate.analysis.data import load_run
    from brachiate.analysis.study import read_sweep_runs
    from brachiate.genome import GENE_NAMES

    aucs = []
    for name in read_sweep_runs(folder).finished:
        run = load_run(folder / name)
        if run.config.algorithm != "random":
            continue
        ind = run.individuals
        for g in np.unique(ind["generation"]):
            rows = np.flatnonzero((ind["generation"] == g) & (ind["origin"] == "random")
                                  & (ind["stop_reason"] == "complete"))
            rows = rows[stats.distinct_rows(np.column_stack([ind[k][rows] for k in GENE_NAMES]))]
            r = beats_chance_reading(ind["periodicity"][rows], ind["distance"][rows], pool)
            if r.testable:
                aucs.append(r.value)
    a = np.random.default_rng(cal.SEED).permutation(np.asarray(aucs))
    groups = a[: a.size // runs_per_study * runs_per_study].reshape(-1, runs_per_study)
    return aucs, np.array([stats.sign_test(g, 0.5) < cal.ALPHA for g in groups])


VARIANTS = {"state": ("state", "split by state", False), "lineage": ("lineage", "split by lineage", False),
            "lineage-matched": ("lineage", "split by lineage, each match from a lineage of its own", True)}


def strong_range(pool: dict, at_least: float, *, samples: int, variants=("state", "lineage"),
                 seed: int = 10_007) -> tuple[list[dict], list[str]]:
    """beats_chance's primary tests (the sign test of the per-run AUC, the selection contrast) on null studies
    of 30 + 30 runs whose 'evolved' brachiators come from a held-out half of the pool at `at_least` m or
    beyond: the pool split by state (the label permutation), and by lineage (no held-out brachiator a
    relative of its matches), or by lineage with each match from a lineage of its own (calibrated as
    beats_chance_lineage, amendment 2). Rows and one line each on how many null runs were testable."""
    from brachiate.analysis import calibration as cal

    rows, notes = [], []
    for split, words, own in (VARIANTS[v] for v in variants):
        res = cal.beats_chance(pool, samples=samples, rng=np.random.default_rng(seed), at_least=at_least,
                               split=split, earlier=False, lineage_matches=own)
        where = f"at ≥ {at_least:g} m" if at_least > 0 else "at every distance"
        null = f"label permutation {where}: evolved drawn from half of the extended pool, {words}"
        claim, contrast = cal.BEATS[own]
        rows.append(cal.row(cal.test_of(claim, cal.SIGN_AUC), null, res[cal.SIGN_AUC]))
        rows.append(cal.row(cal.test_of(contrast, cal.BM_SELECTION), null, res[cal.BM_SELECTION]))
        t = res["testable"]
        notes.append(f"{words}: median {np.median(t):.0f} of 30 null runs testable (range {t.min()}–{t.max()})")
    return rows, notes


def _with_table(section: str, table: list[str]) -> list[str]:
    """The lines of a written section with its (one) table replaced by `table`."""
    lines = section.split("\n")
    at = [i for i, line in enumerate(lines) if line.startswith("|")]
    return lines[: at[0]] + table + lines[at[-1] + 1:] if at else lines + [""] + table


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> None:
    from brachiate.analysis import calibration as cal
    from brachiate.analysis.study import calibration_markdown, null_pool
    from brachiate.evolution.config import preset

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=int, default=1000, help="null studies per test")
    parser.add_argument("--pool", type=int, default=20_000, help="random brachiators drawn for the pool")
    parser.add_argument("--cover", type=float, default=165.0, help="extend the pool to this distance (m)")
    parser.add_argument("--sweep", type=Path, action="append", default=[], help="a sweep whose runs' series "
                        "give the fitted and phase-surrogate nulls (repeatable)")
    parser.add_argument("--random", type=Path, help="a sweep of random-search runs (beats_chance's null)")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "study" / "calibration")
    parser.add_argument("--no-doc", action="store_true", help="do not write docs/study.md")
    parser.add_argument("--strong", type=float, help="only beats_chance in the strong range (null runs centred "
                        "at this distance, m, or beyond), added to the table already written")
    parser.add_argument("--variants", default="state,lineage", help="with --strong: the nulls, among "
                        f"{', '.join(VARIANTS)}")
    parser.add_argument("--seed", type=int, default=10_007, help="with --strong: the null studies' seed (apart "
                        "from the study's seeds)")
    args = parser.parse_args()
    if args.strong is not None:
        return add_strong(args)
    t0 = time.perf_counter()
    series, last = [], []
    for folder in args.sweep:
        s, la, _ = _sweep_data(folder)
        series += s
        last += la
    config = preset("paper")
    pool = null_pool(config, samples=args.pool, cover=args.cover)
    print(f"pool: {pool['distance'].size} random 60-swing brachiators up to {pool['distance'].max():.1f} m, "
          f"{int(pool['level'].max())} levels", flush=True)
    if not last:  # fig6's permutation null needs (P, η) pairs: the pool's own, in groups of a generation's size
        rng = np.random.default_rng(cal.SEED)
        from brachiate.genome import random_population
        from brachiate.simulation import evaluate

        m = evaluate(random_population(rng, 3000, config.genome), body=config.body, settings=config.simulation)
        ok = np.flatnonzero(m["stop_reason"] == "complete")
        last = [(m["periodicity"][ok[i:i + 15]], m["efficiency"][ok[i:i + 15]]) for i in range(0, ok.size - 15, 15)]
    rows = cal.calibrate(samples=args.samples, series=series or None, pool=pool, last=last)
    print(f"calibrated {len(rows)} tests and nulls in {time.perf_counter() - t0:.0f} s", flush=True)
    random_note = ""
    if args.random is not None:
        aucs, rejects = random_search_nulls(args.random, pool)
        rows.append(cal.row(cal.test_of("beats_chance", cal.SIGN_AUC),
                            f"random-search generations ({len(aucs)} testable null runs, groups of 30)", rejects))
        random_note = (f"On random-search runs ({args.random.name}), {len(aucs)} generations had at least 3 distinct "
                       f"fresh 60-swing brachiators matched; their AUC has median {np.median(aucs):.3f} and "
                       f"exceeds 0.5 in {np.mean(np.asarray(aucs) > 0.5):.1%} of them.")
    wall = time.perf_counter() - t0
    runs.make_dirs(args.out)
    runs.write_parquet(args.out / "calibration.parquet", pa.Table.from_pylist(rows))
    command = "python -m studies.study.calibrate " + " ".join(
        [f"--samples {args.samples}", f"--pool {args.pool}"] + [f"--sweep {s}" for s in args.sweep]
        + ([f"--random {args.random}"] if args.random else []))
    (args.out / "provenance.json").write_text(json.dumps({
        "command": command, "commit": _commit(), "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "wall_s": round(wall, 1), "pool": int(pool["distance"].size), "pool_longest": float(pool["distance"].max()),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores"}, indent=1) + "\n")
    text = ["", f"Written by `{command}` (commit {_commit()}, {time.strftime('%Y-%m-%d')}, {wall:.0f} s of wall "
            "time on the shared 2-core machine); the table is results/study/calibration/calibration.parquet. "
            f"Random pool: {pool['distance'].size} random 60-swing brachiators (±1 N·m), the longest "
            f"{pool['distance'].max():.1f} m. A rate over 1.5 α is marked: that test decides nothing.", ""]
    text += calibration_markdown(rows) + [""]
    if random_note:
        text += [random_note, ""]
    if not args.no_doc:
        write_section(ROOT / "docs" / "study.md", SECTION, "\n".join(text), missing="error")
    print("\n".join(text))


def add_strong(args) -> None:
    """--strong: the strong range's rows added to results/study/calibration/ and the page's section."""
    from brachiate.analysis.study import calibration_markdown, null_pool
    from brachiate.docsection import markers
    from brachiate.evolution.config import preset

    t0 = time.perf_counter()
    table = args.out / "calibration.parquet"
    old = runs.read_table(table).to_pylist() if table.is_file() else []
    trace: list = []
    pool = null_pool(preset("paper"), samples=args.pool, cover=args.cover, trace=trace)
    longest = float(pool["distance"].max())
    print(f"pool: {pool['distance'].size} states up to {longest:.1f} m, {len(trace)} levels, "
          f"{trace[-1].simulations if trace else args.pool} simulations", flush=True)
    variants = tuple(v for v in args.variants.split(",") if v)
    if not set(variants) <= set(VARIANTS):
        raise SystemExit(f"calibrate: error: unknown --variants {args.variants!r} (allowed: {', '.join(VARIANTS)})")
    new, notes = strong_range(pool, args.strong, samples=args.samples, variants=variants, seed=args.seed)
    names = {r["null"] for r in new}
    rows = [r for r in old if r["null"] not in names] + new
    wall = time.perf_counter() - t0
    command = (f"python -m studies.study.calibrate --strong {args.strong:g} --samples {args.samples} "
               f"--pool {args.pool}" + (f" --variants {args.variants}" if args.variants != "state,lineage" else "")
               + (f" --seed {args.seed}" if args.seed != 10_007 else ""))
    runs.write_parquet(table, pa.Table.from_pylist(rows))
    prov_path = args.out / "provenance.json"
    prov = json.loads(prov_path.read_text()) if prov_path.is_file() else {}
    added = [a for a in prov.get("added", []) if a.get("command") != command]
    prov["added"] = added + [{"command": command, "commit": _commit(), "wall_s": round(wall, 1),
                              "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                              "pool": int(pool["distance"].size), "pool_longest": longest,
                              "levels": len(trace), "simulations": int(trace[-1].simulations if trace else args.pool),
                              "rows": sorted(names)}]
    prov_path.write_text(json.dumps(prov, indent=1) + "\n")
    where = f"at ≥ {args.strong:g} m" if args.strong > 0 else "at every distance"
    note = (f"The rows {where} were added by `{command}` (commit {_commit()}, "
            f"{time.strftime('%Y-%m-%d')}, {wall:.0f} s of wall time on the shared 2-core machine), on the pool "
            f"extended as `brachiate study` extends it ({pool['distance'].size} states, {len(trace)} levels, the "
            f"longest {longest:.1f} m): " + "; ".join(notes) + ".")
    if not args.no_doc:
        doc = ROOT / "docs" / "study.md"
        begin, end = markers(SECTION)
        text = doc.read_text()
        section = text[text.index(begin) + len(begin) + 1: text.index(end)].rstrip("\n")
        lines = [x for x in _with_table(section, calibration_markdown(rows))
                 if not (x.startswith(note[:19]) and command in x)]
        while lines and not lines[-1]:
            lines.pop()
        write_section(doc, SECTION, "\n".join(lines + ["", note, ""]), missing="error")
    print("\n".join(calibration_markdown(rows)) + "\n\n" + note)


if __name__ == "__main__":
    main()
