"""The reproduction study (docs/study.md): run its two sweeps, study them, and write the numbers into docs/study.md.

    .venv/bin/python -m studies.study                 # run (or finish) both sweeps, then study them
    .venv/bin/python -m studies.study --no-run        # only study the sweep folders already there
    .venv/bin/python -m studies.study --out DIR --local N

The sweeps are studies/study/readings.toml (the stable-rule readings ×
torque bound × mutation, 30 seeds a cell, 100 × 53) and
studies/study/long.toml (two readings over 300 generations). They are
resumable like any sweep: run the command again to finish an interrupted one.
The numbers in docs/study.md between the `study:begin` and `study:end`
markers are written by this command and by nothing else.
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

ROOT = Path(__file__).resolve().parents[2]
SWEEPS = ("readings", "long")
SECTION = "study"  # of docs/study.md


def run_sweeps(out: Path, local: int) -> dict:
    from brachiate import sweep
    from brachiate.cluster import client

    times = {}
    for name in SWEEPS:
        points = sweep.read_sweep(Path(__file__).with_name(f"{name}.toml"))
        before = sum(sweep.run_status(out / name / p.name) == "finished" for p in points)
        t = time.perf_counter()
        outcome = sweep.run(points, out / name, cluster=lambda: client(local=local))
        times[name] = {"runs": len(points), "finished": len(outcome.finals), "failed": len(outcome.errors),
                       "wall_s": time.perf_counter() - t, "ran": len(outcome.finals) - before}
        print(name, times[name], flush=True)
    return times


def _table(rows: list[dict], claims: list[str]) -> list[str]:
    cells = list(dict.fromkeys(r["cell"] for r in rows))
    at = {(r["cell"], r["claim"]): r for r in rows}
    out = ["| cell | " + " | ".join(claims) + " |", "|---|" + "---|" * len(claims)]
    for c in cells:
        out.append(f"| {c} | " + " | ".join(
            f"{at[c, k]['holds']}/{at[c, k]['runs']} [{at[c, k]['ci_low']:.2f}, {at[c, k]['ci_high']:.2f}]"
            if (c, k) in at else "—" for k in claims) + " |")
    return out


def numbers(out: Path, times: dict) -> str:
    from brachiate.analysis import study

    lines = [""]
    lines.append(f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
                 f"written by `python -m studies.study` on {time.strftime('%Y-%m-%d')}.")
    lines.append("")
    for name in SWEEPS:
        folder = out / name
        if not (folder / "sweep.parquet").is_file():
            lines += [f"### {name}", "", "Not run.", ""]
            continue
        t0 = time.perf_counter()
        study.write_study(folder)
        study_s = time.perf_counter() - t0
        kept = ROOT / "results" / "study" / name  # the tables, committed
        kept.mkdir(parents=True, exist_ok=True)
        for f in ("claims_by_run.parquet", "claims_by_cell.parquet", "effects.parquet", "emergence.parquet",
                  "study.html"):
            shutil.copyfile(folder / "study" / f, kept / f)
        by_cell = runs.read_table(folder / "study" / "claims_by_cell.parquet").to_pylist()
        effects = runs.read_table(folder / "study" / "effects.parquet").to_pylist()
        emergence = runs.read_table(folder / "study" / "emergence.parquet").to_pylist()
        sweep_rows = runs.read_table(folder / "sweep.parquet").to_pylist()
        done = sum(r["status"] == "finished" for r in sweep_rows)
        t = times.get(name)
        lines += [f"### {name}", ""]
        ran = t.get("ran", t["finished"]) if t else 0
        lines.append(f"{done} of {len(sweep_rows)} runs finished"
                     + (f"; the last invocation ran {ran} of them in {t['wall_s']:.0f} s of wall time "
                        f"({60 * ran / t['wall_s']:.1f} runs a minute)" if t and t["wall_s"] > 0 else "")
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


def write_doc(text: str) -> None:
    write_section(ROOT / "docs" / "study.md", SECTION, text, missing="error")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "study", help="where the sweeps go")
    parser.add_argument("--local", type=int, default=2, help="local Dask workers")
    parser.add_argument("--no-run", action="store_true", help="only study the sweep folders already there")
    args = parser.parse_args()
    times_path = args.out / "times.json"
    times = json.loads(times_path.read_text()) if times_path.is_file() else {}
    if not args.no_run:
        times.update(run_sweeps(args.out, args.local))
        args.out.mkdir(parents=True, exist_ok=True)
        times_path.write_text(json.dumps(times, indent=1))
    write_doc(numbers(args.out, times))
    print(f"docs/study.md written from {args.out}")


if __name__ == "__main__":
    main()
