"""Speed, measured side by side in one process (writes docs/performance.md and .json).

    .venv/bin/python -m benchmarks            # or: make bench   (how long it takes: docs/speed.md)

- our RK4 steps per second on one thread (one brachiator; a batch in SIMD
  lanes; a random first generation);
- MuJoCo stepping the same model with its RK4 integrator at the same step,
  one thread (`mj_step` in a loop and `mujoco.rollout`);
- one 60-swing brachiator against the scipy `solve_ivp` (RK45, rtol 1e-9)
  implementation in `benchmarks/scipy_baseline.py`, with the accuracy of each;
- the time of a second `brachiate simulate` process (the JIT cache at work);
- MuJoCo `rollout` with all threads, and MuJoCo driving a whole 60-swing run
  with the grab handled in Python (what one would build), with its accuracy;
- the floating-point work of one RK4 step (counted in the optimised LLVM IR)
  against the machine's peak;
- the paper's experiment end to end (`brachiate evolve --preset paper`), warm
  and cold JIT cache, and a cProfile of where its time goes;
- scaling: wall time against population (10^2 … 10^5) and swings per run,
  and the memory per individual; parallel efficiency on evolved brachiators.

Not a test: nothing here asserts a time. Ratios are what carries over
between machines; the absolute numbers are this machine's.
"""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

import brachiate
from brachiate.docsection import kept_sections
from brachiate.simulation import DEFAULT_DT

from . import scipy_baseline

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "performance"  # the numbers; the tables go in docs/performance.md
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
    from brachiate.genome import GenomeBounds, random_population

    first = random_population(np.random.default_rng(5), 10_000, GenomeBounds())
    t_first, mf = best_of(lambda: brachiate.evaluate(first), 3)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return {
        "one_brachiator_s": t_one,
        "steps": r.steps,
        "steps_per_s_one": r.steps / t_one,
        "steps_per_s_batch_1thread": float(m["steps"].sum()) / t_batch,
        "steps_per_s_first_generation_1thread": float(mf["steps"].sum()) / t_first,
        "distance": r.distance,
        "energy": r.energy,
    }


def parallel_efficiency() -> dict:
    """All threads against one, on 400 rows whose 64 expensive 60-swing rows sit together at the front.

    64, not fewer: one thread advances up to 64 brachiators together in SIMD
    lanes, so a handful of expensive rows costs one thread hardly more than
    half of them costs each of two.
    """
    g = np.asarray(GENOME)
    instant = g.copy()
    instant[1] = 2.0  # starts inverted: stops at t = 0
    pop = np.array([g] * 64 + [instant] * 336)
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


