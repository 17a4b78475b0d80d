"""The reproduction study (docs/study.md): run its sweeps, study them, and write the numbers into docs/study.md.

    .venv/bin/python -m studies.study                   # run (or finish) every sweep, then study them
    .venv/bin/python -m studies.study --grid extended   # only the controls, optimisers and sensitivity cells
    .venv/bin/python -m studies.study --sweeps controls random --no-run   # study what is there, run nothing
    .venv/bin/python -m studies.study --out DIR --local N

The sweeps, one TOML file each in studies/study/, in the order they run:

- the original grid (``--grid original``): readings.toml (the stable-rule
  readings × torque bound × mutation, 30 seeds a cell, 100 × 53) and
  long.toml (the literal reading over 300 generations);
- the extended grid (``--grid extended``), in priority order: the controls
  (controls.toml: selection on distance alone and no selection; random.toml:
  random search), the paper's arms they are the controls of (paper_arms.toml:
  the readings sweep's ±1 N·m, no-mutation cells again, so that their run
  folders are there), the strong optimisers at the paper's budget
  (optimisers.toml: nsga2 and epscma; best.toml), the sensitivity cells
  (sensitivity.toml: max_swings; sensitivity_time.toml: the swing-time
  limit), and the optimisers at ten times the budget (optimisers_10x.toml,
  best_10x.toml). Each file's comment says its seeds and why. The six
  primary arms (paper_arms' three readings, optimisers' two, best) take
  turns ten seeds at a time, and so do the two 10× files (`TOGETHER`).

They are resumable like any sweep: run the command again to finish an
interrupted one; a sweep stopped part-way is studied as far as it got.
The numbers in docs/study.md between the `study:begin` and `study:end`
markers (the original grid) and between `study-extended:begin` and
`study-extended:end` (the extended grid) are written by this command and by
nothing else; the tables of each sweep, with its sweep.parquet and a
provenance.json (command, sweep file, commit, times), are kept in
results/study/NAME/.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import time
from pathlib import Path

from brachiate import runs
from brachiate.docsection import write_section
from studies import git_commit

ROOT = Path(__file__).resolve().parents[2]
ORIGINAL = ("readings", "long")
EXTENDED = ("controls", "random", "paper_arms", "optimisers", "best", "orbitcma", "sensitivity",
            "sensitivity_time", "optimisers_10x", "best_10x")
SWEEPS = ORIGINAL + EXTENDED
GRIDS = {"all": SWEEPS, "original": ORIGINAL, "extended": EXTENDED}
#: The sections of docs/study.md that each grid's numbers go in (between `NAME:begin` and `NAME:end`).
SECTIONS = {"original": "study", "extended": "study-extended"}


#: Sweeps that run together, in rounds of ROUND more seeds each: a grid stopped part-way then has every one of
#: them at about the same number of seeds, where one after the other would leave the last with none.
TOGETHER = (("paper_arms", "optimisers", "best", "orbitcma"), ("sensitivity", "sensitivity_time"),
            ("optimisers_10x", "best_10x"))
ROUND = 10


def _points(name: str, out: Path | None = None):
    """The sweep `name`'s points, named as their folders in `out / name` are (`sweep.folder_names`)."""
    from brachiate import sweep

    points = sweep.read_sweep(Path(__file__).with_name(f"{name}.toml"))
    return sweep.folder_names(points, out / name) if out is not None else points


def schedule(names) -> list[tuple[str, int | None]]:
    """(sweep, its first N seeds, None for all) in the order they run: each sweep whole, in `names`' order, but
    the sweeps of a TOGETHER group, which take turns, ROUND more seeds at a turn."""
    out: list[tuple[str, int | None]] = []
    placed: set[str] = set()
    for name in names:
        if name in placed:
            continue
        group = [g for g in next((g for g in TOGETHER if name in g), (name,)) if g in names]
        placed.update(group)
        if len(group) == 1:
            out.append((name, None))
            continue
        most = max(len({p.config.seed for p in _points(g)}) for g in group)
        out += [(g, k) for k in range(ROUND, most + ROUND, ROUND) for g in group]
    return out


