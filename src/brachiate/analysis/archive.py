"""Everything a run or a search simulated, and the part of it that holds at a finer step.

- `Recorder`: an evaluator for `brachiate.evolve` (``evaluator=``) that keeps every genome simulated and
  its measures, so that a run is measured by its whole archive, not only by its last population.
- `confirm_front`: the non-dominated (D, η) members of an archive, re-simulated at dt/4
  (`brachiate.evolution.confirm.confirm`) until every member holds; a member that does not is removed and
  the ones it hid are confirmed in turn.
- `Archive`: an archive that grows as a search runs, kept to its first few Pareto layers, whose front is
  confirmed with `confirm_front` (the searches of the reference fronts, studies/fronts).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import moocore
import numpy as np

from ..evolution.confirm import confirm
from ..evolution.problem import MEASURES
from ..simulation import evaluate
from .fronts import nondominated


class Recorder:
    """An evaluator for `brachiate.evolve` that keeps every genome simulated and its measures (the archive)."""

    def __init__(self) -> None:
        self.X: list[np.ndarray] = []
        self.m: list[dict] = []

    def __call__(self, X, *, body, settings):
        m = evaluate(X, body=body, settings=settings)
        self.X.append(np.array(X, dtype=float))
        self.m.append({k: np.asarray(v) for k, v in m.items()})  # every measure (a front part keeps them all)
        return m

    def archive(self) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Every distinct genome simulated, with its measures (one row per genome, in the order first seen)."""
        X = np.vstack(self.X)
        m = {k: np.concatenate([p[k] for p in self.m]) for k in self.m[0]}
        _, first = np.unique(X, axis=0, return_index=True)
        first.sort()
        return X[first], {k: v[first] for k, v in m.items()}


def confirm_front(X, m: dict, body, settings, *, held: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, dict[int, dict]]:
    """Confirm the non-dominated rows of (X, m) at dt/4 until every one holds.

    `held` marks rows confirmed before (not simulated again). Returns the indices of the confirmed front,
    the indices of the rows that failed, and each row checked here with its confirm columns (the dict of
    `brachiate.evolution.confirm.confirm`, one value each).
    """
    d, e = np.asarray(m["distance"]), np.asarray(m["efficiency"])
    ok = np.ones(len(d), dtype=bool)
    checked = np.zeros(len(d), dtype=bool) if held is None else np.asarray(held, dtype=bool).copy()
    fine: dict[int, dict] = {}
    while True:
        idx = np.flatnonzero(ok)
        front = idx[nondominated(d[idx], e[idx])]
        new = front[~checked[front]]
        if not new.size:
            return front, np.flatnonzero(~ok), fine
        c = confirm(X[new], body, settings, measures={k: np.asarray(v)[new] for k, v in m.items()})
        for j, i in enumerate(new):
            fine[int(i)] = {k: v[j] for k, v in c.items()}
        checked[new] = True
        ok[new[~c["confirmed"]]] = False


@dataclass
class Archive:
    """Everything worth keeping of what was simulated: the first few Pareto layers, in insertion order."""

    X: np.ndarray = field(default_factory=lambda: np.zeros((0, 25)))
    m: dict = field(default_factory=lambda: {k: np.zeros(0, dtype=object if k == "stop_reason" else float)
                                             for k in MEASURES})
    method: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=object))
    confirmed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    fine: dict = field(default_factory=dict)  # row's genome bytes -> its confirm columns
    keep_layers: int = 4

    def add(self, X, m, tag: str) -> None:
        keep = m["distance"] > 0  # a brachiator that goes nowhere is on no front worth keeping
        if not keep.any():
            return
        self.X = np.vstack([self.X, X[keep]])
        for k in MEASURES:
            self.m[k] = np.concatenate([self.m[k], np.asarray(m[k])[keep]])
        self.method = np.concatenate([self.method, np.full(int(keep.sum()), tag, dtype=object)])
        self.confirmed = np.concatenate([self.confirmed, np.zeros(int(keep.sum()), dtype=bool)])

    def _take(self, rows: np.ndarray) -> None:
        self.X = self.X[rows]
        self.m = {k: v[rows] for k, v in self.m.items()}
        self.method = self.method[rows]
        self.confirmed = self.confirmed[rows]

    def prune(self) -> None:
        """Keep the first `keep_layers` Pareto layers (a dominated row can only matter if a better one is rejected)."""
        if len(self.X) < 4000:
            return
        e_rank = np.unique(self.m["efficiency"], return_inverse=True)[1].astype(float)
        layer = moocore.pareto_rank(np.column_stack([self.m["distance"], e_rank]), maximise=[True, True])
        self._take(np.flatnonzero(layer < self.keep_layers))

    def front(self) -> np.ndarray:
        return np.flatnonzero(nondominated(self.m["distance"], self.m["efficiency"]))

    def confirm_front(self, body, settings) -> int:
        """Confirm the front at dt/4 until every member holds (`confirm_front`); remove the rejects; return
        how many."""
        _, bad, fine = confirm_front(self.X, self.m, body, settings, held=self.confirmed)
        for i, c in fine.items():
            self.fine[self.X[i].tobytes()] = c
            self.confirmed[i] = bool(c["confirmed"])
        self._take(np.setdiff1d(np.arange(len(self.X)), bad))
        return int(bad.size)

    def confirmed_front(self) -> dict:
        """The confirmed front, by distance: its genomes, measures, confirm columns and methods (what
        `brachiate.analysis.fronts.write_front` stores); call `confirm_front` first."""
        f = self.front()
        f = f[np.lexsort((f, self.m["distance"][f]))]
        fine = [self.fine[self.X[i].tobytes()] for i in f]
        return {"X": self.X[f], "measures": {k: v[f] for k, v in self.m.items()},
                "confirmed": {k: np.array([c[k] for c in fine]) for k in fine[0]}, "method": self.method[f]}
