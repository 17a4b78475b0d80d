"""Quality indicators of (distance, efficiency) fronts, both maximised (docs/optimisers.md, Reference fronts).

Every indicator is computed by moocore (the hypervolume through `brachiate.evolution.hv`,
IGD+, additive ε, the empirical attainment function) on the points mapped into the unit square by
`normalise`; this module only chooses that map and handles what a library
should not be asked: +inf efficiency, empty fronts, invalid values.

**The normalisation.** Distance D is divided by the model's ceiling,
2 L × max_swings (164.4 m for the paper body, 110.4 m for the gibbon arm):
no brachiator can reach it (a swing spans at most 2 L), so the axis is never
saturated, and a distance beyond it is refused as a sign of the wrong body's
ceiling. Efficiency η is mapped by

    u(η) = η / (η + η0),   η0 = 1 m/J,

a strictly increasing map of [0, +inf] onto [0, 1] with u(0) = 0, u(η0) = 1/2
and u(+inf) = 1 (a brachiator that moves at no motor energy, docs/model.md,
Measures), so +inf needs no stand-in value. Why this map and not the run
tables' cap at 1 m/J (docs/evolution.md, Hypervolume) or a plain logarithm:

- the cap saturates: fronts now reach 3-5 m/J at 160 m and more, and every
  efficiency above 1 m/J counted the same, so the cap could not tell a 1 m/J
  front from a 5 m/J one. Here 1, 2, 5 and 10 m/J map to 0.5, 0.67, 0.83 and
  0.91: every improvement still counts, however large η becomes;
- u is the logistic function of ln(η/η0): around η0 it is a log scale
  (η0·k and η0/k map symmetrically to k/(k+1) and 1/(k+1)), so a factor of
  efficiency counts alike whether at 0.3 or 3 m/J, as a log scale would,
  yet it needs neither a floor for η = 0 (ln 0 = −inf) nor a cap for +inf;
- η0 = 1 m/J sits in the geometric middle of the efficiencies that matter,
  the paper's 0.26 m/J showcase and the ~5 m/J fronts (√(0.2 × 5) = 1), where
  the map is most sensitive.

Both maps are strictly increasing, so dominance is the same before and after
normalising, and the indicators stay Pareto-compliant on the original
(D, η). The hypervolume's reference point is (0, 0): a brachiator that goes
nowhere, or spends energy for nothing, adds no area. The hypervolume of the
run tables (`hypervolume` in generations.parquet) keeps its own, capped
normalisation; the two are not comparable.
"""

from __future__ import annotations

from collections.abc import Sequence

import moocore
import numpy as np

from ..body import Body, get_body
from ..evolution import hv
from ..evolution.problem import ETA0  # η0 [m/J]: the efficiency mapped to 1/2 (the module's docstring says why 1 m/J)
from ..evolution.problem import normalise as _unit_square
from ..simulation import Settings

#: A distance may exceed the ceiling by this much relative (rounding of the sum of 60 spans), no more.
CEILING_SLACK = 1e-9

_MAX = [True, True]


def distance_ceiling(body: str | Body = "paper", settings: Settings | None = None) -> float:
    """The model's distance ceiling [m]: 2 L × max_swings (164.4 m for the paper body at 60 swings)."""
    b = get_body(body)
    s = settings or Settings()
    return 2.0 * b.arm_length * s.max_swings


def _measures(distance, efficiency, ceiling: float) -> tuple[np.ndarray, np.ndarray]:
    d = np.asarray(distance, dtype=float).reshape(-1)
    e = np.asarray(efficiency, dtype=float).reshape(-1)
    if d.shape != e.shape:
        raise ValueError(f"distance and efficiency must have the same length, got {d.size} and {e.size}")
    if not (isinstance(ceiling, (int, float, np.floating)) and np.isfinite(ceiling) and ceiling > 0):
        raise ValueError(f"the distance ceiling must be a positive finite number [m], got {ceiling!r}")
    if np.isnan(d).any() or np.isnan(e).any():
        raise ValueError("distance and efficiency must not be NaN")
    if (d < 0).any() or not np.isfinite(d).all():
        raise ValueError("distance must be finite and >= 0 [m]")
    if (e < 0).any():
        raise ValueError("efficiency must be >= 0 [m/J] (+inf is allowed)")
    if (d > ceiling * (1 + CEILING_SLACK)).any():
        raise ValueError(
            f"a distance of {d.max():.6g} m exceeds the ceiling {ceiling:.6g} m: is it the ceiling of another body?"
        )
    return d, e


def normalise(distance, efficiency, ceiling: float, *, eta0: float = ETA0) -> np.ndarray:
    """(N, 2) points in [0, 1]²: (D / ceiling, η / (η + η0)), +inf efficiency -> 1 (see the module's docstring)."""
    if not (np.isfinite(eta0) and eta0 > 0):
        raise ValueError(f"eta0 must be a positive finite efficiency [m/J], got {eta0!r}")
    d, e = _measures(distance, efficiency, ceiling)
    p = _unit_square(d, e, ceiling, eta0=eta0)  # the one map, which the hypervolume algorithms' objectives use
    p[:, 0] = np.minimum(p[:, 0], 1.0)  # within CEILING_SLACK of the ceiling: on it
    return p


def denormalise(points, ceiling: float, *, eta0: float = ETA0) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of `normalise`: (distance [m], efficiency [m/J]) of (N, 2) normalised points (1 -> +inf)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    u = p[:, 1]
    with np.errstate(divide="ignore"):
        e = np.where(u >= 1.0, np.inf, eta0 * u / (1.0 - u))
    return p[:, 0] * ceiling, e


