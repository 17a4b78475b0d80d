"""The reproduction study (docs/study.md): one command runs its sweeps, studies them, runs the primary analysis
and writes the numbers into docs/study.md.

    .venv/bin/python -m studies.study                   # run (or finish) every sweep, study them, write the page
    .venv/bin/python -m studies.study --grid extended   # only the controls, optimisers and sensitivity cells
    .venv/bin/python -m studies.study --grid extended --dry-run   # print the steps it would take, do nothing
    .venv/bin/python -m studies.study --sweeps controls random --no-run   # study what is there, run nothing
    .venv/bin/python -m studies.study --out DIR --local N

The steps (`plan`), in order:

1. *run*: each sweep's runs not yet finished (`run_sweep`, resumable), in `schedule`'s order;
2. *study*: `brachiate study` of each sweep (`brachiate.analysis.study.write_study` into SWEEP_DIR/study/),
   and of the sweeps of `MEASURES` again under each secondary periodicity measure (into
   SWEEP_DIR/study-MEASURE/); a study whose stamp (the runs finished, the measure, the samples, the
   analysis code) matches is up to date and skipped (`--restudy`: never skipped). Its tables are kept in
   results/study/NAME/ (results/study/NAME/MEASURE/ for a measure's);
3. *primary*: the pre-registered family and the secondary families (`studies.study.primary.analyse`),
   into results/study/primary/ and docs/study.md's study-primary, study-earlier and study-sensitivity
   sections;
4. *write*: docs/study.md's study (the original grid) and study-extended sections.

The sweeps, one TOML file each in studies/study/, in the order they run:

- the original grid (``--grid original``): readings.toml (the stable-rule
  readings × torque bound × mutation, 30 seeds a cell, 100 × 53) and
  long.toml (the literal reading over 300 generations);
- the extended grid (``--grid extended``), in priority order: the controls
  (controls.toml: selection on distance alone and no selection; random.toml:
  random search), the paper's arms they are the controls of (paper_arms.toml:
  the readings sweep's ±1 N·m, no-mutation cells again, so that their run
  folders are there), the strong optimisers at the paper's budget
  (optimisers.toml: nsga2 and epscma; best.toml: the preset best as it was,
  epscma; orbitcma.toml: the preset best as it is now), the sensitivity cells
  (sensitivity.toml: max_swings; sensitivity_time.toml: the swing-time
  limit; sensitivity_inversion.toml: the inversion stop off), and the
  optimisers at ten times the budget (optimisers_10x.toml, best_10x.toml), and
  amendment 2's confirmation runs on fresh seeds (confirm.toml: the three
  readings; confirm_nsga2.toml), and the preset best as it is now at ten
  times the budget (orbitcma_10x.toml, exploratory).
  Each file's comment says its seeds and why. The seven primary arms
  (paper_arms' three readings, optimisers' two, best, orbitcma) take turns
  ten seeds at a time, and so do the three sensitivity files and the two
  10× files (`TOGETHER`).

They are resumable like any sweep: run the command again to finish an
interrupted one; a sweep stopped part-way is studied as far as it got.
The numbers in docs/study.md between the `NAME:begin` and `NAME:end`
markers of the sections above are written by this command and by nothing
else; the tables of each sweep, with its sweep.parquet and a
provenance.json (command, sweep file, commit, times), are kept in
results/study/NAME/.
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import os
import platform
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from brachiate import runs
from brachiate.docsection import write_section
from studies import git_commit, shown

ROOT = Path(__file__).resolve().parents[2]
ORIGINAL = ("readings", "long")
EXTENDED = ("controls", "random", "paper_arms", "optimisers", "best", "orbitcma", "sensitivity",
            "sensitivity_time", "sensitivity_inversion", "optimisers_10x", "best_10x", "confirm", "confirm_nsga2",
            "orbitcma_10x")
SWEEPS = ORIGINAL + EXTENDED
GRIDS = {"all": SWEEPS, "original": ORIGINAL, "extended": EXTENDED}
#: The sections of docs/study.md that each grid's numbers go in (between `NAME:begin` and `NAME:end`).
SECTIONS = {"original": "study", "extended": "study-extended"}


#: The sweeps studied again under each secondary periodicity measure (docs/study.md, the amendment: the
#: sensitivity family's measure cells read the `complete` arm, and the neutral control under the same measure).
MEASURES = {"controls": ("steady", "scaled", "fixed_point"), "paper_arms": ("steady", "scaled", "fixed_point")}
#: The code a study's numbers depend on: a change to it makes every study out of date (`stamp`).
ANALYSIS = ("src/brachiate/analysis/claims.py", "src/brachiate/analysis/study.py",
            "src/brachiate/analysis/calibration.py", "src/brachiate/analysis/stats.py", "src/brachiate/periodicity.py",
            "src/brachiate/orbit_periodicity.py", "src/brachiate/return_map.py")
STUDY = "study"
#: The sweep whose `neutral` cell is the reference of the other sweeps' tests against the neutral control.
CONTROLS = "controls"
STUDY_TABLES = ("claims_by_run.parquet", "claims_by_cell.parquet", "effects.parquet", "emergence.parquet",
                "tests.parquet", "calibration.parquet", "runs.parquet", "study.html")


@dataclass(frozen=True)
class Step:
    """One step of the command (`plan`): run a sweep's first `seeds` seeds (None: all), study a sweep under a
    measure, the primary analysis, or write the page's sections; `note`: why it would be skipped."""

    kind: str  # run | study | primary | write
    name: str = ""
    seeds: int | None = None
    measure: str = "paper"
    note: str = ""

    def describe(self, out: Path) -> str:
        if self.kind == "run":
            return (f"run     {self.name}: " + ("every seed" if self.seeds is None else f"its first {self.seeds} seeds")
                    + f" (studies/study/{self.name}.toml into {out / self.name})")
        if self.kind == "study":
            flag = "" if self.measure == "paper" else f" --measure {self.measure}"
            return (f"study   brachiate study{flag} {out / self.name} --out {study_dir(out, self.name, self.measure)}"
                    + (f"  [{self.note}]" if self.note else ""))
        if self.kind == "primary":
            return f"primary python -m studies.study.primary --out {out}  (sections study-primary, study-earlier, " \
                   "study-sensitivity)"
        return f"write   docs/study.md sections {self.name}"


