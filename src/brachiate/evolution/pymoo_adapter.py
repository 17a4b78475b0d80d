"""Every contact with pymoo beyond its public `Problem`: driving an algorithm one generation at a time, and
taking it up again from a checkpoint.

pymoo has no public way to restore an algorithm from its population (its own
checkpoints are pickles of the whole object, which break across versions and
machines: docs/evolution.md, "Randomness, determinism, resume"). Restoring
sets a few attributes of pymoo's `Algorithm` by hand (`pop`, `is_initialized`,
`n_iter`, `evaluator.n_eval`, each individual's `evaluated`, and those the
caller names, such as MOEA/D's `ideal`); they are set here and nowhere else,
for the pymoo versions in `SUPPORTED` (the bound in pyproject.toml). Another
pymoo is refused with a message, rather than left to resume runs silently
differently.
"""

from __future__ import annotations

from importlib import metadata

import numpy as np

#: The pymoo releases whose internals this module was written and tested against: [low, high).
SUPPORTED = ((0, 6, 2), (0, 7))


def _version(text: str) -> tuple[int, ...]:
    return tuple(int(p) for p in text.split(".")[:3] if p.isdigit())


def check_version() -> None:
    """RuntimeError unless the installed pymoo is within `SUPPORTED`."""
    v = metadata.version("pymoo")
    low, high = SUPPORTED
    if not (low <= _version(v) < high):
        raise RuntimeError(
            f"brachiate drives pymoo {'.'.join(map(str, low))} to <{'.'.join(map(str, high))}, found pymoo {v}: "
            "its resume sets pymoo internals (brachiate/evolution/pymoo_adapter.py); install a supported pymoo"
        )


def setup(algorithm, problem):
    """`algorithm` set up on `problem` to run generation by generation, with no termination of its own."""
    check_version()
    algorithm.setup(problem, termination=("n_gen", 1 << 30), seed=0, verbose=False)
    return algorithm


def step(algorithm, problem, rng: np.random.Generator, generation: int) -> None:
    """One generation: ask for offspring (drawing from `rng`), evaluate them, tell the algorithm."""
    algorithm.random_state = rng
    off = algorithm.infill()
    off.set("born", np.full(len(off), generation, dtype=np.int64))
    algorithm.evaluator.eval(problem, off, algorithm=algorithm)
    algorithm.advance(infills=off)


def restore(algorithm, problem, *, X: np.ndarray, F: np.ndarray, attributes: dict[str, np.ndarray],
            measures: tuple[str, ...], generation: int, evaluations: int,
            algorithm_attributes: dict | None = None) -> None:
    """Make `algorithm` (set up, not yet run) be as it was after `generation`, with population X, F.

    `attributes` are set on each individual (the measures among them, by name
    in `measures`, count as evaluated: pymoo will not evaluate them again);
    `algorithm_attributes` on the algorithm itself (MOEA/D's ``ideal``).
    """
    from pymoo.core.population import Population

    check_version()
    pop = Population.new(X=X)
    pop.set("F", F)
    for name, values in attributes.items():
        pop.set(name, values)
    evaluated = {"F", "G", "H", *measures}
    pop.apply(lambda ind: ind.evaluated.update(evaluated))
    algorithm.pop = pop
    algorithm.is_initialized = True
    algorithm.n_iter = generation + 1
    algorithm.evaluator.n_eval = evaluations
    for name, value in (algorithm_attributes or {}).items():
        setattr(algorithm, name, value)


_AGE2_CACHED = False


def agemoea2():
    """pymoo's `AGEMOEA2` class, its numba functions (and those of AGE-MOEA, which it calls) cached on disk.

    pymoo compiles them with numba's default, no cache, so every process that ran AGE-MOEA-II (every run, and
    every resume of one) compiled them again; cached, a process loads them (what that saves: docs/speed.md,
    "Why the code is shaped as it is"). Where no cache folder is writable they are compiled as before.
    """
    global _AGE2_CACHED
    from pymoo.algorithms.moo import age, age2

    if not _AGE2_CACHED:
        jitted = [getattr(m, name) for m in (age, age2, age.AGEMOEASurvival, age2.AGEMOEA2Survival)
                  for name in dir(m) if hasattr(getattr(m, name, None), "enable_caching")]
        for f in {id(f): f for f in jitted}.values():  # AGE-MOEA-II's survival calls AGE-MOEA's too
            try:
                f.enable_caching()
            except RuntimeError:  # numba finds no writable cache folder
                pass
        _AGE2_CACHED = True
    return age2.AGEMOEA2
