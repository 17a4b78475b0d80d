"""How fast `brachiate explore` answers, and what the linked scatter costs the report (docs/explore.md, Measured).

    .venv/bin/python -m benchmarks.explore RUN_DIR [--repeat 3]

For each repeat: the installed command started on RUN_DIR, the time until it prints its address and until
its page is served; then the longest brachiator (`/api/individuals/ROW`: simulated on demand), five more
(warm), and its nearest fixed point. Then, in this process, `linked.run_fragment` (the report's hook) of the
run, warm: its CPU time and size. Prints one line each, with the load average (a loaded machine gives upper
bounds). Not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import urllib.request
from pathlib import Path


def _cli() -> str:
    here = Path(sys.executable).with_name("brachiate")
    return str(here) if here.is_file() else "brachiate"


def _get(url: str) -> tuple[bytes, float]:
    t = time.perf_counter()
    with urllib.request.urlopen(url, timeout=120) as r:
        body = r.read()
    return body, time.perf_counter() - t


def serve_once(run_dir: Path) -> str:
    t0 = time.perf_counter()
    proc = subprocess.Popen([_cli(), "explore", str(run_dir)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True)
    try:
        url = proc.stdout.readline().split()[1]
        listening = time.perf_counter() - t0
        page, _ = _get(url)
        served = time.perf_counter() - t0
        d = json.loads(_get(url + "api/points")[0])["points"]["distance"]
        row = max(range(len(d)), key=lambda i: d[i] if isinstance(d[i], float) else -1.0)
        body, first = _get(url + f"api/individuals/{row}")
        later = sorted(_get(url + f"api/individuals/{r}")[1] for r in range(max(0, row - 5), row) or [row])
        _, fp = _get(url + f"api/individuals/{row}/fixed_point")
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    return (f"listening {listening:.2f} s, page {served:.2f} s ({len(page) // 1024} KiB), first brachiator "
            f"{1000 * first:.0f} ms ({len(body) // 1024} KiB), later ones median {1000 * later[len(later) // 2]:.0f} "
            f"ms, nearest fixed point {1000 * fp:.0f} ms")


def fragment_cost(run_dir: Path) -> str:
    from brachiate.analysis import linked
    from brachiate.analysis.data import load

    run = load(run_dir)
    _ = run.best_result  # the kernels warm, as in the report
    t = time.process_time()
    html = linked.run_fragment(run)
    return f"run_fragment: {time.process_time() - t:.2f} s CPU, {len(html) // 1024} KiB"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for _ in range(args.repeat):
        print(serve_once(args.run_dir), flush=True)
    print(fragment_cost(args.run_dir))


if __name__ == "__main__":
    main()
