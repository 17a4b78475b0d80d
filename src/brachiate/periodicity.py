"""Periodicity measures beside the paper's, for the analysis (docs/study.md, "Periodicity variants").

The paper's measure (docs/model.md, Measures) is P = N / Σ_{k=1..N} ‖s_k − s_{k−1}‖₂
over every grab state s_k = (α, θ, ω⁺), from the genome's own start s_0. It
mixes radians with radians per second, and it counts the first swings, where
any gait is still settling, as much as the last. Two variants:

- ``steady``: the same formula over the last K steps only (K = `STEADY_K`
  by default): the gait as it runs, not as it starts;
- ``scaled``: each coordinate of Δs divided by a scale before the norm: the
  width of its search bound (α: 1.5 rad, θ: 1 rad, ω: 4 rad/s), so that a
  step across the whole range counts the same in each coordinate.

The paper's measure stays the default and is the one the claims quote first.

Measures that read the gait rather than the start, given a periodic orbit of the gait's torques (its
grab states o_0 … o_{k−1}, found by `brachiate.orbit_periodicity`, which computes them on a genome):

- `orbit_distances`: how far each swing's grab state lies from the orbit;
- `follows_orbit`: whether the run follows the orbit, in its order, within ε at every swing;
- `orbit_periodicity`: the paper's formula with the distance to the orbit in place of the distance to
  the previous state, N / Σ_j dist(s_j, orbit) over the grab states s_1 … s_N (+inf on the orbit).

These are functions of the states alone (no simulation), so that they are tested on hand-made sequences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .body import Body
from .genome import split
from .simulation import Settings, simulate

#: The steady variant's window: the last 20 of 60 swings.
STEADY_K = 20
#: The scaled variant's scales: the widths of the default search bounds of (α, θ, ω).
SCALES = (1.5, 1.0, 4.0)
VARIANTS = ("paper", "steady", "scaled")


def from_states(states: np.ndarray, variant: str = "paper", *, k: int = STEADY_K,
                scales=SCALES) -> float:
    """The periodicity of a run whose states are `states` (rows s_0, s_1, …, s_N)."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {', '.join(VARIANTS)}, got {variant!r}")
    s = np.asarray(states, dtype=float)
    n = len(s) - 1
    if n <= 0:
        return 0.0
    steps = np.diff(s, axis=0)
    if variant == "steady":
        steps = steps[-k:]
    elif variant == "scaled":
        steps = steps / np.asarray(scales, dtype=float)
    return _over(steps)


def lagged_periodicity(states, k: int) -> float:
    """The paper's periodicity with the state compared k swings back: (N − k + 1) / Σ_{j≥k} ‖s_j − s_{j−k}‖,
    over states s_0 … s_N. k = 1 is the paper's measure; a gait of period k scores high at k only."""
    s = np.asarray(states, dtype=float)
    if len(s) <= k:
        return float("nan")
    return _over(s[k:] - s[:-k])


def _orbit(orbit) -> np.ndarray:
    o = np.atleast_2d(np.asarray(orbit, dtype=float))
    if o.ndim != 2 or o.shape[1] != 3 or not len(o):
        raise ValueError(f"an orbit is one or more states (α, θ, ω), rows of 3; got shape {np.shape(orbit)}")
    return o


def orbit_distances(states, orbit) -> np.ndarray:
    """The distance ‖s − o‖₂ of each state (rows of `states`) from the nearest point of `orbit` (k rows)."""
    s = np.asarray(states, dtype=float).reshape(-1, 3)
    o = _orbit(orbit)
    return np.min(np.linalg.norm(s[:, None, :] - o[None, :, :], axis=2), axis=1) if len(s) else np.zeros(0)


@dataclass(frozen=True)
class Following:
    """How a run's grab states s_1 … s_N follow a period-k orbit (`follows_orbit`)."""

    follows: bool  # every state within ε of the orbit point of its phase
    within: float  # the fraction of states within ε of it
    phase: int  # the orbit point nearest s_1; state j is compared with o[(phase + j − 1) mod k]
    deviation: float  # the largest distance of a state from the orbit point of its phase (nan: no states)


def follows_orbit(states, orbit, eps: float = 1e-3) -> Following:
    """Whether the grab states `states` (s_1 … s_N, the start excluded) follow `orbit` (o_0 … o_{k−1}, in the
    order the return map visits them) within `eps`: each s_j within ε of o at its phase, the phase set by
    the point nearest s_1. A run of a single point's fixed point is k = 1."""
    if not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps must be a positive finite number, got {eps!r}")
    s = np.asarray(states, dtype=float).reshape(-1, 3)
    o = _orbit(orbit)
    if not len(s):
        return Following(False, 0.0, 0, float("nan"))
    phase = int(np.argmin(np.linalg.norm(o - s[0], axis=1)))
    ref = o[(phase + np.arange(len(s))) % len(o)]
    dev = np.linalg.norm(s - ref, axis=1)
    dev = np.where(np.isfinite(dev), dev, np.inf)
    return Following(bool(np.all(dev <= eps)), float(np.mean(dev <= eps)), phase, float(np.max(dev)))


def orbit_periodicity(states, orbit) -> float:
    """N / Σ_{j=1..N} dist(s_j, orbit) over the grab states s_1 … s_N (the start excluded): the paper's
    formula with each state's distance from the orbit in place of its step from the state before (+inf on
    the orbit; 0 without states)."""
    d = orbit_distances(states, orbit)
    if not len(d):
        return 0.0
    total = float(np.sum(d))
    return len(d) / total if total > 0 else float("inf")


def _over(steps: np.ndarray) -> float:
    """Steps per unit of state distance travelled: the paper's formula on any set of steps (+inf at 0)."""
    total = float(np.sum(np.hypot.reduce(steps, axis=1)))
    return len(steps) / total if total > 0 else float("inf")


def states_of(genome, *, body: Body, settings: Settings) -> np.ndarray:
    """s_0 (the genome's start) and the state after each grab, one row each."""
    r = simulate(genome, body=body, settings=settings)
    rows = [split(np.asarray(genome, float)).start] + [np.array([g.alpha, g.theta, g.omega]) for g in r.grabs]
    return np.vstack(rows)


def variants(genomes, *, body: Body, settings: Settings, k: int = STEADY_K) -> dict[str, np.ndarray]:
    """Each variant's periodicity of each genome (rows of `genomes`), by re-simulating them."""
    out = {v: [] for v in VARIANTS}
    for g in np.atleast_2d(np.asarray(genomes, float)):
        s = states_of(g, body=body, settings=settings)
        for v in VARIANTS:
            out[v].append(from_states(s, v, k=k))
    return {v: np.asarray(x, dtype=float) for v, x in out.items()}
