"""The CUDA path's glue in numba's CUDA simulator (CI has no GPU), and its errors without a GPU.

Under the simulator the kernel runs as Python and calls the CPU-compiled
step functions, so this compares the CPU with the CPU: it checks what is
CUDA-specific around them (the launch over blocks, a partly filled block,
the arguments and the results copied back), not the device code. The
device code is checked where it can be: compiled offline to PTX for sm_90
(`python -m benchmarks.gpu --ptx`, needs libNVVM and NVRTC), and on a real
GPU against the CPU to 1e-9 relative (`python -m benchmarks.gpu`).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import brachiate

SIM_CHECK = r"""
import dataclasses, json, numpy as np, brachiate
from brachiate.genome import random_population, GenomeBounds
from brachiate import gpu
assert gpu.available()
p = random_population(np.random.default_rng(7), 9, GenomeBounds())   # 9 rows: a partly filled block
st = dataclasses.replace(brachiate.Settings(), max_swings=3)
g = brachiate.evaluate(p, settings=st, device="cuda")
c = brachiate.evaluate(p, settings=st)
out = {}
for k in c:
    if c[k].dtype.kind == "f":
        both = np.isfinite(c[k])
        assert np.array_equal(np.isfinite(g[k]), both), k
        den = np.maximum(np.abs(c[k][both]), 1e-300)
        out[k] = float(np.max(np.abs(g[k][both] - c[k][both]) / den)) if both.any() else 0.0
    else:
        out[k] = bool(np.array_equal(g[k], c[k]))
print(json.dumps(out))
"""


def test_the_cuda_launch_glue_in_the_simulator_returns_the_cpu_results():
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1")
    r = subprocess.run([sys.executable, "-c", SIM_CHECK], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    for k, v in out.items():
        if isinstance(v, bool):
            assert v, k
        else:
            assert v <= 1e-9, (k, v)


def test_cuda_without_a_gpu_is_a_clear_error(cli, tmp_path):
    from brachiate import gpu

    if gpu.available():  # a machine with a GPU: the error cannot happen there
        return
    with pytest.raises(brachiate.SettingsError, match="no CUDA GPU"):
        brachiate.evaluate([[0.5, 0.0, 0.0] + [0.0] * 22], device="cuda")
    r = subprocess.run([cli, "evolve", "--device", "cuda", "--out", str(tmp_path / "r"), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "no CUDA GPU" in r.stderr and r.stderr.count("\n") == 1
    assert not (tmp_path / "r").exists()


def test_unknown_device_is_refused():
    with pytest.raises(brachiate.SettingsError, match="device must be"):
        brachiate.evaluate([[0.5, 0.0, 0.0] + [0.0] * 22], device="tpu")
