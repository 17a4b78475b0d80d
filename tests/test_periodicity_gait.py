"""The periodicity measures that read the gait, not the start: on hand-made grab sequences (an exact cycle,
a cycle with a start offset, a period-2 cycle, a drifting gait), and the projected start on one front gait."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from brachiate.periodicity import follows_orbit, from_states, orbit_distances, orbit_periodicity

ROOT = Path(__file__).resolve().parents[1]
S = np.array([0.8, 0.1, -1.2])  # a fixed point s* = (α, θ, ω)
N = 60


def cycle(start_offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    """s_0 = s* + offset, then s_1 … s_N exactly on s*."""
    s = np.tile(S, (N + 1, 1))
    s[0] += np.asarray(start_offset)
    return s


def test_an_exact_cycle_is_periodic_by_every_measure():
    s = cycle()
    assert from_states(s) == math.inf
    f = follows_orbit(s[1:], S, 1e-6)
    assert f.follows and f.within == 1.0 and f.deviation == 0.0
    assert orbit_periodicity(s[1:], S) == math.inf
    assert np.all(orbit_distances(s[1:], S) == 0.0)


def test_a_start_offset_moves_the_papers_measure_but_not_the_gaits():
    d = np.array([0.03, 0.0, 0.04])  # ‖d‖ = 0.05
    s = cycle(d)
    assert from_states(s) == pytest.approx(N / 0.05)  # the paper's P reads the start: 1200, not inf
    assert from_states(s, "steady") == math.inf  # the last 20 steps do not
    f = follows_orbit(s[1:], S, 1e-6)
    assert f.follows and f.deviation == 0.0  # the gait is the cycle, whatever the start
    assert orbit_periodicity(s[1:], S) == math.inf
    # a finer start offset gives a higher P, and the same gait measures
    assert from_states(cycle(d / 10)) == pytest.approx(10 * from_states(s))


def test_a_period_two_cycle_is_low_by_the_papers_measure_and_followed_as_an_orbit():
    o = np.array([S, S + [0.0, 0.2, 0.0]])
    s = np.array([o[j % 2] for j in range(N + 1)])
    assert from_states(s) == pytest.approx(1 / 0.2)  # P = 5: the paper's measure compares one swing back
    f = follows_orbit(s[1:], o, 1e-9)
    assert f.follows and f.phase == 1 and f.within == 1.0
    assert orbit_periodicity(s[1:], o) == math.inf
    # as a period-1 reading, half the states are 0.2 from the point: not followed
    g = follows_orbit(s[1:], o[:1], 1e-3)
    assert not g.follows and g.within == pytest.approx(0.5) and g.deviation == pytest.approx(0.2)
    # the order matters: the same two points visited twice each are not this orbit
    wrong = np.array([o[(j // 2) % 2] for j in range(1, N + 1)])
    assert not follows_orbit(wrong, o, 1e-3).follows


def test_a_drifting_gait_leaves_the_orbit():
    v = np.array([0.0, 0.0, 1e-4])  # a drift of 1e-4 a swing in ω
    s = S + np.arange(N + 1)[:, None] * v
    # the paper's measure calls it very periodic (each step is small) ...
    assert from_states(s) == pytest.approx(1e4)
    # ... while the gait leaves its start's fixed point: within 1e-3 for the first 10 swings only
    f = follows_orbit(s[1:], S, 1e-3 + 1e-12)
    assert not f.follows and f.within == pytest.approx(10 / N) and f.deviation == pytest.approx(N * 1e-4)
    d = orbit_distances(s[1:], S)
    assert np.allclose(d, np.arange(1, N + 1) * 1e-4)
    assert orbit_periodicity(s[1:], S) == pytest.approx(N / (1e-4 * N * (N + 1) / 2))


def test_the_orbit_measures_say_what_is_wrong_with_their_input():
    with pytest.raises(ValueError, match="eps must be a positive finite number, got 0"):
        follows_orbit(cycle()[1:], S, 0.0)
    with pytest.raises(ValueError, match="rows of 3"):
        orbit_distances(cycle(), np.zeros((2, 2)))
    assert not follows_orbit(np.zeros((0, 3)), S).follows  # a run without a swing follows nothing
    assert orbit_periodicity(np.zeros((0, 3)), S) == 0.0


def test_projecting_a_front_gaits_start_onto_its_fixed_point_leaves_its_efficiency():
    """The most efficient 60-swing member of the ±1 N·m front: an unstable fixed point (|μ| > 1) whose run
    from the start projected onto it completes 60 swings at the same efficiency (within 0.1%) and a
    paper's periodicity more than 10⁶ times higher: P read the start's precision, not the gait."""
    from brachiate.analysis.fronts import load_front
    from brachiate.orbit_periodicity import read_gait

    f = load_front(ROOT / "results" / "fronts" / "torque_max_1.parquet")
    c = f.columns
    i = int(np.flatnonzero(c["complete"])[np.argmax(c["efficiency"][c["complete"]])])
    r = read_gait(f.X[i], body=f.body, settings=f.settings)
    assert r.orbit_converged and r.orbit_period == 1 and not r.stable and r.spectral_radius > 1
    assert r.paper == pytest.approx(c["periodicity"][i])
    assert r.projected_swings == 60 and r.projected_stop_reason == "complete"
    assert r.projected_periodicity > 1e6 * r.paper
    assert r.projected_efficiency == pytest.approx(c["efficiency"][i], rel=1e-3)
    assert not r.follows and 0 < r.within < 1  # the genome's own run drifts off its unstable orbit


def test_an_orbit_s_points_are_one_run_of_its_swings_with_the_bits_of_the_return_map(monkeypatch):
    """`_orbit_points` takes the k points of a period-k orbit from one run of k − 1 swings (`grab_states`),
    which gives the same bits as k − 1 swings of the return map P, each started from the last grab state."""
    from brachiate import return_map
    from brachiate.analysis.fronts import load_front
    from brachiate.genome import split, torques
    from brachiate.orbit_periodicity import _orbit_points

    f = load_front(ROOT / "results" / "fronts" / "torque_max_1.parquet")
    c = f.columns
    g = f.X[int(np.flatnonzero(c["complete"])[np.argmax(c["efficiency"][c["complete"]])])]
    x, tq, k = split(g).start, torques(g), 4
    chained = [np.asarray(x, float)]
    for _ in range(k - 1):
        chained.append(return_map.swing(chained[-1], tq, body=f.body, settings=f.settings).state)
    runs = []
    simulate = return_map.simulate
    monkeypatch.setattr(return_map, "simulate", lambda *a, **kw: runs.append(1) or simulate(*a, **kw))
    points = _orbit_points(x, k, tq, f.body, f.settings)
    assert np.array_equal(points, np.vstack(chained)) and len(runs) == 1
    assert np.array_equal(_orbit_points(x, 1, tq, f.body, f.settings), [x])