def mujoco_rollout_threads(n_states: int = 64, n_steps: int = 4000) -> dict:
    """MuJoCo rollout of many initial states with one MjData per thread (all threads)."""
    import mujoco
    from mujoco import rollout

    from brachiate.validation import mujoco_model

    threads = os.cpu_count() or 1
    model, data = mujoco_model.build("paper", DEFAULT_DT)
    size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    rng = np.random.default_rng(0)
    state = np.zeros((n_states, size))
    for i in range(n_states):
        data.qpos[:] = (-0.8 + 0.1 * rng.random(), 0.9, 0.7)
        data.qvel[:] = (0.0, 1.0, -1.0)
        mujoco.mj_forward(model, data)
        mujoco.mj_getState(model, data, state[i], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    datas = [mujoco.MjData(model) for _ in range(threads)]
    t, _ = best_of(lambda: rollout.rollout(model, datas, state, nstep=n_steps), 3)
    return {"threads": threads, "steps_per_s_rollout_all_threads": n_states * n_steps / t}


def mujoco_full_run() -> dict:
    """MuJoCo stepping a whole 60-swing run, the grab found and applied in Python (the validation driver)."""
    from brachiate.validation import mujoco_model

    t, r = best_of(lambda: mujoco_model.run(GENOME, dt=DEFAULT_DT, swings=60), 1)
    return {"one_brachiator_s": t, "distance": float(r.grabs[-1][1]), "swings": len(r.grabs), "steps": r.steps}


def flops_per_step() -> dict:
    """Floating-point instructions of one RK4 step, counted in optimised LLVM IR.

    The step's four stages are `dyn.rk4_stages` with the lanes' series
    rotations, compiled here as scalar code (the arithmetic `lanes.candidate_step`
    runs in SIMD lanes); to it come the three rotations that carry the end
    angles' sines and cosines, counted in `rotated_series`. The code is
    straight-line, so this is an estimate of the work, not of the time.
    """
    import re

    from brachiate import dynamics as dyn

    def count(ir: str) -> dict:
        return {op: len(re.findall(rf"= {op} (?:double|<)", ir)) for op in ("fadd", "fsub", "fmul", "fdiv")}

    @numba.njit(error_model="numpy")  # compiled here, so its IR can be read (not from the cache)
    def lane_stages(c, h, y, trig, torques):
        return dyn.rk4_stages(c, h, y, trig, torques, dyn.rotated)

    c = dyn.body_terms(dyn.model_constants(brachiate.get_body("paper")))
    y = (-0.5, 0.1, 0.4, 0.0, 0.5, 0.0, 0.0)
    trig = (math.sin(-0.5), math.cos(-0.5), math.sin(0.1), math.cos(0.1), math.sin(0.4), math.cos(0.4))
    lane_stages(c, DEFAULT_DT, y, trig, (1.0, 2.0, 1.5, 2.5, 2.0, 3.0))
    stages = count(next(iter(lane_stages.inspect_llvm().values())))
    rot = numba.njit(dyn.rotated_series.py_func)
    rot(0.1, 0.9, 0.01)
    rotation = count(next(iter(rot.inspect_llvm().values())))
    ops = {op: stages[op] + 3 * rotation[op] for op in stages}
    return {"ops": ops, "stages": stages, "rotation": rotation, "flops": sum(ops.values())}


def peak_flops() -> dict:
    """Double-precision peak: cores × clock × 16 flops/cycle (two 4-wide FMA units, AVX2)."""
    mhz = 0.0
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz"):
                mhz = max(mhz, float(line.split(":", 1)[1]))
    except OSError:
        pass
    cores = os.cpu_count() or 1
    per_core = mhz * 1e6 * 16
    return {"mhz": mhz, "cores": cores, "peak_per_core": per_core, "peak": per_core * cores}


def end_to_end() -> dict:
    """`brachiate evolve --preset paper` (100 x 53, seed 0, no report): cold JIT cache, then warm."""
    import tempfile

    cli = Path(sys.executable).with_name("brachiate")
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "nbcache"))
        for label in ("cold", "warm"):
            cmd = [str(cli), "evolve", "--preset", "paper", "--out", str(Path(tmp) / label), "--quiet",
                   "--no-report"]
            t = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, env=env)
            out[f"{label}_s"] = time.perf_counter() - t
    return out


def profile_evolve() -> dict:
    """cProfile of the paper's experiment in this process: the share of time inside the physics."""
    import cProfile
    import pstats

    from brachiate.evolution import preset

    prof = cProfile.Profile()
    prof.enable()
    t = time.perf_counter()
    brachiate.evolve(preset("paper"))
    wall = time.perf_counter() - t
    prof.disable()
    stats = pstats.Stats(prof)
    physics = sum(v[3] for k, v in stats.stats.items() if k[2] == "run_population")
    evaluate = sum(v[3] for k, v in stats.stats.items() if k[2] == "evaluate" and "simulation.py" in k[0])
    return {"wall_s": wall, "physics_s": physics, "evaluate_s": evaluate, "physics_share": physics / wall}


