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


EDITED_RUN = r"""
import json, sys
import numpy as np
import brachiate
assert brachiate.__file__.startswith(sys.argv[2]), brachiate.__file__
g = json.loads(sys.argv[1])
print(json.dumps([float(brachiate.evaluate(np.array([g]))["distance"][0]), brachiate.simulate(g).distance]))
"""


def test_an_edit_of_the_physics_reaches_the_cached_lanes(tmp_path):
    """lanes.py inlines dynamics.py; numba alone would keep serving the lanes' kernels cached before the edit."""
    import shutil

    src = tmp_path / "src"
    shutil.copytree(ROOT / "src" / "brachiate", src / "brachiate", ignore=shutil.ignore_patterns("__pycache__"))
    reference = json.loads((ROOT / "examples" / "reference.json").read_text())["genome"]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(src))

    def distances() -> list[float]:
        r = subprocess.run([sys.executable, "-c", EDITED_RUN, json.dumps(reference), str(src)], capture_output=True,
                           text=True, env=env, timeout=600, check=False)
        assert r.returncode == 0, r.stderr[-3000:]
        return json.loads(r.stdout.strip().splitlines()[-1])

    before = distances()
    dynamics = src / "brachiate" / "dynamics.py"
    text = dynamics.read_text()
    assert text.count("- k_g3 * sf") == 1
    dynamics.write_text(text.replace("- k_g3 * sf", "- 1.5 * k_g3 * sf"))  # the free arm's gravity, heavier
    after = distances()
    assert before[0] == before[1] and after[0] == after[1]
    assert after[0] != before[0]