def run_sweep(out: Path, local: int, name: str, seeds: int | None, times: dict, commit: str) -> None:
    """Run (or finish) the sweep `name`'s runs of its first `seeds` seeds; its times in `times[name]`, summed over
    the turns, kept even when interrupted; `commit`: the checkout's when this command started, the code it runs."""
    from brachiate import sweep
    from brachiate.cluster import client

    points = _points(name, out)
    if seeds is not None:
        first = list(dict.fromkeys(p.config.seed for p in points))[:seeds]
        points = [p for p in points if p.config.seed in first]  # sweep.parquet lists these: every turn's so far
    before = sum(sweep.run_status(out / name / p.name) == "finished" for p in points)
    t = time.perf_counter()
    stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    kept = times.setdefault(name, {"wall_s": 0.0, "ran": 0, "started": stamp, "commits": []})
    try:
        sweep.run(points, out / name, cluster=lambda: client(local=local))
    finally:
        after = sum(sweep.run_status(out / name / p.name) == "finished" for p in points)
        every = _points(name, out)
        kept.update(runs=len(every), finished=sum(sweep.run_status(out / name / p.name) == "finished" for p in every),
                    wall_s=kept["wall_s"] + time.perf_counter() - t, ran=kept["ran"] + after - before,
                    ended=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
        if commit not in kept.setdefault("commits", []):
            kept["commits"].append(commit)
        print(name, seeds, kept, flush=True)


def _held(r: dict) -> str:
    """Holds over the testable runs, its Wilson interval, and the untestable runs counted beside."""
    n = r.get("testable", r["runs"])
    text = f"{r['holds']}/{n} [{r['ci_low']:.2f}, {r['ci_high']:.2f}]" if n else "untestable"
    return text + (f" ({r['runs'] - n} untestable)" if n and r["runs"] > n else "")


def _table(rows: list[dict], claims: list[str]) -> list[str]:
    cells = list(dict.fromkeys(r["cell"] for r in rows))
    at = {(r["cell"], r["claim"]): r for r in rows}
    out = ["| cell | " + " | ".join(claims) + " |", "|---|" + "---|" * len(claims)]
    for c in cells:
        out.append(f"| {c} | " + " | ".join(_held(at[c, k]) if (c, k) in at else "—" for k in claims) + " |")
    return out


def numbers(out: Path, times: dict, names=SWEEPS) -> str:
    from brachiate.analysis import study

    lines = [""]
    lines.append(f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
                 f"written by `python -m studies.study` on {time.strftime('%Y-%m-%d')}.")
    lines.append("")
    for name in names:
        folder = out / name
        if not (folder / "sweep.parquet").is_file():
            lines += [f"### {name}", "", f"Not run (studies/study/{name}.toml).", ""]
            continue
        t0 = time.perf_counter()
        study.write_study(folder)
        study_s = time.perf_counter() - t0
        kept = ROOT / "results" / "study" / name  # the tables, committed
        kept.mkdir(parents=True, exist_ok=True)
        for f in ("claims_by_run.parquet", "claims_by_cell.parquet", "effects.parquet", "emergence.parquet",
                  "tests.parquet", "calibration.parquet", "runs.parquet", "study.html"):
            if (folder / "study" / f).is_file():
                shutil.copyfile(folder / "study" / f, kept / f)
        shutil.copyfile(folder / "sweep.parquet", kept / "sweep.parquet")  # the per-run final measures
        (kept / "provenance.json").write_text(json.dumps({
            "command": "python -m studies.study", "sweep_file": f"studies/study/{name}.toml",
            "commit": git_commit(), "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "run_times": times.get(name), "study_s": round(study_s, 1)}, indent=1) + "\n")
        by_cell = runs.read_table(folder / "study" / "claims_by_cell.parquet").to_pylist()
        effects = runs.read_table(folder / "study" / "effects.parquet").to_pylist()
        emergence = runs.read_table(folder / "study" / "emergence.parquet").to_pylist()
        sweep_rows = runs.read_table(folder / "sweep.parquet").to_pylist()
        done = sum(r["status"] == "finished" for r in sweep_rows)
        t = times.get(name)
        lines += [f"### {name}", ""]
        ran = t.get("ran", t["finished"]) if t else 0
        lines.append(f"{done} of {len(sweep_rows)} runs finished"
                     + (f"; this command ran {ran} of them in {t['wall_s']:.0f} s of wall time, summed over its "
                        f"invocations ({60 * ran / t['wall_s']:.1f} runs a minute)" if t and t["wall_s"] > 0 else "")
                     + f"; study {study_s:.0f} s.")
        unfinished = [r["run"] for r in sweep_rows if r["status"] != "finished"]
        if unfinished:
            lines.append(f"Not finished ({len(unfinished)}): " + ", ".join(unfinished[:40])
                         + (" …" if len(unfinished) > 40 else ""))
        lines += ["", "Hold rates, runs in which the claim holds / runs, Wilson 95% interval:", ""]
        claims = list(study.CLAIMS)
        lines += _table(by_cell, claims[:6]) + [""] + _table(by_cell, claims[6:]) + [""]
        sig = [e for e in effects if e["p_holm"] == e["p_holm"] and e["p_holm"] < 0.05]
        lines.append(f"Factor effects at Holm-corrected p < 0.05 ({len(sig)} of {len(effects)} comparisons):")
        lines.append("")
        if sig:
            lines += ["| factor | claim | level a | holds a | level b | holds b | p (Holm) |",
                      "|---|---|---|---|---|---|---|"]
            lines += [f"| {e['factor']} | {e['claim']} | {e['level_a']} | {e['holds_a']}/{e['runs_a']} | "
                      f"{e['level_b']} | {e['holds_b']}/{e['runs_b']} | {e['p_holm']:.2g} |" for e in sig]
        else:
            lines.append("none.")
        lines += ["", "Correlations combined across seeds (Fisher z, t interval over the runs):", "",
                  "| cell | claim | runs | r | 95% interval |", "|---|---|---|---|---|"]
        lines += [f"| {e['cell']} | {e['claim']} | {e['runs']} | {e['r']:.2f} | "
                  f"[{e['ci_low']:.2f}, {e['ci_high']:.2f}] |"
                  for e in emergence]
        lines.append("")
    return "\n".join(lines)


def _status_line(name: str, folder: Path, times: dict) -> list[str]:
    rows = runs.read_table(folder / "sweep.parquet").to_pylist()
    done = sum(r["status"] == "finished" for r in rows)
    t = times.get(name)
    ran = t.get("ran", 0) if t else 0
    return [f"- `{name}` ({len(_points(name))} runs in studies/study/{name}.toml): {done} finished"
            + (f"; this command ran {ran} of them in {t['wall_s']:.0f} s of wall time, summed over its invocations "
               f"({60 * ran / t['wall_s']:.1f} runs a minute, nice'd, `--local 2`)" if t and t["wall_s"] > 0 else "")
            + "."]


def extended_numbers(out: Path, times: dict, *, claims: bool = False) -> str:
    """The extended grid's section: each sweep's state, and the per-run statistics of `studies.study.per_run`
    (kept in results/study/extended/); with `claims`, each sweep's study of the earlier claims as well
    (`numbers`: brachiate.analysis.study, which simulates its random pool)."""
    import warnings

    from studies.study import per_run

    lines = ["", f"Written by `python -m studies.study --grid extended` on {time.strftime('%Y-%m-%d %H:%M')} UTC "
             f"(commit {git_commit()[:7]}; {platform.machine()}, {os.cpu_count()} cores).", "", "Sweeps:", ""]
    for name in EXTENDED:
        folder = out / name
        if not (folder / "sweep.parquet").is_file():
            lines.append(f"- `{name}` ({len(_points(name))} runs in studies/study/{name}.toml): not run.")
            continue
        lines += _status_line(name, folder, times)
        kept = ROOT / "results" / "study" / name
        kept.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(folder / "sweep.parquet", kept / "sweep.parquet")  # the per-run final measures
        (kept / "provenance.json").write_text(json.dumps({
            "command": "python -m studies.study --grid extended", "sweep_file": f"studies/study/{name}.toml",
            "commit": git_commit(), "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "run_times": times.get(name)}, indent=1) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # scipy on arms of one or two runs: their p are NaN
        rows = per_run.collect(out)
        if rows:
            kept = ROOT / "results" / "study" / "extended"
            kept.mkdir(parents=True, exist_ok=True)
            import pyarrow as pa

            runs.write_parquet(kept / "per_run.parquet", pa.Table.from_pylist(rows))
            stored, agree, compared = per_run.stored_paper_arms(rows)
            summary = per_run.tests(rows + stored)
            (kept / "per_arm.json").write_text(json.dumps(summary, indent=1) + "\n")
            lines += ["", "Per-run statistics (`studies.study.per_run`; one row a run in "
                      "results/study/extended/per_run.parquet), medians over each arm's runs; p: the "
                      "pre-registered one-sided tests, uncorrected (Brunner–Munzel against the `neutral` control "
                      "for emergence and trend, Wilcoxon signed-rank of z > 0 for fig6). The rows `readings "
                      "(stored)` are the readings sweep's fig5 r of the same arms at all 30 seeds "
                      f"(results/study/readings/claims_by_run.parquet): {agree} of the {compared} paper_arms reruns "
                      "reproduce them to 1e-9.", "", per_run.markdown(summary)]
    if claims:
        lines.append(numbers(out, times, tuple(n for n in EXTENDED if (out / n / "sweep.parquet").is_file())))
    return "\n".join(lines) + "\n"


def write_doc(grid: str, text: str) -> None:
    write_section(ROOT / "docs" / "study.md", SECTIONS[grid], text, missing="error")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "study", help="where the sweeps go")
    parser.add_argument("--local", type=int, default=2, help="local Dask workers")
    parser.add_argument("--no-run", action="store_true", help="only study the sweep folders already there")
    parser.add_argument("--grid", choices=sorted(GRIDS), default="all", help="which sweeps (the docstring)")
    parser.add_argument("--sweeps", nargs="+", choices=SWEEPS, help="these sweeps only, in this order")
    parser.add_argument("--claims", action="store_true",
                        help="the extended grid's sweeps studied for the earlier claims too (slow: random pools)")
    args = parser.parse_args()
    names = tuple(args.sweeps) if args.sweeps else GRIDS[args.grid]
    times_path = args.out / "times.json"
    times = json.loads(times_path.read_text()) if times_path.is_file() else {}
    if not args.no_run:
        args.out.mkdir(parents=True, exist_ok=True)
        commit = git_commit()
        try:
            for name, seeds in schedule(names):
                run_sweep(args.out, args.local, name, seeds, times, commit)
                times_path.write_text(json.dumps(times, indent=1))
        finally:  # an interrupted grid keeps the times of what ran
            times_path.write_text(json.dumps(times, indent=1))
    if set(ORIGINAL) & set(names):
        write_doc("original", numbers(args.out, times, ORIGINAL))
    if set(EXTENDED) & set(names):
        write_doc("extended", extended_numbers(args.out, times, claims=args.claims))
    print(f"docs/study.md written from {args.out}")


if __name__ == "__main__":
    main()
