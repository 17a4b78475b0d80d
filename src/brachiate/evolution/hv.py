"""The one hypervolume: of (distance, efficiency) points mapped into the unit square, both maximised.

`hypervolume(points)` is the area the points dominate from the reference
point (0, 0), computed by moocore; points on an axis (a brachiator that goes
nowhere, or spends energy for nothing) add nothing, nor do dominated ones.
It knows nothing of metres or m/J: a normalisation maps the measures into
the square first, and there are two, each named for what it is:

- `capped`: D / ceiling and min(η, cap) / cap, +inf -> 1. The run tables'
  ``hypervolume`` (docs/evolution.md, Hypervolume), with the cap
  ``[hypervolume] efficiency_cap`` (1 m/J); it saturates, every efficiency
  above the cap counting the same.
- `normalise`: D / ceiling and η / (η + η0), +inf -> 1, η0 = 1 m/J. The
  normalisation no front saturates (`brachiate.analysis.indicators`
  says why this map), of the run tables' ``hypervolume_u``, the reference
  fronts' indicators and the objectives of the algorithms that normalise
  (`problem.normalise`, re-exported here).

The ceiling is 2 L × max_swings (164.4 m for the paper body), which no
brachiator reaches. The two normalisations give hypervolumes that are not
comparable with each other.
"""

from __future__ import annotations

import moocore
import numpy as np

from .problem import ETA0, normalise

__all__ = ["ETA0", "capped", "hypervolume", "normalise"]


def hypervolume(points) -> float:
    """The area dominated by `points` ((N, 2) rows in the unit square, both coordinates maximised) from the
    reference point (0, 0): moocore's hypervolume. 0 for no points; a point with a coordinate <= 0 (on an
    axis) adds nothing and is left out, as is one with a NaN coordinate (its area is no number)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    p = p[(p[:, 0] > 0) & (p[:, 1] > 0)]
    if not len(p):
        return 0.0
    return float(moocore.hypervolume(p, ref=[0.0, 0.0], maximise=[True, True]))


def capped(distance, efficiency, *, ceiling: float, cap: float) -> np.ndarray:
    """(N, 2) points (D / ceiling, min(η, cap) / cap): the run tables' capped normalisation, +inf -> 1.

    `ceiling` [m] is the model's distance ceiling, `cap` [m/J] the efficiency counted in full.
    """
    d = np.asarray(distance, dtype=float).reshape(-1)
    e = np.asarray(efficiency, dtype=float).reshape(-1)
    if d.shape != e.shape:
        raise ValueError(f"distance and efficiency must have the same length, got {d.size} and {e.size}")
    return np.column_stack([d / ceiling, np.minimum(e, cap) / cap])
