"""The step-robustness check: re-simulate genomes at a finer step and say which keep their result.

A strong optimiser exploits the integrator: a genome can complete 60 swings
at dt = 2 ms only because the step happens to carry it past an inversion that
a finer step resolves. Such a genome is a brachiator of the discretisation,
not of the model (docs/optimisers.md, Reference fronts). `confirm` is used by
``evolve --confirm-dt`` (the run's final population, evolution/run.py) and by
the reference fronts (`brachiate.analysis.fronts`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..body import Body
from ..simulation import Settings, evaluate

#: Relative agreement of the distance at dt and at dt / factor that `confirm` asks for.
CONFIRM_RTOL = 1e-6
#: The step divisor of `confirm`: dt / 4 = 0.5 ms divides the knot spacing 0.15 s and the swing limit 2 s.
CONFIRM_FACTOR = 4


def finer(settings: Settings | None, factor: int = CONFIRM_FACTOR) -> Settings:
    """The same settings at dt / factor."""
    s = settings or Settings()
    if isinstance(factor, bool) or not isinstance(factor, int) or factor < 2:
        raise ValueError(f"factor must be an integer >= 2, got {factor!r}")
    return dataclasses.replace(s, dt=s.dt / factor)


def confirm(
    X,
    body: str | Body = "paper",
    settings: Settings | None = None,
    factor: int = CONFIRM_FACTOR,
    *,
    measures: dict[str, np.ndarray] | None = None,
    rtol: float = CONFIRM_RTOL,
) -> dict[str, np.ndarray]:
    """Re-simulate every row of X at dt / factor: does it keep its swings, its stop reason and its distance?

    `measures` are the rows' results at `settings` (simulated here when not
    given). Returns arrays of length N: ``confirmed`` (the same number of
    swings, the same stop reason and |D_fine − D| <= rtol · max(D, D_fine);
    two zero distances agree), and the fine run's ``confirm_dt``,
    ``confirm_distance``, ``confirm_swings``, ``confirm_stop_reason`` and
    ``confirm_distance_rel`` (the relative difference, 0 where both are 0).
    """
    s = settings or Settings()
    fine = finer(s, factor)
    X = np.asarray(X, dtype=float)
    coarse = measures if measures is not None else evaluate(X, body=body, settings=s)
    m = evaluate(X, body=body, settings=fine)
    d0 = np.asarray(coarse["distance"], float)
    d1 = m["distance"]
    scale = np.maximum(np.abs(d0), np.abs(d1))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(scale > 0, np.abs(d1 - d0) / scale, 0.0)
    same = (np.asarray(coarse["swings"]) == m["swings"]) & (
        np.asarray(coarse["stop_reason"], dtype=object) == m["stop_reason"]
    )
    return {
        "confirm_dt": np.full(len(X), fine.dt),
        "confirm_distance": d1,
        "confirm_swings": m["swings"],
        "confirm_stop_reason": m["stop_reason"],
        "confirm_distance_rel": rel,
        "confirmed": same & (rel <= rtol),
    }
