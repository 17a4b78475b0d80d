"""BrachiationProblem.measure looks up genomes it has simulated before: same measures, fewer simulations."""

import numpy as np

import brachiate
from brachiate.evolution import BrachiationProblem
from brachiate.evolution import problem as problem_module
from brachiate.genome import GenomeBounds, random_population


class Counting:
    """An evaluator that records the rows it is asked to simulate."""

    def __init__(self):
        self.rows = []

    def __call__(self, X, **kw):
        self.rows.append(np.array(X))
        return brachiate.evaluate(X, **kw)


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].dtype == b[name].dtype, name
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)  # bit for bit: no tolerance


def test_repeated_genomes_are_simulated_once_and_measured_alike():
    X = random_population(np.random.default_rng(3), 6, GenomeBounds())
    batch = X[[0, 1, 0, 2, 1, 1]]
    ev = Counting()
    p = BrachiationProblem(evaluator=ev)
    m = p.measure(batch)
    _same(m, brachiate.evaluate(batch))
    assert [len(r) for r in ev.rows] == [3]  # rows 0, 1 and 2, once each
    later = X[[2, 3, 0, 4]]
    _same(p.measure(later), brachiate.evaluate(later))
    assert [len(r) for r in ev.rows] == [3, 2]  # only 3 and 4 are new
    np.testing.assert_array_equal(ev.rows[1], X[[3, 4]])
    assert p.evaluations == 10  # every row asked for counts
    _same(p.measure(X[[0, 2]]), brachiate.evaluate(X[[0, 2]]))
    assert len(ev.rows) == 2  # all known: nothing simulated
    assert p.measure(X[:0])["distance"].shape == (0,)


def test_the_memo_starts_over_when_full(monkeypatch):
    monkeypatch.setattr(problem_module, "MEMO_ROWS", 4)
    X = random_population(np.random.default_rng(4), 6, GenomeBounds())
    ev = Counting()
    p = BrachiationProblem(evaluator=ev)
    p.measure(X[:3])
    p.measure(X[3:6])  # 3 + 3 > 4: the first three are forgotten
    _same(p.measure(X[:1]), brachiate.evaluate(X[:1]))
    assert [len(r) for r in ev.rows] == [3, 3, 1]
    assert len(p._memo) <= 4


def test_a_collapsed_run_simulates_far_fewer_genomes_than_it_evaluates():
    """The paper preset without mutation: children equal to their parents are looked up."""
    from dataclasses import replace

    from brachiate.evolution import preset
    from brachiate.evolution.run import evolve as run_evolve

    ev = Counting()
    cfg = replace(preset("paper"), population=30, generations=8, seed=1)
    run = run_evolve(cfg, evaluator=ev)
    simulated = sum(len(r) for r in ev.rows)
    assert run.evaluations == 30 + 7 * 28  # the budget counts every child
    assert simulated < run.evaluations