def scaling() -> dict:
    """Wall time against population size (random first generations) and against swings per run."""
    import tracemalloc

    from brachiate.genome import GenomeBounds, random_population

    rows = []
    for n in (100, 1000, 10_000, 100_000):
        pop = random_population(np.random.default_rng(n), n, GenomeBounds())
        brachiate.evaluate(pop[:2])
        tracemalloc.start()
        t = time.perf_counter()
        m = brachiate.evaluate(pop)
        wall = time.perf_counter() - t
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rows.append({"population": n, "wall_s": wall, "steps": int(m["steps"].sum()),
                     "us_per_individual": wall / n * 1e6, "ns_per_step": wall / m["steps"].sum() * 1e9,
                     "bytes_per_individual": peak / n})
    swings = []
    pop = np.tile(np.asarray(GENOME), (64, 1))
    for k in (5, 10, 20, 40, 60):
        st = brachiate.Settings(max_swings=k)
        brachiate.evaluate(pop[:1], settings=st)
        t, m = best_of(lambda st=st: brachiate.evaluate(pop, settings=st), 3)
        swings.append({"swings": k, "wall_s": t, "ms_per_swing": t / k * 1e3})
    return {"population": rows, "swings": swings}


def evolved_parallel_efficiency() -> dict:
    """All threads against one on a generation of evolved brachiators: 100 starts near the reference gait."""
    from brachiate.return_map import nearest_fixed_point

    fp, _, _ = nearest_fixed_point(GENOME)
    rng = np.random.default_rng(3)
    pop = np.tile(np.asarray(GENOME), (100, 1))
    pop[:, :3] = fp.state + rng.uniform(-0.02, 0.02, size=(100, 3))
    m = brachiate.evaluate(pop)
    threads = numba.config.NUMBA_NUM_THREADS
    t_all = t_one = math.inf
    for _ in range(10):  # interleaved, so a VM's slow spell weighs on both sides alike; the least of each
        t_all = min(t_all, best_of(lambda: brachiate.evaluate(pop), 1)[0])
        numba.set_num_threads(1)
        t_one = min(t_one, best_of(lambda: brachiate.evaluate(pop), 1)[0])
        numba.set_num_threads(threads)
    return {"threads": threads, "complete": int((m["stop_reason"] == "complete").sum()),
            "efficiency": t_one / t_all / threads}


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
    import argparse

    argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    print("our simulator ...", flush=True)
    o = ours()
    par = parallel_efficiency()
    print("MuJoCo ...", flush=True)
    mj = mujoco_speed()
    print("scipy solve_ivp (takes a few seconds) ...", flush=True)
    sp = scipy_speed()
    mjt = mujoco_rollout_threads()
    print("MuJoCo driving a 60-swing run ...", flush=True)
    mjr = mujoco_full_run()
    reference = brachiate.simulate(GENOME, dt=DEFAULT_DT / 16)
    cold = second_process_s()
    print("floating-point work, scaling, end to end ...", flush=True)
    fl = flops_per_step()
    peak = peak_flops()
    sc = scaling()
    epar = evolved_parallel_efficiency()
    e2e = end_to_end()
    prof = profile_evolve()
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
        "ratio_first_generation_vs_mujoco_rollout": (
            o["steps_per_s_first_generation_1thread"] / mj["steps_per_s_rollout_1thread"]
        ),
        "lanes_speedup": o["steps_per_s_batch_1thread"] / o["steps_per_s_one"],
        "ratio_vs_scipy": sp["one_brachiator_s"] / o["one_brachiator_s"],
        "distance_rel_error": {
            "ours": abs(o["distance"] - reference.distance) / reference.distance,
            "scipy": abs(sp["distance"] - reference.distance) / reference.distance,
            "mujoco": abs(mjr["distance"] - reference.distance) / reference.distance,
        },
        "mujoco_threads": mjt,
        "mujoco_full_run": mjr,
        "ratio_vs_mujoco_full_run": mjr["one_brachiator_s"] / o["one_brachiator_s"],
        "flops": fl,
        "peak": peak,
        "achieved_flops_per_core": o["steps_per_s_batch_1thread"] * fl["flops"],
        "scaling": sc,
        "evolved_parallel": epar,
        "end_to_end": e2e,
        "profile": prof,
    }
    res["all_threads_ratio_vs_rollout"] = (
        sc["population"][-1]["steps"] / sc["population"][-1]["wall_s"] / mjt["steps_per_s_rollout_all_threads"]
    )
    docs = ROOT / "docs"
    docs.mkdir(exist_ok=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "performance.json").write_text(json.dumps(res, indent=1))
    md = markdown(res)
    page = docs / "performance.md"
    (page).write_text(kept_sections(page.read_text() if page.is_file() else "", md))
    print(md)


