"""The same simulator on an NVIDIA GPU: one CUDA thread per brachiator (numba-cuda).

The kernel calls `brachiate.lanes.run_lane`: the CPU's lane step and slow
step (the same functions the CPU runs, `brachiate.lanes`), one thread per
lane, the lanes' fields side by side in one work array so that a warp's
reads coalesce. numba-cuda compiles it (and everything it calls) as device
code. No Python object, allocation or I/O is in it: each thread reads its
genome row, works in its lane and writes its result row.

Results equal the CPU path to ~1e-9 relative, not bit for bit: the GPU's
libm and fused multiply-adds round differently (tests/test_gpu.py runs the
kernel in numba's CUDA simulator; docs/performance.md says what was checked
on a real card).
"""

from __future__ import annotations

import math

import numpy as np
from numba import cuda

from . import dynamics as dyn
from . import lanes

THREADS_PER_BLOCK = 128

from numba.cuda import config as _cuda_config  # noqa: E402

if _cuda_config.ENABLE_CUDASIM:
    # numba's CUDA simulator runs the kernel as Python and hands it wrapped arrays,
    # which the compiled CPU function cannot take: unwrap them (tests/test_gpu.py).
    def _run_lane(genome, k, s, result, no_grabs, no_traj, work, lane, stride):
        arrays = (np.asarray(a) for a in (genome, k, s, result, no_grabs, no_traj, work))
        lanes.run_lane(*arrays, lane, stride)
else:
    _run_lane = lanes.run_lane


@cuda.jit  # compiled on first launch, for the card it finds
def population_kernel(genomes, k, s, results, no_grabs, no_traj, work):
    i = cuda.grid(1)
    n = genomes.shape[0]
    if i < n:
        _run_lane(genomes[i], k, s, results[i], no_grabs, no_traj, work, i, n)


def available() -> bool:
    """Whether a CUDA GPU (or numba's CUDA simulator) is there to run on."""
    try:
        return bool(cuda.is_available())
    except Exception:  # noqa: BLE001 - no driver, no toolkit: not available
        return False


def run_population(genomes: np.ndarray, k: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The (N, R_SIZE) result rows of `lanes.run_population`, computed on the GPU."""
    n = genomes.shape[0]
    d_genomes = cuda.to_device(np.ascontiguousarray(genomes))
    d_k = cuda.to_device(k)
    d_s = cuda.to_device(s)
    d_results = cuda.device_array((n, dyn.R_SIZE), dtype=np.float64)
    no_grabs = cuda.device_array((0, dyn.G_SIZE), dtype=np.float64)
    no_traj = cuda.device_array((0, dyn.T_SIZE), dtype=np.float64)
    work = cuda.device_array(lanes.Z_SIZE * n, dtype=np.float64)  # field f of lane i at f·n + i
    blocks = max(1, math.ceil(n / THREADS_PER_BLOCK))
    population_kernel[blocks, THREADS_PER_BLOCK](d_genomes, d_k, d_s, d_results, no_grabs, no_traj, work)
    return d_results.copy_to_host()