def study_dir(out: Path, name: str, measure: str = "paper") -> Path:
    return out / name / (STUDY if measure == "paper" else f"{STUDY}-{measure}")


def _analysis_hash() -> str:
    h = hashlib.sha256()
    for f in ANALYSIS:
        h.update((ROOT / f).read_bytes())
    return h.hexdigest()[:16]


def stamp(out: Path, name: str, measure: str, null_samples: int, calibration_samples: int) -> dict:
    """What a study of sweep `name` under `measure` depends on: its finished runs, the samples, the code."""
    rows = runs.read_table(out / name / "sweep.parquet").to_pylist()
    return {"finished": sorted(r["run"] for r in rows if r["status"] == "finished"), "measure": measure,
            "null_samples": null_samples, "calibration_samples": calibration_samples, "analysis": _analysis_hash()}


def _read_stamp(folder: Path) -> dict:
    path = folder / "stamp.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def up_to_date(out: Path, name: str, measure: str, null_samples: int, calibration_samples: int) -> bool:
    if not (out / name / "sweep.parquet").is_file():
        return False
    kept = _read_stamp(study_dir(out, name, measure))
    kept.pop("wall_s", None)
    kept.pop("written", None)
    return kept == stamp(out, name, measure, null_samples, calibration_samples)


def plan(out: Path, names, *, run: bool = True, restudy: bool = False, null_samples: int = 20_000,
         calibration_samples: int = 300) -> list[Step]:
    """The command's steps, in order (module docstring). A sweep neither run here nor there is not studied;
    a study already up to date carries the note that it will be skipped (unless the runs change it)."""
    steps = [Step("run", name, seeds) for name, seeds in schedule(names)] if run else []
    studied = [n for n in names if run or (out / n / "sweep.parquet").is_file()]
    # the controls first: their neutral cell is every other sweep's reference
    order = sorted(studied, key=lambda n: n != CONTROLS)
    pairs = [(n, "paper") for n in order]
    pairs += [(n, m) for m in dict.fromkeys(m for ms in MEASURES.values() for m in ms) for n in order
              if m in MEASURES.get(n, ())]
    for n, m in pairs:
        fresh = not restudy and up_to_date(out, n, m, null_samples, calibration_samples)
        steps.append(Step("study", n, measure=m, note="up to date now: skipped unless the runs change it"
                          if fresh else ""))
    if set(EXTENDED) & set(names):
        steps.append(Step("primary"))
    sections = [SECTIONS[g] for g in ("original", "extended") if set(GRIDS[g]) & set(names)]
    steps.append(Step("write", ", ".join(sections)))
    return steps


