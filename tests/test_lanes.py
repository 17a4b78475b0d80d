"""The run loop in SIMD lanes (brachiate.lanes): the same numbers as one brachiator at a time, bit for bit."""

from __future__ import annotations

import dataclasses
import json
import math

import numba
import numpy as np

import brachiate
from brachiate import dynamics as dyn
from brachiate import lanes
from brachiate.dynamics import Gene
from brachiate.genome import GenomeBounds, random_population, split, torques

from .conftest import ROOT

K = dyn.model_constants(brachiate.get_body("paper"))
S = brachiate.Settings().vector(0)
REFERENCE = json.loads((ROOT / "examples" / "reference.json").read_text())["genome"]


def mixed_population() -> np.ndarray:
    """More rows than LANES (lanes are refilled and compacted), with every kind of run in it."""
    rng = np.random.default_rng(11)
    random = random_population(rng, 150, GenomeBounds())
    near = np.tile(np.asarray(REFERENCE), (40, 1))
    split(near).start[:] += rng.uniform(-0.02, 0.02, (40, 3))  # mostly 60 swings
    wild = random_population(rng, 20, GenomeBounds())
    torques(wild)[:] *= 40.0  # ±40 N·m: spins fast enough for rotations beyond the series (Z.BIG)
    odd = np.tile(np.asarray(REFERENCE), (4, 1))
    odd[0, Gene.THETA0] = 2.5  # starts inverted
    odd[1, Gene.ALPHA0] = 1e17  # a huge α0
    odd[2, Gene.A2] = math.nan  # not finite
    torques(odd[3])[:] = 0.0  # no torque at all
    return np.concatenate([random, near, wild, odd])


def one_at_a_time(pop: np.ndarray) -> np.ndarray:
    out = np.zeros((pop.shape[0], dyn.R_SIZE))
    z = np.zeros(lanes.WORK_SIZE)
    for i, g in enumerate(pop):
        lanes.run_brachiator(g, K, S, out[i], np.zeros((0, dyn.G_SIZE)), np.zeros((0, dyn.T_SIZE)), z)
    return out


def test_lanes_equal_one_brachiator_at_a_time_bit_for_bit():
    pop = mixed_population()
    scalar = one_at_a_time(pop)
    for groups in (1, 2, 3):
        batched = np.zeros_like(scalar)
        lanes.run_population(pop, K, S, batched, groups)
        assert np.array_equal(batched, scalar, equal_nan=True), groups
    # and whatever the neighbours: the rows reversed give each row the same result
    backwards = np.zeros_like(scalar)
    lanes.run_population(pop[::-1].copy(), K, S, backwards, 2)
    assert np.array_equal(backwards[::-1], scalar, equal_nan=True)
    stops = {dyn.STOP_NAMES[int(s)] for s in scalar[:, dyn.R_STOP]}
    assert {"complete", "inverted", "numerical", "timeout"} <= stops


def test_the_gpu_kernels_body_equals_the_cpu_lanes():
    """run_lane (candidate_step inlined, any stride: what each CUDA thread runs) against run_brachiator."""
    pop = mixed_population()[::7].copy()
    scalar = one_at_a_time(pop)
    n = pop.shape[0]
    z = np.zeros(lanes.Z_SIZE * n)
    out = np.zeros_like(scalar)
    for i in range(n):
        lanes.run_lane(pop[i], K, S, out[i], np.zeros((0, dyn.G_SIZE)), np.zeros((0, dyn.T_SIZE)), z, i, n)
    assert np.array_equal(out, scalar, equal_nan=True)


def test_simulate_and_evaluate_are_the_lanes():
    pop = mixed_population()[::5].copy()
    m = brachiate.evaluate(pop)
    scalar = one_at_a_time(pop)
    assert np.array_equal(m["distance"], scalar[:, dyn.R_DISTANCE])
    assert np.array_equal(m["energy_total"], scalar[:, dyn.R_ENERGY_TOTAL], equal_nan=True)
    r = brachiate.simulate(REFERENCE)
    i = np.flatnonzero((pop == np.asarray(REFERENCE)).all(axis=1))
    assert r.distance == float(one_at_a_time(np.array([REFERENCE]))[0, dyn.R_DISTANCE])
    assert i.size == 0 or m["distance"][i[0]] == r.distance


