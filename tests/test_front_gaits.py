"""studies.front_gaits, the paper's claim at the front: the fixed points it reports are fixed points of the swing
map, its periodicity variants are the analysis module's, and its comparisons are scipy's Mann–Whitney."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import mannwhitneyu
from studies import front_gaits as fg

from brachiate.periodicity import from_states, states_of
from brachiate.return_map import swing


@pytest.fixture(scope="module")
def front():
    g, f = fg.front_group("torque_max_1")
    rows = np.flatnonzero(g["complete"])[:2]
    return g, f, rows, fg.gaits(f, rows)


def test_reported_fixed_points_return_to_themselves(front):
    g, f, rows, gaits = front
    assert [r["row"] for r in gaits] == rows.tolist()
    for r in gaits:
        assert r["converged"]
        s = np.asarray(r["fixed_point"])
        after = swing(s, f.X[r["row"], 3:], body=f.body, settings=f.settings)
        assert after.ok and np.linalg.norm(after.state - s) < 1e-9
        moduli = np.hypot(*np.asarray(r["multipliers"]).T)
        assert r["spectral_radius"] == pytest.approx(moduli.max())
        assert r["stable"] == bool(moduli.max() < 1.0)
        assert r["distance"] == g["distance"][r["row"]]


def test_variants_are_the_analysis_modules(front):
    g, f, rows, _ = front
    i = int(rows[0])
    states = states_of(f.X[i], body=f.body, settings=f.settings)
    for v in ("paper", "steady", "scaled"):
        assert g[f"P_{v}"][i] == from_states(states, v)
    assert g["P_paper"][i] == pytest.approx(g["stored_periodicity"][i], rel=1e-12)  # the measure the front stores


def test_front_against_groups_is_mann_whitney():
    rng = np.random.default_rng(3)

    def group(n, scale):
        return {"complete": np.ones(n, dtype=bool), "distance": rng.uniform(100, 160, n),
                "efficiency": rng.uniform(0.1, 5, n), **{f"P_{v}": rng.lognormal(scale, 1, n)
                                                        for v in ("paper", "steady", "scaled")}}

    groups = {"random": group(30, 1.0), "f": group(12, 3.0)}
    out = fg.compare(groups, ("f",), {})
    for v in ("P_paper", "P_steady", "P_scaled"):
        ref = mannwhitneyu(groups["f"][v], groups["random"][v], alternative="two-sided")
        got = out["fronts_vs"]["f"]["random"][v]
        assert got["p"] == pytest.approx(ref.pvalue) and got["a12"] == pytest.approx(ref.statistic / (12 * 30))
        assert got["front_above_max"] == pytest.approx(np.mean(groups["f"][v] > groups["random"][v].max()))
    assert out["groups"]["f"]["complete"] == 12