def study_sweep(out: Path, name: str, measure: str, *, null_samples: int, calibration_samples: int,
                restudy: bool = False) -> bool:
    """`brachiate study` of sweep `name` under `measure` unless up to date (True: studied); its tables into
    results/study/NAME/ (NAME/MEASURE/ for a secondary measure), with the stamp and the wall time."""
    from brachiate.analysis import study

    if not (out / name / "sweep.parquet").is_file():
        print(f"study {name}: not run, nothing to study", flush=True)
        return False
    if not restudy and up_to_date(out, name, measure, null_samples, calibration_samples):
        print(f"study {name} ({measure}): up to date", flush=True)
        return False
    where = study_dir(out, name, measure)
    reference = None
    if name != CONTROLS and (ref := study_dir(out, CONTROLS, measure) / "claims_by_run.parquet").is_file():
        reference = [r for r in runs.read_table(ref).to_pylist() if r["cell"] == f"{study.OBJECTIVE}=neutral"]
    t0 = time.perf_counter()
    study.write_study(out / name, out=where, null_samples=null_samples, measure=measure,
                      calibration_samples=calibration_samples, reference_rows=reference or None)
    wall = time.perf_counter() - t0
    kept_stamp = {**stamp(out, name, measure, null_samples, calibration_samples), "wall_s": round(wall, 1),
                  "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    (where / "stamp.json").write_text(json.dumps(kept_stamp, indent=1) + "\n")
    kept = ROOT / "results" / "study" / name / ("" if measure == "paper" else measure)
    kept.mkdir(parents=True, exist_ok=True)
    tables = STUDY_TABLES if measure == "paper" else ("claims_by_run.parquet", "tests.parquet")
    for f in tables:
        if (where / f).is_file():
            shutil.copyfile(where / f, kept / f)
    flag = "" if measure == "paper" else f" --measure {measure}"
    (kept / "study_provenance.json").write_text(json.dumps({
        "command": f"python -m studies.study (brachiate study{flag} {shown(out / name)})", "null_samples": null_samples,
        "calibration_samples": calibration_samples, "reference": f"{CONTROLS}'s neutral cell" if reference else None,
        "commit": git_commit()[:7], "wall_s": round(wall, 1),
        "load_average": open("/proc/loadavg").read().split()[:3] if Path("/proc/loadavg").is_file() else None},
        indent=1) + "\n")
    print(f"study {name} ({measure}): {wall:.0f} s", flush=True)
    return True


#: Sweeps that run together, in rounds of ROUND more seeds each: a grid stopped part-way then has every one of
#: them at about the same number of seeds, where one after the other would leave the last with none.
TOGETHER = (("paper_arms", "optimisers", "best", "orbitcma"),
            ("sensitivity", "sensitivity_time", "sensitivity_inversion"), ("optimisers_10x", "best_10x"),
            ("confirm", "confirm_nsga2"))
ROUND = 10


@functools.cache
def _read_points(name: str) -> tuple:
    from brachiate import sweep

    return tuple(sweep.read_sweep(Path(__file__).with_name(f"{name}.toml")))


def _points(name: str, out: Path | None = None) -> list:
    """The sweep `name`'s points, named as their folders in `out / name` are (`sweep.folder_names`)."""
    from brachiate import sweep

    points = list(_read_points(name))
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
        if not (folder / STUDY / "claims_by_cell.parquet").is_file():
            lines += [f"### {name}", "", "Not studied yet (the command's study step).", ""]
            continue
        study_s = _read_stamp(folder / STUDY).get("wall_s", float("nan"))
        kept = ROOT / "results" / "study" / name
        kept.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(folder / "sweep.parquet", kept / "sweep.parquet")  # the per-run final measures
        (kept / "provenance.json").write_text(json.dumps({
            "command": "python -m studies.study", "sweep_file": f"studies/study/{name}.toml",
            "commit": git_commit(), "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "run_times": times.get(name), "study_s": study_s}, indent=1) + "\n")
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

    lines = ["", f"Written by `python -m studies.study` on {time.strftime('%Y-%m-%d %H:%M')} UTC "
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
                      "one-sided tests, uncorrected (Brunner–Munzel against the `neutral` control for emergence and, "
                      "secondary since the amendment, for the trend; the sign test of τ > 0, the trend's primary "
                      "test; Wilcoxon signed-rank of z > 0 for fig6). The verdicts are the primary analysis's. "
                      "The rows `readings (stored)` are the readings sweep's fig5 r of the same arms at all 30 seeds "
                      f"(results/study/readings/claims_by_run.parquet): {agree} of the {compared} paper_arms reruns "
                      "reproduce them to 1e-9.", "", per_run.markdown(summary)]
    if claims:
        lines.append(numbers(out, times, tuple(n for n in EXTENDED if (out / n / "sweep.parquet").is_file())))
    return "\n".join(lines) + "\n"


def write_doc(grid: str, text: str) -> None:
    write_section(ROOT / "docs" / "study.md", SECTIONS[grid], text, missing="error")


def record_times(path: Path, name: str, entry: dict) -> dict:
    """Write sweep `name`'s time record into the times file at `path`, as the file is now: another
    `studies.study` process may have recorded its own sweeps there since this one read it, and those are
    kept. The file is replaced whole (written beside it, then renamed). Returns every record in it."""
    times = json.loads(path.read_text()) if path.is_file() else {}
    times[name] = entry
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(times, indent=1))
    tmp.replace(path)
    return times


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "study", help="where the sweeps go")
    parser.add_argument("--local", type=int, default=2, help="local Dask workers")
    parser.add_argument("--no-run", action="store_true", help="only study the sweep folders already there")
    parser.add_argument("--dry-run", action="store_true", help="print the steps it would take; do nothing")
    parser.add_argument("--restudy", action="store_true", help="study every sweep again, up to date or not")
    parser.add_argument("--grid", choices=sorted(GRIDS), default="all", help="which sweeps (the docstring)")
    parser.add_argument("--sweeps", nargs="+", choices=SWEEPS, help="these sweeps only, in this order")
    parser.add_argument("--null-samples", type=int, default=20_000, help="brachiate study's random pool")
    parser.add_argument("--calibration-samples", type=int, default=300, help="brachiate study's null studies a test")
    parser.add_argument("--claims", action="store_true",
                        help="the extended grid's hold-rate tables in its section too")
    args = parser.parse_args(argv)
    names = tuple(args.sweeps) if args.sweeps else GRIDS[args.grid]
    samples = {"null_samples": args.null_samples, "calibration_samples": args.calibration_samples}
    steps = plan(args.out, names, run=not args.no_run, restudy=args.restudy, **samples)
    if args.dry_run:
        print(f"python -m studies.study would take these {len(steps)} steps (nothing is run):")
        for i, step in enumerate(steps, 1):
            print(f"{i:3d}. {step.describe(args.out)}")
        return 0
    times_path = args.out / "times.json"
    times = json.loads(times_path.read_text()) if times_path.is_file() else {}
    commit = git_commit()
    for step in steps:
        t0 = time.perf_counter()
        print(time.strftime("%H:%M:%S"), step.describe(args.out), "| load", open("/proc/loadavg").read().split()[:3]
              if Path("/proc/loadavg").is_file() else "", flush=True)
        if step.kind == "run":
            args.out.mkdir(parents=True, exist_ok=True)
            try:
                run_sweep(args.out, args.local, step.name, step.seeds, times, commit)
            finally:  # an interrupted grid keeps the times of what ran
                times = record_times(times_path, step.name, times[step.name]) if step.name in times else times
        elif step.kind == "study":
            study_sweep(args.out, step.name, step.measure, restudy=args.restudy, **samples)
        elif step.kind == "primary":
            from studies.study import primary

            primary.analyse(args.out)
        else:
            if set(ORIGINAL) & set(names):
                write_doc("original", numbers(args.out, times, ORIGINAL))
            if set(EXTENDED) & set(names):
                write_doc("extended", extended_numbers(args.out, times, claims=args.claims))
        print(time.strftime("%H:%M:%S"), f"  done in {time.perf_counter() - t0:.0f} s", flush=True)
    print(f"docs/study.md written from {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