def _lane_with(ws: float) -> np.ndarray:
    """A LANES-wide work array whose lane 0 hangs at rest but for the support arm's rate ws."""
    z = np.zeros(lanes.WORK_SIZE)
    w = lanes.LANES
    state = {lanes.Z.PS: -0.3, lanes.Z.TH: 0.1, lanes.Z.PF: 0.3, lanes.Z.WS: ws}
    for f, v in state.items():
        z[f * w] = v
    for f, a in ((lanes.Z.SP, lanes.Z.PS), (lanes.Z.ST, lanes.Z.TH), (lanes.Z.SF, lanes.Z.PF)):
        z[f * w] = math.sin(z[a * w])
        z[(f + 1) * w] = math.cos(z[a * w])
    return z


def _step(z: np.ndarray) -> None:
    spk = brachiate.Settings().steps_per_knot
    dt = brachiate.Settings().dt
    lanes.vector_step(z, 1, dyn.body_terms(K), K[dyn.K_L], dt, (dt / dt) / spk, float(spk), 1e18, True)


def test_a_rotation_beyond_the_series_is_flagged_and_taken_again_exactly():
    w = lanes.LANES
    calm, fast = _lane_with(1.0), _lane_with(60.0)  # 60 rad/s: a half-step turns the arm 0.06 rad > 0.05
    _step(calm)
    _step(fast)
    assert calm[lanes.Z.BIG * w] == 0.0 and calm[lanes.Z.FLAG * w] == 0.0 and calm[lanes.Z.N * w] == 1.0
    assert fast[lanes.Z.BIG * w] == 1.0 and fast[lanes.Z.FLAG * w] == 1.0 and fast[lanes.Z.N * w] == 0.0
    # The flagged lane kept its state; slow_step takes the step with the library's sin and cos.
    g = np.zeros(dyn.GENOME_SIZE)
    start = [fast[f * w] for f in range(lanes.Z_Y)]  # the state fields
    settings = brachiate.Settings()
    exact = dyn.rk4_piece(K, g, np.int64(0), np.int64(settings.steps_per_knot), settings.dt, 0.0, settings.dt,
                          tuple(start[:7]), tuple(start[7:]))
    lanes.slow_step(fast, np.int64(0), np.int64(w), g, K, S, np.zeros((0, 5)), np.zeros((0, 10)), np.zeros(dyn.R_SIZE))
    assert [fast[f * w] for f in range(6)] == list(exact[:6])
    assert fast[lanes.Z.N * w] == 1.0


def test_carried_sines_and_cosines_stay_those_of_the_angles():
    z = _lane_with(1.0)
    w = lanes.LANES
    for _ in range(700):  # most of a swing, no knots or events looked at (steps_max, spk huge)
        lanes.vector_step(z, 1, dyn.body_terms(K), K[dyn.K_L], 0.002, 0.0, 1e18, 1e18, True)
        z[lanes.Z.FLAG * w] = 0.0
    for s_f, a_f in ((lanes.Z.SP, lanes.Z.PS), (lanes.Z.ST, lanes.Z.TH), (lanes.Z.SF, lanes.Z.PF)):
        a = z[a_f * w]
        assert abs(z[s_f * w] - math.sin(a)) < 1e-13 and abs(z[(s_f + 1) * w] - math.cos(a)) < 1e-13
    assert z[lanes.Z.N * w] == 700.0


def test_the_lanes_loop_is_vectorized():
    """A branch or a call in candidate_step would silently cost the SIMD speed-up: the loop must use vectors."""
    fresh = numba.njit(error_model="numpy")(lanes.vector_step.py_func)  # compiled here, so its IR can be read
    _ = fresh(np.zeros(lanes.WORK_SIZE), 1, dyn.body_terms(K), 1.0, 0.002, 0.01, 75.0, 1e18, True)
    ir = "".join(fresh.inspect_llvm().values())
    assert any(f"<{n} x double>" in ir for n in (2, 4, 8)), "vector_step did not vectorize"
    assert "fdiv <" in ir  # the accelerations' division itself runs in vector registers


@numba.njit(error_model="numpy")
def _select(cond, a, b):
    return dyn.select(cond, a, b)


