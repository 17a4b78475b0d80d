"""The run loop's first compile on two cores (brachiate.jitcache): same results, and the helper's cache is used."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

import brachiate

from .conftest import ROOT

COLD_RUN = r"""
import json, sys
import numpy as np
import brachiate
from brachiate import lanes
pop = np.array(json.loads(sys.argv[1]))
m = brachiate.evaluate(pop)
print(json.dumps({
    "slow_step_from_cache": sum(lanes.slow_step.stats.cache_hits.values()),
    "slow_step_compiled": sum(lanes.slow_step.stats.cache_misses.values()),
    "distance": m["distance"].tolist(),
    "energy_total": m["energy_total"].tolist(),
}))
"""


def test_a_cold_start_compiles_the_slow_path_in_a_helper_and_gives_the_same_results(tmp_path):
    reference = json.loads((ROOT / "examples" / "reference.json").read_text())["genome"]
    rng = np.random.default_rng(4)
    pop = np.array([reference] * 3 + [list(rng.uniform(-1, 1, 25)) for _ in range(5)])
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "empty-cache"))
    r = subprocess.run([sys.executable, "-c", COLD_RUN, json.dumps(pop.tolist())], capture_output=True, text=True,
                       env=env, timeout=600, check=False)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    if (os.cpu_count() or 1) > 1:
        assert out["slow_step_from_cache"] == 1 and out["slow_step_compiled"] == 0, out
    here = brachiate.evaluate(pop)
    assert out["distance"] == here["distance"].tolist()
    assert out["energy_total"] == here["energy_total"].tolist()
