"""The main job's wall time: `brachiate evolve --preset paper` with its report, warm
(writes results/performance/main_job.json
and its line in docs/performance.md).

    .venv/bin/python -m benchmarks.main_job [--repeats 5] [--no-write]
    .venv/bin/python -m benchmarks.main_job --baseline REV [--repeats 3]   # before and after, interleaved

One untimed run first (the JIT cache and the page cache warm), then `--repeats` fresh processes of the whole
job (`make run`'s command: evolve, then the report, into a new folder each) and of `brachiate report` alone on
the finished run. Beside every time, the CPU the machine's other processes used meanwhile (from /proc/stat,
less the command's own): a time taken while other processes share the cores is not this job's, and the JSON
says so rather than hiding it. Then, in one process, every stage one after the other (`stages_s`), and from
them the least the job can take on this machine's cores (`floor_s`).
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
RESULTS = ROOT / "results" / "performance"  # the numbers; the tables go in docs/performance.md
JSON = RESULTS / "main_job.json"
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


def _busy_s() -> float | None:
    """CPU seconds every process of the machine has used since boot (/proc/stat; None where there is none)."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except OSError:
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[:8])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def _timed(cmd: list[str]) -> dict:
    """The command's wall time, and how much CPU the machine's other processes used meanwhile (`others_cpu_s`:
    the machine's busy time less the command's own; near 0 when the cores were the command's alone)."""
    import resource

    load = os.getloadavg()[0]
    busy, own = _busy_s(), resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    after, own_after = _busy_s(), resource.getrusage(resource.RUSAGE_CHILDREN)
    mine = (own_after.ru_utime - own.ru_utime) + (own_after.ru_stime - own.ru_stime)
    others = None if busy is None else round(max(0.0, after - busy - mine), 2)
    return {"wall_s": round(wall, 3), "cpu_s": round(mine, 3), "others_cpu_s": others, "load_before": round(load, 2),
            "load_after": round(os.getloadavg()[0], 2)}


def stages(folder: Path) -> dict:
    """Where the job's time goes, one stage after the other in this one process (`--stages DIR`): imports, the
    evolution, and every part of the report as it makes them: the claims (scipy.stats imported), the periodic
    gaits, each figure's chart (drawn by the page: data here), the linked scatter and the page."""
    import shutil

    t = [time.perf_counter()]
    out: dict[str, float] = {}

    def lap(name: str) -> None:
        t.append(time.perf_counter())
        out[name] = round(t[-1] - t[-2], 3)

    import brachiate.cli  # noqa: F401 - what the command imports first
    from brachiate import evolve
    from brachiate.evolution import preset
    lap("import brachiate.cli")
    shutil.rmtree(folder, ignore_errors=True)
    evolve(preset("paper"), out=folder)
    lap("evolve (paper, seed 0)")
    from brachiate.analysis import charts, data, figures, report
    lap("import the report (jinja2 at first use)")
    run = data.load_run(folder)
    _ = run.best_result
    lap("read the run, simulate its best")
    from brachiate.analysis.claims import claims, correlations
    claims([run], correlations([run]))
    lap("claims and correlations (scipy.stats imported)")
    figures.gaits_of(run)
    lap("periodic gaits (fixed points, orbits)")
    for spec in figures.registered():
        charts.chart(spec.name, run if spec.scope == "run" else [run])
        lap(f"chart {spec.name}")
    report.linked_scatter([run])
    lap("the linked scatter (each generation's front simulated)")
    report.environment().get_template("run.html")
    lap("the page's template (jinja2)")
    return out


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
        r = subprocess.run([sys.executable, "-m", "benchmarks.main_job", "--stages", str(tmp / "stages")],
                           cwd=ROOT, check=True, capture_output=True, text=True)
        stage = json.loads(r.stdout)
    report_cpu = sum(v for k, v in stage.items() if not k.startswith(("import brachiate", "evolve")))
    cores = os.cpu_count() or 1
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
        # the CPU the command's processes used (all of them, both cores): less disturbed by other processes
        "main_job_cpu_median_s": statistics.median(r["cpu_s"] for r in job),
        "report_alone_cpu_median_s": statistics.median(r["cpu_s"] for r in report),
        "load_average_max": max(max(r["load_before"], r["load_after"]) for r in job + report),
        # what other processes took of the cores while the commands ran (CPU seconds a second of wall time)
        "others_share_max": max((r["others_cpu_s"] or 0.0) / r["wall_s"] for r in job + report),
        "stages_s": stage,
        # the report's stages, summed: one core's work; spread over every core without loss, the least it can take
        "report_one_core_s": round(report_cpu, 3),
        "floor_s": round(stage["import brachiate.cli"] + stage["evolve (paper, seed 0)"] + report_cpu / cores, 3),
    }


