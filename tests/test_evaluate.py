"""The batched evaluation: same numbers as simulate, whatever the threads or the order of the rows."""

from __future__ import annotations

import numba
import numpy as np
import pytest

import brachiate

from .conftest import load_vectors

CASES = load_vectors()["cases"]
NAMES = ("distance", "energy", "energy_total", "efficiency", "periodicity", "cost_of_transport", "swings",
         "stop_reason", "sim_time")


def population():
    rng = np.random.default_rng(7)
    ref = np.array([c["genome"] for c in CASES])
    rand = np.concatenate(
        [rng.uniform([0.05, -0.5, -2], [1.55, 0.5, 2], (40, 3)), rng.uniform(-1.5, 1.5, (40, 22))], axis=1
    )
    return np.concatenate([ref, rand])


def test_evaluate_equals_simulate_row_by_row():
    pop = population()
    m = brachiate.evaluate(pop)
    assert set(NAMES) <= set(m)
    for i, g in enumerate(pop):
        r = brachiate.simulate(g)
        for name in NAMES:
            assert m[name][i] == getattr(r, name), (i, name)
        assert len(m[name]) == len(pop)


def test_evaluate_is_independent_of_threads_and_chunks():
    pop = population()
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = brachiate.evaluate(pop)
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = brachiate.evaluate(pop)
        reversed_ = brachiate.evaluate(pop[::-1])
    finally:
        numba.set_num_threads(before)
    for name in NAMES:
        np.testing.assert_array_equal(one[name], many[name])
        np.testing.assert_array_equal(one[name], reversed_[name][::-1])


def test_evaluate_body_preset_changes_the_result():
    pop = population()[:3]
    paper = brachiate.evaluate(pop, body="paper")
    gibbon = brachiate.evaluate(pop, body="gibbon")
    assert not np.array_equal(paper["distance"], gibbon["distance"])


def test_evaluate_empty_population():
    m = brachiate.evaluate(np.zeros((0, 25)))
    assert all(len(v) == 0 for v in m.values())


@pytest.mark.parametrize("bad", [np.zeros((3, 24)), np.zeros(25), [[np.nan] * 25]])
def test_evaluate_rejects_a_malformed_population(bad):
    with pytest.raises(brachiate.GenomeError):
        brachiate.evaluate(bad)


def test_the_api_takes_numbers_of_numpy_and_refuses_what_is_not_a_real_number():
    import numpy as np
    import pytest

    s = brachiate.Settings(max_swings=np.int64(60), dt=np.float32(0.002))
    assert s.max_swings == 60 and type(s.max_swings) is int and s.dt == 0.002
    g = [0.5, 0.0, 0.0] + [0.0] * 22
    for bad in (["1.0"] + g[1:], [True] + g[1:], [1 + 2j] + g[1:], np.array(g, dtype=bool)):
        with pytest.raises(brachiate.GenomeError, match="real numbers"):
            brachiate.simulate(bad)
    ro = np.array(g)
    ro.setflags(write=False)
    assert brachiate.simulate(ro).distance == brachiate.simulate(g).distance
    from brachiate.simulation import as_genome, as_population

    assert as_genome(ro).flags.writeable and as_population(np.atleast_2d(ro)).flags.writeable
