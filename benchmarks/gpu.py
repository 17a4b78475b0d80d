"""The CUDA kernel on a real GPU: throughput for 10^4, 10^5, 10^6 brachiators, and the CPU in the same call.

    .venv/bin/python -m benchmarks.gpu            # with an NVIDIA GPU (writes results/performance/gpu.json)
    .venv/bin/python -m benchmarks.gpu --ptx      # anywhere with libNVVM: compile the kernel for sm_90 offline

The populations are random first generations (the paper's smooth random
walks) and the measures must equal the CPU path's to 1e-9 relative. The goal
is 1e9 RK4 steps/s on one H100.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
import types
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "performance"  # the numbers; the tables go in docs/performance.md


def ptx_check() -> dict:
    """Compile the population kernel to PTX for sm_90 (H100) without a GPU: it is valid CUDA device code."""
    import numba.cuda.dispatcher as dispatcher
    from numba import cuda, float64

    from brachiate import gpu

    # numba-cuda asks the current device for its compute capability when it compiles a called @jit
    # function; with no device, tell it the target's.
    dispatcher.get_current_device = lambda: types.SimpleNamespace(compute_capability=(9, 0))
    sig = (float64[:, ::1], float64[::1], float64[::1], float64[:, ::1], float64[:, ::1], float64[:, ::1], float64[::1])
    t = time.perf_counter()
    ptx, _ = cuda.compile_ptx(gpu.population_kernel.py_func, sig, cc=(9, 0))
    return {"target": "sm_90", "compile_s": time.perf_counter() - t, "ptx_chars": len(ptx),
            "ok": ".target sm_90" in ptx}


def throughput() -> dict:
    from numba import cuda

    import brachiate
    from brachiate import dynamics as dyn
    from brachiate import gpu
    from brachiate.genome import GenomeBounds, random_population

    dev = cuda.get_current_device()
    out = {"device": dev.name.decode() if isinstance(dev.name, bytes) else str(dev.name), "rows": []}
    body = brachiate.get_body("paper")
    k = dyn.model_constants(body)
    s = brachiate.Settings().vector(0)
    gpu.run_population(np.zeros((1, 25)) + 0.5, k, s)  # compile
    for n in (10_000, 100_000, 1_000_000):
        pop = random_population(np.random.default_rng(n), n, GenomeBounds())
        t = time.perf_counter()
        r = gpu.run_population(pop, k, s)
        wall = time.perf_counter() - t
        steps = float(r[:, dyn.R_STEPS].sum())
        row = {"population": n, "gpu_s": wall, "gpu_steps_per_s": steps / wall}
        if n <= 100_000:  # the CPU path in the same call, and the agreement
            t = time.perf_counter()
            m = brachiate.evaluate(pop)
            row["cpu_s"] = time.perf_counter() - t
            row["ratio"] = row["cpu_s"] / wall
            d = r[:, dyn.R_DISTANCE]
            row["max_rel_distance_diff"] = float(np.max(np.abs(d - m["distance"]) / np.maximum(np.abs(m["distance"]),
                                                                                            1e-300)))
        out["rows"].append(row)
        print(row, flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--ptx", action="store_true", help="only compile the kernel for sm_90 (no GPU needed)")
    args = parser.parse_args()
    res = {"date": time.strftime("%Y-%m-%d"), "python": platform.python_version()}
    if args.ptx:
        res["ptx"] = ptx_check()
    else:
        res["throughput"] = throughput()
    print(json.dumps(res, indent=1))
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / ("gpu_ptx.json" if args.ptx else "gpu.json")).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
