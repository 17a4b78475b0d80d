"""The run loop's first compile on two cores (brachiate.jitcache): same results, and the helper's cache is used."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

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


def _copy_with_its_cache(src: Path, cache: Path) -> None:
    """The package's sources copied to `src`, with numba's cache of them (this process's, filled first) copied to
    where numba looks for the copy's under NUMBA_CACHE_DIR=`cache`: the copy's kernels are then found in the
    cache as if compiled there before, without compiling them again (the sources keep their stamps)."""
    import shutil

    from numba.core.caching import UserProvidedCacheLocator

    from brachiate import dynamics, lanes

    genome = [0.5] + [0.0] * 24
    brachiate.simulate(genome)
    brachiate.evaluate(np.array([genome]))
    shutil.copytree(ROOT / "src" / "brachiate", src / "brachiate", ignore=shutil.ignore_patterns("__pycache__"))
    here = Path(lanes.slow_step._cache._cache_path)  # numba's cache of this process's lanes.py and dynamics.py
    there = cache / UserProvidedCacheLocator.get_suitable_cache_subpath(str(src / "brachiate" / "lanes.py"))
    there.mkdir(parents=True)
    for f in here.iterdir():
        if f.name.startswith((f"{Path(lanes.__file__).stem}.", f"{Path(dynamics.__file__).stem}.")):
            shutil.copy2(f, there / f.name)


def test_an_edit_of_the_physics_reaches_the_cached_lanes(tmp_path):
    """lanes.py inlines dynamics.py; numba alone would keep serving the lanes' kernels cached before the edit."""
    src = tmp_path / "src"
    _copy_with_its_cache(src, tmp_path / "cache")  # the kernels of before the edit: in the cache, as numba left them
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


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def test_the_helper_dies_with_its_parent(tmp_path):
    """A SIGKILL of a process with a cold cache must not leave `python -m brachiate.jitcache` running."""
    import signal
    import time

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cold"))
    parent = subprocess.Popen([sys.executable, "-c", "import brachiate; brachiate.simulate([0.5] + [0.0] * 24)"],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        helpers = []
        while not helpers and time.monotonic() < deadline and parent.poll() is None:
            helpers = [c for c in _children(parent.pid)
                       if b"brachiate.jitcache" in Path(f"/proc/{c}/cmdline").read_bytes()]
            time.sleep(0.01)
        assert helpers, "no helper was started: nothing was tested"
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 5
        while Path(f"/proc/{helpers[0]}").exists() and time.monotonic() < deadline:
            try:  # reap it if it became our zombie (it is re-parented to init, normally)
                if "Z" in Path(f"/proc/{helpers[0]}/stat").read_text().split()[2]:
                    break
            except OSError:
                break
            time.sleep(0.05)
        proc = Path(f"/proc/{helpers[0]}")
        alive = proc.exists() and "Z" not in (proc / "stat").read_text().split()[2]
        assert not alive, "the helper outlived its parent"
    finally:
        if parent.poll() is None:
            parent.kill()


#: A module of two small cached kernels, prepared by jitcache as brachiate.lanes is: the helper's switch is tested on
#: it, so that the test compiles two tiny functions, not the physics, twice.
TINY_KERNELS = """
import numba
from numba import types
from brachiate import jitcache

@numba.njit(cache=True)
def here(x):
    return x + 1.0

@numba.njit(cache=True)
def there(x):
    return x * 2.0

SIGNATURES = {"here": (types.float64,), "there": (types.float64,)}
jitcache.key_on_sources(globals(), [__file__])
"""
WATCHED_PREPARE = (
    "import os, pathlib, threading, time, sys\n"
    "sys.path.insert(0, sys.argv[1])\n"
    "from brachiate import jitcache\n"
    "import tinykernels\n"
    "seen = []\n"
    "def look():\n"
    "    me = os.getpid()\n"
    "    while True:\n"
    "        seen.extend(pathlib.Path(f'/proc/{me}/task/{me}/children').read_text().split())\n"
    "        time.sleep(0.001)\n"
    "threading.Thread(target=look, daemon=True).start()\n"
    "jitcache.prepare('tinykernels', here=('here',), helper=('there',))\n"
    "assert tinykernels.there(2.0) == 4.0 and tinykernels.here(2.0) == 3.0\n"
    "print(len(set(seen)))\n")


@pytest.mark.parametrize("switch, children", [("0", "0"), ("1", "1")])
def test_the_helper_can_be_switched_off(tmp_path, switch, children):
    """BRACHIATE_JIT_HELPER=0 starts no child on a cold cache; with it on, the same cold start starts one (so the
    watch would see a helper)."""
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one CPU: jitcache never starts a helper")
    (tmp_path / "tinykernels.py").write_text(TINY_KERNELS)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cold"), BRACHIATE_JIT_HELPER=switch,
               PYTHONPATH=os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-c", WATCHED_PREPARE, str(tmp_path)], env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.strip() == children, f"{r.stdout.strip()} children started, BRACHIATE_JIT_HELPER={switch}"


def test_jitcache_knows_numba_not_the_simulator():
    """The kernels' module declares them (lanes.SIGNATURES); jitcache imports nothing of brachiate but the
    generic `children` (a helper that ends with its parent)."""
    import ast

    from brachiate import jitcache, lanes

    tree = ast.parse(Path(jitcache.__file__).read_text())
    imported = {n.module or "" for n in ast.walk(tree)
                if isinstance(n, ast.ImportFrom) and (n.level or "brachiate" in (n.module or ""))}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import)
                 for a in n.names if a.name.startswith("brachiate")}
    assert imported <= {"children"}, imported
    for name, signature in lanes.SIGNATURES.items():
        assert getattr(lanes, name).py_func.__name__ == name and isinstance(signature, tuple)


def test_a_numba_whose_internals_were_not_checked_is_refused_loudly():
    from brachiate import jitcache

    jitcache.check_numba_version()  # the installed one is known to work
    for version in ("0.59.1", "0.69.0", "1.0.0", "dev"):
        with pytest.raises(RuntimeError, match=f"found numba {version}"):
            jitcache.check_numba_version(version)
