"""Speed, measured side by side in one process (writes docs/performance.md).

    .venv/bin/python -m benchmarks            # or: make bench

- our RK4 steps per second on one thread (one brachiator, and a batch);
- MuJoCo stepping the same model with its RK4 integrator at the same step,
  one thread (`mj_step` in a loop and `mujoco.rollout`);
- one 60-swing brachiator against the scipy `solve_ivp` (RK45, rtol 1e-9)
  implementation in `benchmarks/scipy_baseline.py`, with the accuracy of each;
- the time of a second `brachiate simulate` process (the JIT cache at work).

Not a test: nothing here asserts a time. Ratios are what carries over
between machines; the absolute numbers are this machine's.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

import brachiate
from brachiate.simulate import DEFAULT_DT

from . import scipy_baseline

ROOT = Path(__file__).resolve().parents[1]
GENOME = json.loads((ROOT / "examples" / "reference.json").read_text())["genome"]


def best_of(fn, repeat=5):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def ours() -> dict:
    brachiate.simulate(GENOME)  # compile / load the cache
    t_one, r = best_of(lambda: brachiate.simulate(GENOME), 7)
    pop = np.tile(np.asarray(GENOME), (64, 1))
    numba.set_num_threads(1)
    brachiate.evaluate(pop[:1])
    t_batch, m = best_of(lambda: brachiate.evaluate(pop), 3)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return {
        "one_brachiator_s": t_one,
        "steps": r.steps,
        "steps_per_s_one": r.steps / t_one,
        "steps_per_s_batch_1thread": float(m["steps"].sum()) / t_batch,
        "distance": r.distance,
        "energy": r.energy,
    }


def parallel_efficiency() -> dict:
    """All threads against one, on 200 rows whose 8 expensive 60-swing rows sit together at the front."""
    g = np.asarray(GENOME)
    instant = g.copy()
    instant[1] = 2.0  # starts inverted: stops at t = 0
    pop = np.array([g] * 8 + [instant] * 192)
    brachiate.evaluate(pop[:2])
    threads = numba.config.NUMBA_NUM_THREADS
    t_all, _ = best_of(lambda: brachiate.evaluate(pop), 3)
    numba.set_num_threads(1)
    t_one, _ = best_of(lambda: brachiate.evaluate(pop), 3)
    numba.set_num_threads(threads)
    return {"threads": threads, "efficiency": t_one / t_all / threads}


def mujoco_speed(n_steps=100_000) -> dict:
    import mujoco
    from mujoco import rollout

    from brachiate.validation import mujoco_model

    model, data = mujoco_model.build("paper", DEFAULT_DT)
    data.qpos[:] = (-0.8, 0.9, 0.7)
    data.qvel[:] = (0.0, 1.0, -1.0)
    mujoco.mj_forward(model, data)

    def loop():
        for _ in range(n_steps):
            mujoco.mj_step(model, data)

    t_loop, _ = best_of(loop, 3)
    size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state = np.zeros((1, size))
    mujoco.mj_getState(model, data, state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    t_roll, _ = best_of(lambda: rollout.rollout(model, data, state, nstep=n_steps), 3)
    return {"version": mujoco.__version__, "steps_per_s_mj_step": n_steps / t_loop,
            "steps_per_s_rollout_1thread": n_steps / t_roll}


def scipy_speed() -> dict:
    t, r = best_of(lambda: scipy_baseline.simulate(GENOME), 1)
    return {"one_brachiator_s": t, **{k: float(v) if not isinstance(v, str) else v for k, v in r.items()}}


def second_process_s() -> float:
    cli = Path(sys.executable).with_name("brachiate")
    cmd = [str(cli), "simulate", str(ROOT / "examples" / "reference.json"), "--json"]
    subprocess.run(cmd, capture_output=True, check=True)
    t = time.perf_counter()
    subprocess.run(cmd, capture_output=True, check=True)
    return time.perf_counter() - t


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    print("our simulator ...", flush=True)
    o = ours()
    par = parallel_efficiency()
    print("MuJoCo ...", flush=True)
    mj = mujoco_speed()
    print("scipy solve_ivp (takes a few seconds) ...", flush=True)
    sp = scipy_speed()
    reference = brachiate.simulate(GENOME, dt=DEFAULT_DT / 16)
    cold = second_process_s()
    res = {
        "date": time.strftime("%Y-%m-%d"),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numba": numba.__version__,
        "numpy": np.__version__,
        "dt": DEFAULT_DT,
        "ours": o,
        "mujoco": mj,
        "scipy": sp,
        "second_process_s": cold,
        "parallel": par,
        "ratio_vs_mujoco_mj_step": o["steps_per_s_batch_1thread"] / mj["steps_per_s_mj_step"],
        "ratio_vs_mujoco_rollout": o["steps_per_s_batch_1thread"] / mj["steps_per_s_rollout_1thread"],
        "ratio_vs_scipy": sp["one_brachiator_s"] / o["one_brachiator_s"],
        "distance_rel_error": {
            "ours": abs(o["distance"] - reference.distance) / reference.distance,
            "scipy": abs(sp["distance"] - reference.distance) / reference.distance,
        },
    }
    docs = ROOT / "docs"
    docs.mkdir(exist_ok=True)
    (docs / "performance.json").write_text(json.dumps(res, indent=1))
    md = markdown(res)
    (docs / "performance.md").write_text(md)
    print(md)


def markdown(r: dict) -> str:
    o, mj, sp = r["ours"], r["mujoco"], r["scipy"]
    return "\n".join(
        [
            "# Performance",
            "",
            f"Made by `.venv/bin/python -m benchmarks` on {r['date']}: {r['cpu']}, {r['cores']} cores,",
            f"Python {r['python']}, numba {r['numba']}, numpy {r['numpy']}, MuJoCo {mj['version']}.",
            f"Step dt = {r['dt']} s (the default), one thread unless said.",
            "",
            "| what | value |",
            "| --- | --- |",
            f"| ours: RK4 steps/s, one brachiator (events, grabs, energy included) | {o['steps_per_s_one']:.3g} |",
            f"| ours: RK4 steps/s, batch of 64 on 1 thread | {o['steps_per_s_batch_1thread']:.3g} |",
            f"| MuJoCo RK4 steps/s, `mj_step` loop (no events) | {mj['steps_per_s_mj_step']:.3g} |",
            f"| MuJoCo RK4 steps/s, `rollout`, 1 thread (no events) | {mj['steps_per_s_rollout_1thread']:.3g} |",
            f"| **ratio to MuJoCo per step** (`mj_step` / `rollout`) | **{r['ratio_vs_mujoco_mj_step']:.0f}x / "
            f"{r['ratio_vs_mujoco_rollout']:.0f}x** |",
            f"| one 60-swing brachiator: ours | {o['one_brachiator_s'] * 1e3:.1f} ms ({o['steps']} steps) |",
            f"| one 60-swing brachiator: scipy `solve_ivp` RK45, rtol 1e-9 | {sp['one_brachiator_s']:.2f} s |",
            f"| **ratio to scipy** | **{r['ratio_vs_scipy']:.0f}x** |",
            f"| distance error vs dt/16: ours / scipy | {r['distance_rel_error']['ours']:.1e} / "
            f"{r['distance_rel_error']['scipy']:.1e} |",
            f"| a second `brachiate simulate` process (JIT cached) | {r['second_process_s']:.2f} s |",
            f"| parallel efficiency, {r['parallel']['threads']} threads, 8 expensive rows together among 200 "
            f"| {r['parallel']['efficiency']:.0%} |",
            "",
            "MuJoCo is timed stepping alone, without the grab search and the role swap our",
            "numbers include, so the ratio is conservative.",
            "",
        ]
    )


if __name__ == "__main__":
    main()
