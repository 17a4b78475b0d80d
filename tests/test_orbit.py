"""The start from the orbit: the batched return map and Newton (`return_map.swing_map`, `project_starts`) and
the algorithm that uses them (``orbitcma``): the same map as the scalar path, fixed points that are fixed,
every step counted, the run deterministic and resumable to the same bytes after a real SIGKILL."""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pytest

import brachiate
from brachiate.evolution import preset
from brachiate.genome import GENE_NAMES, GenomeBounds, random_population
from brachiate.return_map import fixed_point, project_starts, swing, swing_map

X = random_population(np.random.default_rng(0), 64, GenomeBounds())


def test_the_batched_map_is_the_scalar_map_bit_for_bit():
    out = swing_map(X[:12, :3], X[:12, 3:])
    assert out.ok.any() and not out.ok.all()
    for i in range(12):
        sw = swing(X[i, :3], X[i, 3:])
        assert sw.ok == out.ok[i]
        if sw.ok:
            assert np.array_equal(sw.state, out.states[i]) and sw.distance == out.distance[i]
        else:
            assert np.isnan(out.states[i]).all()


def test_projected_starts_are_fixed_points_inside_the_bounds_and_every_swing_is_counted():
    pr = project_starts(X)
    moved = np.flatnonzero(pr.moved)
    assert 3 <= moved.size < len(X)
    s = pr.genomes[moved, :3]
    after = swing_map(s, X[moved, 3:])
    assert after.ok.all() and np.abs(after.states - s).max() < 1e-9  # P(s*) = s*
    lo, hi = GenomeBounds().lower[:3], GenomeBounds().upper[:3]
    assert ((s >= lo) & (s <= hi)).all()
    assert np.array_equal(pr.genomes[:, 3:], X[:, 3:])  # the torques are left alone
    assert np.array_equal(pr.genomes[~pr.moved], X[~pr.moved])  # and so are the starts not moved
    # the scalar Newton finds the same point from the same start
    i = moved[0]
    assert np.allclose(fixed_point(X[i, 3:], X[i, :3]).state, pr.genomes[i, :3], atol=1e-9)
    # steps: one map at the start, six for each Jacobian, one or more for each line search
    assert (pr.swings >= 1).all() and (pr.swings[pr.iterations > 0] >= 1 + 7 * pr.iterations[pr.iterations > 0]).all()
    one = swing_map(X[:, :3], X[:, 3:])
    assert (pr.steps[pr.iterations == 0] == one.steps[pr.iterations == 0]).all()
    assert (pr.steps >= one.steps).all()


def test_a_fixed_point_outside_the_bounds_leaves_the_genome_as_it_was():
    pr = project_starts(X)
    i = int(np.flatnonzero(pr.moved)[0])
    a = pr.genomes[i, 0]
    narrow = GenomeBounds(alpha0=(0.05, a - 1e-3) if a > 0.06 else (a + 1e-3, 1.55))
    again = project_starts(X[i:i + 1], bounds=narrow)
    assert not again.moved[0] and np.array_equal(again.genomes[0], X[i])
    assert again.steps[0] == pr.steps[i]  # the work was done all the same, and counted


def small(**changes):
    """A short run of short brachiators (10 swings), so that the test costs little."""
    base = preset("best")
    return dataclasses.replace(base, algorithm="orbitcma", population=16, generations=4, seed=5,
                               simulation=dataclasses.replace(base.simulation, max_swings=10), **changes)


def test_orbitcma_end_to_end_its_genomes_start_on_their_orbits_and_its_steps_count_the_projection():
    run = brachiate.evolve(small())
    twin = brachiate.evolve(small())
    assert run.individuals.equals(twin.individuals) and run.generations.equals(twin.generations)  # deterministic
    ind = run.individuals.to_pydict()
    G = np.column_stack([ind[g] for g in GENE_NAMES])
    gen = np.asarray(ind["generation"])
    first = G[gen == 0]
    out = swing_map(first[:, :3], first[:, 3:])
    on_orbit = out.ok & (np.abs(out.states - first[:, :3]).max(axis=1) < 1e-9)
    assert on_orbit.any()  # some of the first population were moved onto their fixed points
    rows = run.generations.to_pylist()
    assert [r["evaluations"] for r in rows] == [16 + g * 14 for g in range(4)]  # epscma's simulations
    simulated = np.asarray(ind["steps"])[(gen == 0)].sum()
    assert rows[0]["steps"] > simulated  # and the projection's steps besides


@pytest.mark.slow
def test_orbitcma_killed_for_real_resumes_to_the_same_bytes(cli, tmp_path):
    from tests.test_crash import _kill_and_resume

    args = ["--preset", "best", "--algorithm", "orbitcma", "--population", "12", "--generations", "8", "--seed", "3",
            "--set", "simulation.max_swings=10"]
    landed = _kill_and_resume(cli, tmp_path, args, 1, random.Random(7), anywhere=0.0)
    assert len(landed) == 1


def test_start_orbits_multipliers_are_the_scalar_fixed_points_and_nan_without_one():
    """The batched fixed point and multipliers (`start_orbits`, the stability cap's ρ) are those of the scalar
    Newton (`fixed_point`) where one is found in the bounds; a genome without one has NaN, never a number."""
    from brachiate.return_map import last_grab_states, start_orbits

    o = start_orbits(X[:16])
    assert o.found.any() and not o.found.all()
    assert np.isnan(o.spectral_radius[~o.found]).all() and np.isnan(o.states[~o.found]).all()
    for i in np.flatnonzero(o.found)[:1]:
        fp = fixed_point(X[i, 3:], o.states[i])
        assert fp.converged and np.abs(fp.state - o.states[i]).max() < 1e-9
        assert abs(fp.spectral_radius - o.spectral_radius[i]) < 1e-6
    # Newton from given starts: from the fixed points themselves, the same fixed points
    again = start_orbits(X[:16], starts=np.where(o.found[:, None], o.states, X[:16, :3]))
    assert np.allclose(again.spectral_radius[o.found], o.spectral_radius[o.found], rtol=1e-6)
    # the last grab state is the run's
    short = brachiate.evaluate(X[:4])["swings"]
    last = last_grab_states(X[:4])
    for i in range(4):
        r = brachiate.simulate(X[i])
        want = X[i, :3] if short[i] == 0 else [r.grabs[-1].alpha, r.grabs[-1].theta, r.grabs[-1].omega]
        assert np.allclose(last[i], want, atol=1e-12)


def test_the_two_swing_map_s_fixed_points_return_after_two_swings_and_both_swings_are_counted():
    pr = project_starts(X[:24], period=2)
    moved = np.flatnonzero(pr.moved)
    assert moved.size >= 1
    s = pr.genomes[moved, :3]
    one = swing_map(s, X[moved, 3:])
    two = swing_map(one.states, X[moved, 3:])
    assert two.ok.all() and np.abs(two.states - s).max() < 1e-9  # P(P(s*)) = s*
    assert np.array_equal(pr.genomes[~pr.moved], X[:24][~pr.moved])
    first = swing_map(X[:24, :3], X[:24, 3:])
    assert (pr.steps >= first.steps).all() and (pr.swings[first.ok] >= 2).all()  # the second swing counted too
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="period"):
            project_starts(X[:1], period=bad)