def against(baseline: str, repeats: int) -> dict:
    """The main job and the report alone, of the baseline commit `baseline` (its source tree by `git archive`,
    run with this venv's packages) and of the working tree, in turn, `repeats` rounds: a burst of load on the
    shared machine hits both alike. Each side's minimum over the rounds (the least disturbed), with the load
    average around each command; printed, and written to results/performance/main_job_against.json."""
    import tarfile

    rev = subprocess.run(["git", "rev-parse", "--short", baseline], cwd=ROOT, check=True, capture_output=True,
                         text=True).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        archive = subprocess.run(["git", "archive", rev, "src"], cwd=ROOT, check=True, capture_output=True).stdout
        import io

        with tarfile.open(fileobj=io.BytesIO(archive)) as t:
            t.extractall(tmp / "base", filter="data")
        trees = {"baseline": tmp / "base" / "src", "working tree": ROOT / "src"}

        def cmd(tree: str, *args: str) -> list[str]:
            return ["env", f"PYTHONPATH={trees[tree]}", sys.executable, "-m", "brachiate", *args]

        for tree in trees:  # untimed: the JIT caches and the page cache warm, each tree's run to report
            subprocess.run(cmd(tree, "evolve", "--preset", "paper", "--out", str(tmp / f"{tree}-warm"), "--quiet"),
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        out: dict = {t: {"main_job": [], "report_alone": []} for t in trees}
        for i in range(repeats):
            for tree in (list(trees) if i % 2 == 0 else list(trees)[::-1]):
                out[tree]["main_job"].append(_timed(cmd(tree, "evolve", "--preset", "paper", "--out",
                                                        str(tmp / f"{tree}-{i}"), "--quiet")))
                out[tree]["report_alone"].append(_timed(cmd(tree, "report", str(tmp / f"{tree}-warm"), "--out",
                                                            str(tmp / f"{tree}-report{i}"))))
    doc = {"command": f"python -m benchmarks.main_job --baseline {baseline} --repeats {repeats}",
           "date": time.strftime("%Y-%m-%d %H:%M"), "machine": f"{platform.machine()}, {os.cpu_count()} cores",
           "baseline": rev, "working tree": _commit(), "rounds": out}
    for tree in trees:
        for what in ("main_job", "report_alone"):
            rows = out[tree][what]
            doc[f"{tree}: {what} min wall [s]"] = min(r["wall_s"] for r in rows)
            doc[f"{tree}: {what} min CPU [s]"] = min(r["cpu_s"] for r in rows)
    loads = [r[k] for t in trees for w in ("main_job", "report_alone") for r in out[t][w]
             for k in ("load_before", "load_after")]
    doc["load_average"] = [min(loads), max(loads)]
    return doc


def line(doc: dict) -> str:
    loaded = doc["others_share_max"] > 0.1  # other processes took more than a tenth of a core meanwhile
    return (f"{MARK} Main job warm (`python -m benchmarks.main_job`, {doc['date']}, {doc['machine']}, commit "
            f"{doc['commit']}): evolve and report {doc['main_job_median_s']:.1f} s "
            f"({doc['main_job_cpu_median_s']:.1f} s of CPU), the report alone {doc['report_alone_median_s']:.1f} s "
            f"({doc['report_alone_cpu_median_s']:.1f} s of CPU; medians of {doc['repeats']}); other processes used "
            f"up to {doc['others_share_max']:.2f} of a core meanwhile" + (
                " — the cores were shared, so these are not the job's own times" if loaded else "") + ". "
            f"Its stages one after the other (results/performance/main_job.json, `stages_s`): the report's sum to "
            f"{doc['report_one_core_s']:.1f} s of one core, so even spread over all {os.cpu_count()} without loss "
            f"the job (imports, evolution, report) cannot take less than {doc['floor_s']:.1f} s.")


def write(doc: dict) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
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
    ap.add_argument("--baseline", metavar="REV", help="time a baseline commit and the working tree in turn")
    ap.add_argument("--stages", type=Path, metavar="DIR", help=argparse.SUPPRESS)  # the stage timing's process
    args = ap.parse_args(argv)
    if args.stages is not None:
        print(json.dumps(stages(args.stages)))
        return
    if args.baseline is not None:
        doc = against(args.baseline, args.repeats)
        print(json.dumps({k: v for k, v in doc.items() if k != "rounds"}, indent=2))
        (RESULTS / "main_job_against.json").parent.mkdir(parents=True, exist_ok=True)
        (RESULTS / "main_job_against.json").write_text(json.dumps(doc, indent=2) + "\n")
        return
    doc = measure(args.repeats)
    print(json.dumps(doc, indent=2))
    print(line(doc))
    if not args.no_write:
        write(doc)


if __name__ == "__main__":
    main()