def test_select_is_the_conditional_expression_bit_for_bit():
    for a, b in ((1.5, -2.0), (-0.0, 0.0), (math.nan, 3.0), (math.inf, -math.inf)):
        for cond in (True, False):
            got, want = _select(cond, a, b), (a if cond else b)
            assert math.copysign(1.0, got) == math.copysign(1.0, want)
            assert got == want or (math.isnan(got) and math.isnan(want))
    assert _select(False, np.int64(3), np.int64(4)) == 4


def test_select_refuses_two_types():
    with np.testing.assert_raises(numba.TypingError):
        _select(True, 1.0, np.int64(2))


def test_the_exact_rotation_is_the_series_or_the_library():
    a0, s0, c0 = 0.7, math.sin(0.7), math.cos(0.7)
    assert dyn.rotated_exact(s0, c0, a0, 0.3) == (math.sin(1.0), math.cos(1.0))  # |δ| > SMALL_ROTATION
    small = dyn.rotated_exact(s0, c0, a0, 0.01)
    assert small == dyn.rotated_series(s0, c0, 0.01)
    assert abs(small[0] - math.sin(0.71)) < 1e-15 and abs(small[1] - math.cos(0.71)) < 1e-15


def test_the_kernels_inlined_functions_are_one_block_each():
    """numba copies an inlined function's whole scope once per block of it at every call site; a branch
    (an `if`, a conditional expression, `and`/`or`) in these cost seconds of first compile. Use
    `dyn.select` and `|`, or move the branch into a called function as `dyn.rotated_exact` does."""
    from numba.core.compiler import run_frontend

    kernel = (lanes.candidate_step, lanes._state, lanes._put_state, lanes._select_state, lanes._select_trig,
              lanes._turned, lanes._reaches_event, lanes._stop_of, dyn.rk4_stages, dyn.accelerations, dyn.rotated,
              dyn.rotated_series, dyn.body_terms, dyn.torque_line, dyn.trig_of)
    for f in kernel:
        assert f.targetoptions.get("inline") == "always", f.py_func.__name__
        assert len(run_frontend(f.py_func).blocks) == 1, f"{f.py_func.__name__} has a branch"


def test_the_torque_line_is_the_torque_on_every_interval_and_zero_after_the_last_knot():
    g = np.random.default_rng(5).uniform(-3.0, 3.0, dyn.GENOME_SIZE)
    for seg in range(dyn.N_KNOTS + 2):
        a, da, b, db = dyn.torque_line(g, seg)
        for u in (0.0, 0.25, 1.0):
            assert a + u * da == dyn.torque(g, Gene.A0, seg, u)
            assert b + u * db == dyn.torque(g, Gene.B0, seg, u)
        assert (seg < dyn.N_KNOTS - 1) or (a, da, b, db) == (0.0, 0.0, 0.0, 0.0)


def _offsets_agree_with_names(module, prefix: str, names: tuple[str, ...], size: int) -> None:
    assert size == len(names) and len(set(names)) == len(names), prefix
    for i, name in enumerate(names):
        assert getattr(module, prefix + name.upper()) == i, name
    stray = [n for n in vars(module) if n.startswith(prefix) and n not in (prefix + "SIZE", prefix + "NAMES")
             and n[len(prefix):].lower() not in names]
    assert not stray, f"offsets without a name in {prefix}NAMES: {stray}"


def test_every_flat_array_offset_has_its_name_in_order():
    """K_*, S_*, R_* (dynamics) are positions in flat vectors; X_NAMES lists them in order."""
    _offsets_agree_with_names(dyn, "K_", dyn.K_NAMES, dyn.K_SIZE)
    _offsets_agree_with_names(dyn, "S_", dyn.S_NAMES, dyn.S_SIZE)
    _offsets_agree_with_names(dyn, "R_", dyn.R_NAMES, dyn.R_SIZE)
    # Z_* (lanes) are generated from one declaration: tests/test_layout.py
    assert (dyn.G_SIZE, dyn.T_SIZE) == (len(dyn.G_NAMES), len(dyn.T_NAMES))
    assert dyn.G_NAMES == tuple(f.name for f in dataclasses.fields(brachiate.Grab))
    assert dyn.T_NAMES[2:9] == dyn.Y_NAMES and len(dyn.Y_NAMES) == 7 and len(dyn.TRIG_NAMES) == 6
