"""The main job's wall time: `brachiate evolve --preset paper` with its report, warm (writes docs/main_job.json
and its line in docs/performance.md).

    .venv/bin/python -m benchmarks.main_job [--repeats 5] [--no-write]

One untimed run first (the JIT cache and the page cache warm), then `--repeats` fresh processes of the whole
job (`make run`'s command: evolve, then the report, into a new folder each) and of `brachiate report` alone on
the finished run. The load average is recorded beside every time: a time taken while other processes share
the cores is not this job's, and the JSON says so rather than hiding it.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
JSON = ROOT / "docs" / "main_job.json"
PERFORMANCE = ROOT / "docs" / "performance.md"
MARK = "<!-- benchmarks.main_job -->"


def _cli() -> str:
    here = Path(sys.executable).with_name("brachiate")
    return str(here) if here.is_file() else "brachiate"


def _commit() -> str:
    """HEAD's short hash, with "+uncommitted" when the working tree differs from it (what was timed is not
    HEAD then)."""
    def git(*a):
        return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True).stdout.strip()

    dirty = git("status", "--porcelain", "--untracked-files=no")
    return git("rev-parse", "--short", "HEAD") + ("+uncommitted" if dirty else "")


def _timed(cmd: list[str]) -> dict:
    load = os.getloadavg()[0]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return {"wall_s": round(time.perf_counter() - t, 3), "load_before": round(load, 2),
            "load_after": round(os.getloadavg()[0], 2)}


def measure(repeats: int) -> dict:
    cli = _cli()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        subprocess.run([cli, "evolve", "--preset", "paper", "--out", str(tmp / "warm"), "--quiet"], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        job, report = [], []
        for i in range(repeats):
            job.append(_timed([cli, "evolve", "--preset", "paper", "--out", str(tmp / f"run{i}"), "--quiet"]))
            report.append(_timed([cli, "report", str(tmp / "warm"), "--out", str(tmp / f"report{i}")]))
    return {
        "command": "brachiate evolve --preset paper --out DIR --quiet (report included); brachiate report DIR",
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "python": platform.python_version(),
        "commit": _commit(),
        "repeats": repeats,
        "main_job": job,
        "report_alone": report,
        "main_job_median_s": statistics.median(r["wall_s"] for r in job),
        "report_alone_median_s": statistics.median(r["wall_s"] for r in report),
        "load_average_max": max(max(r["load_before"], r["load_after"]) for r in job + report),
    }


def line(doc: dict) -> str:
    loaded = doc["load_average_max"] > 0.5 * (os.cpu_count() or 1)
    return (f"{MARK} Main job warm (`python -m benchmarks.main_job`, {doc['date']}, {doc['machine']}, commit "
            f"{doc['commit']}): evolve and report {doc['main_job_median_s']:.1f} s, the report alone "
            f"{doc['report_alone_median_s']:.1f} s (medians of {doc['repeats']}); load average up to "
            f"{doc['load_average_max']:.1f}" + (" — the cores were shared, so these are not the job's own times"
                                                 if loaded else "") + ".")


def write(doc: dict) -> None:
    JSON.write_text(json.dumps(doc, indent=2) + "\n")
    text = PERFORMANCE.read_text()
    lines = text.splitlines()
    for i in [i for i, ln in enumerate(lines) if ln.startswith(MARK)][::-1]:  # the last run's line goes
        del lines[i: i + 2 if i + 1 < len(lines) and not lines[i + 1] else i + 1]
    at = next((i for i, ln in enumerate(lines) if ln.startswith("## Scaling")), len(lines))
    lines[at:at] = [line(doc), ""]
    PERFORMANCE.write_text("\n".join(lines) + "\n")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--no-write", action="store_true", help="print the JSON, write nothing")
    args = ap.parse_args(argv)
    doc = measure(args.repeats)
    print(json.dumps(doc, indent=2))
    print(line(doc))
    if not args.no_write:
        write(doc)


if __name__ == "__main__":
    main()