def hypervolume(distance, efficiency, ceiling: float, *, eta0: float = ETA0) -> float:
    """Area dominated by the points in the normalised square, from the reference point (0, 0); 0 for no points.

    The one hypervolume (`brachiate.evolution.hv`, moocore) of the checked, normalised points; dominated points
    and points on an axis add nothing.
    """
    return hv.hypervolume(normalise(distance, efficiency, ceiling, eta0=eta0))


def _against(distance, efficiency, ref_distance, ref_efficiency, ceiling, eta0):
    a = normalise(distance, efficiency, ceiling, eta0=eta0)
    r = normalise(ref_distance, ref_efficiency, ceiling, eta0=eta0)
    if not len(r):
        raise ValueError("the reference front is empty: there is nothing to measure against")
    return a, r


def igd_plus(distance, efficiency, ref_distance, ref_efficiency, ceiling: float, *, eta0: float = ETA0) -> float:
    """IGD+ of the points against a reference front, in the normalised square (moocore.igd_plus).

    The mean over the reference points of the distance to the nearest point,
    counting only where the point falls short (Pareto-compliant, Ishibuchi et
    al. 2015). 0 when the points weakly dominate the reference front; +inf
    for no points (nothing approximates it); a reference front that is empty
    is an error.
    """
    a, r = _against(distance, efficiency, ref_distance, ref_efficiency, ceiling, eta0)
    if not len(a):
        return float("inf")
    return float(moocore.igd_plus(a, ref=r, maximise=_MAX))


def epsilon(distance, efficiency, ref_distance, ref_efficiency, ceiling: float, *, eta0: float = ETA0) -> float:
    """Additive ε of the points against a reference front, in the normalised square (moocore.epsilon_additive).

    The smallest ε such that every reference point is weakly dominated by
    some point moved up by ε in both coordinates: > 0 where the points fall
    short, <= 0 where they weakly dominate the reference front; +inf for no
    points; a reference front that is empty is an error.
    """
    a, r = _against(distance, efficiency, ref_distance, ref_efficiency, ceiling, eta0)
    if not len(a):
        return float("inf")
    return float(moocore.epsilon_additive(a, ref=r, maximise=_MAX))


def attainment_surfaces(
    fronts: Sequence[tuple[Sequence[float], Sequence[float]]],
    ceiling: float,
    *,
    eta0: float = ETA0,
    normalised: bool = False,
) -> dict[int, np.ndarray]:
    """The empirical attainment surfaces of several runs' fronts (moocore.eaf), for a figure.

    `fronts` holds one (distances, efficiencies) pair per run. Returns, for
    every k = 1 … n (n = the number of runs, empty ones included), the
    (M, 2) points of the k-th attainment surface, sorted by distance: the
    boundary of what at least k of the n runs attained (k = 1 the best
    anyone reached, k = n what every run reached; k/n is the attainment
    level). Surfaces that no point attains are empty (0, 2) arrays. The points
    are in (D [m], η [m/J]) with +inf for the normalised 1, or with
    ``normalised=True`` in the normalised square (where +inf is 1 and the
    surfaces can be drawn on linear axes); `staircase` gives the line to draw.
    """
    n = len(fronts)
    out = {k: np.zeros((0, 2)) for k in range(1, n + 1)}
    pts, sets = [], []
    for i, (d, e) in enumerate(fronts):
        p = normalise(d, e, ceiling, eta0=eta0)
        p = p[(p[:, 0] > 0) & (p[:, 1] > 0)]  # on an axis: attains nothing beyond the reference point
        if len(p):
            pts.append(p)
            sets.append(np.full(len(p), i + 1))
    if pts:
        m = len(pts)  # moocore counts the non-empty sets only; its levels are 100 k / m
        levels = moocore.eaf(-np.vstack(pts), np.concatenate(sets))  # moocore minimises
        k_of = np.rint(levels[:, 2] * m / 100.0).astype(int)
        for k in range(1, m + 1):
            p = -levels[k_of == k, :2]
            p = p[np.lexsort((-p[:, 1], p[:, 0]))]
            if not normalised:
                d, e = denormalise(p, ceiling, eta0=eta0)
                p = np.column_stack([d, e])
            out[k] = p
    return out


def staircase(distance, efficiency) -> tuple[np.ndarray, np.ndarray]:
    """The (x, y) line bounding what non-dominated maximised points attain: from the y axis to the x axis.

    Given points sorted or not, returns the staircase (0, y1) -> (x1, y1) ->
    (x1, y2) -> (x2, y2) -> … -> (xn, 0) over the non-dominated ones, x
    ascending; empty arrays for no points. Infinite y is kept (the caller
    clips it to its axis).
    """
    x = np.asarray(distance, dtype=float).reshape(-1)
    y = np.asarray(efficiency, dtype=float).reshape(-1)
    if not x.size:
        return np.zeros(0), np.zeros(0)
    keep = moocore.is_nondominated(np.column_stack([x, np.where(np.isposinf(y), np.finfo(float).max, y)]),
                                   maximise=_MAX)
    x, y = x[keep], y[keep]
    order = np.lexsort((-y, x))
    x, y = x[order], y[order]
    xs = np.concatenate([[0.0], np.repeat(x, 2)])
    ys = np.concatenate([np.repeat(y, 2), [0.0]])
    return xs, ys