def _speeds(r: dict) -> list[str]:
    """The page's head and its table of speeds against MuJoCo and scipy."""
    o, mj, sp = r["ours"], r["mujoco"], r["scipy"]
    return [
        "# Performance",
        "",
        f"Made by `.venv/bin/python -m benchmarks` on {r['date']}: {r['cpu']}, {r['cores']} cores,",
        f"Python {r['python']}, numba {r['numba']}, numpy {r['numpy']}, MuJoCo {mj['version']}.",
        f"Step dt = {r['dt']} s (the default), one thread unless said.",
        "",
        "| what | value |",
        "| --- | --- |",
        f"| ours: RK4 steps/s, one brachiator (events, grabs, energy included) | {o['steps_per_s_one']:.3g} |",
        f"| ours: RK4 steps/s, batch of 64 (60-swing) on 1 thread, in SIMD lanes | "
        f"{o['steps_per_s_batch_1thread']:.3g} ({r['lanes_speedup']:.1f}x one at a time) |",
        f"| ours: RK4 steps/s, a random first generation of 10^4 on 1 thread | "
        f"{o['steps_per_s_first_generation_1thread']:.3g} ({r['ratio_first_generation_vs_mujoco_rollout']:.0f}x "
        f"`rollout`) |",
        f"| MuJoCo RK4 steps/s, `mj_step` loop (no events) | {mj['steps_per_s_mj_step']:.3g} |",
        f"| MuJoCo RK4 steps/s, `rollout`, 1 thread (no events) | {mj['steps_per_s_rollout_1thread']:.3g} |",
        "| **ratio to MuJoCo per step, batched** (`mj_step` / `rollout`) | "
        f"**{r['ratio_vs_mujoco_mj_step']:.0f}x / "
        f"{r['ratio_vs_mujoco_rollout']:.0f}x** |",
        f"| one 60-swing brachiator: ours | {o['one_brachiator_s'] * 1e3:.1f} ms ({o['steps']} steps) |",
        f"| one 60-swing brachiator: scipy `solve_ivp` RK45, rtol 1e-9 | {sp['one_brachiator_s']:.2f} s |",
        f"| **ratio to scipy** | **{r['ratio_vs_scipy']:.0f}x** |",
        f"| distance error vs dt/16: ours / scipy | {r['distance_rel_error']['ours']:.1e} / "
        f"{r['distance_rel_error']['scipy']:.1e} |",
        f"| a second `brachiate simulate` process (JIT cached) | {r['second_process_s']:.2f} s |",
        f"| parallel efficiency, {r['parallel']['threads']} threads, 64 expensive rows together among 400 "
        f"| {r['parallel']['efficiency']:.0%} |",
        "",
        f"| MuJoCo `rollout`, all {r['mujoco_threads']['threads']} threads, steps/s | "
        f"{r['mujoco_threads']['steps_per_s_rollout_all_threads']:.3g} |",
        f"| ours, all threads, 10^5 random brachiators, steps/s (ratio to rollout, all threads) | "
        f"{r['scaling']['population'][-1]['steps'] / r['scaling']['population'][-1]['wall_s']:.3g} "
        f"({r['all_threads_ratio_vs_rollout']:.0f}x) |",
        f"| one 60-swing brachiator: MuJoCo `mj_step` with the grab in Python | "
        f"{r['mujoco_full_run']['one_brachiator_s']:.2f} s, **{r['ratio_vs_mujoco_full_run']:.0f}x** ours |",
        f"| distance error vs dt/16: MuJoCo with the grab in Python | {r['distance_rel_error']['mujoco']:.1e} |",
        "",
        "MuJoCo per-step rates are of stepping alone, without the grab search and the role swap our",
        "numbers include, so those ratios are conservative.",
        "",
    ]


def _flops(r: dict) -> list[str]:
    """Floating-point work per step against the machine's peak."""
    return [
        "## Floating-point work and the machine's peak",
        "",
        "One RK4 step (optimised LLVM IR: the stages, `rk4_stages` with the lanes' rotations, "
        f"{r['flops']['stages']}, plus three "
        f"rotations carrying the end angles' sines and cosines, {r['flops']['rotation']} each): about "
        f"**{r['flops']['flops']} flops**, no library sin/cos.",
        f"Peak: {r['peak']['mhz']:.0f} MHz × 16 flops/cycle (two 256-bit FMA pipes) = "
        f"{r['peak']['peak_per_core'] / 1e9:.1f} GFLOP/s per core. Achieved on one thread, batched: "
        f"{r['achieved_flops_per_core'] / 1e9:.2f} GFLOP/s, "
        f"**{r['achieved_flops_per_core'] / r['peak']['peak_per_core']:.1%} of peak**, with every root-finding",
        "evaluation counted as a step. The batch runs the steps in SIMD lanes (`brachiate.lanes`); what is",
        "left is the scalar event and kink location (about 1 evaluation in 6 on a 60-swing run), one",
        "division per stage, and no FMA (numba does not contract, which keeps results bit-identical).",
        "",
    ]


def _end_to_end(r: dict) -> list[str]:
    """The paper's experiment end to end, cold and warm, and its profile."""
    return [
        "## The paper's experiment end to end",
        "",
        "`brachiate evolve --preset paper` (100 × 53, seed 0, `--no-report`), a fresh process each:",
        "",
        "| JIT cache | wall |",
        "| --- | ---: |",
        f"| cold (empty `NUMBA_CACHE_DIR`: everything compiled) | {r['end_to_end']['cold_s']:.1f} s |",
        f"| warm | {r['end_to_end']['warm_s']:.1f} s |",
        "",
        "Cold, a helper process compiles the scalar slow path into numba's cache while the main one",
        "compiles the vector kernel (`brachiate.jitcache`), so both cores compile.",
        "",
        f"cProfile of the same run in one process: {r['profile']['wall_s']:.2f} s, of which "
        f"{r['profile']['physics_s']:.2f} s ({r['profile']['physics_share']:.0%}) inside the compiled",
        "physics (`run_population`); the rest is selection, operators, Parquet writes and Python.",
        "",
    ]


def _scaling(r: dict) -> list[str]:
    """Wall time by population and by swings, and the parallel efficiency on evolved brachiators."""
    return (
        [
            "## Scaling",
            "",
            "Random first-generation brachiators (most stop within a swing or two), all threads:",
            "",
            "| population | wall [s] | µs per individual | ns per RK4 step | bytes per individual (peak) |",
            "| ---: | ---: | ---: | ---: | ---: |",
        ]
        + [
            f"| {p['population']} | {p['wall_s']:.3f} | {p['us_per_individual']:.1f} | {p['ns_per_step']:.0f} "
            f"| {p['bytes_per_individual']:.0f} |"
            for p in r["scaling"]["population"]
        ]
        + [
            "",
            "The reference brachiator, 64 copies, all threads, by swings per run:",
            "",
            "| swings | wall [s] | ms per swing |",
            "| ---: | ---: | ---: |",
        ]
        + [f"| {w['swings']} | {w['wall_s']:.3f} | {w['ms_per_swing']:.2f} |" for w in r["scaling"]["swings"]]
        + [
            "",
            f"Parallel efficiency on evolved brachiators (100 starts near the reference gait, "
            f"{r['evolved_parallel']['complete']} complete 60 swings), {r['evolved_parallel']['threads']} threads: "
            f"**{r['evolved_parallel']['efficiency']:.0%}**.",
            "",
        ]
    )


def markdown(r: dict) -> str:
    """docs/performance.md from the measurements `r` (results/performance/performance.json)."""
    return "\n".join(_speeds(r) + _flops(r) + _end_to_end(r) + _scaling(r))


if __name__ == "__main__":
    main()
