"""The genome's encoding, its search bounds and the smooth random first curves (docs/model.md, Genome and Evolution).

A genome is 25 numbers: the initial state (α0, θ0, ω0) and 11 torque values
for each motor (A0…A10, B0…B10) at t = 0, 0.15, …, 1.5 s of every swing.

`GenomeBounds` are the *search* bounds: the first population is drawn inside
them and the variation operators keep children inside them. Simulating a given
genome uses its values as they are (docs/model.md, Motors).

The first population follows the paper's "thrown ball in turbulent wind": each
torque curve starts at a uniform random value, moves with a random slope, and
the slope changes by a small random amount at every next knot; a value that
would leave ±τmax is held at the bound and the slope turned back (a reflecting
wall, so curves do not stick to the bound for the rest of the swing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import NamedTuple

import numpy as np

# The layout (its gene groups, their names and offsets) is declared once, in the dynamics, whose kernels read it.
from .dynamics import GENE_GROUPS, GENE_NAMES, GENOME_SIZE
from .dynamics import N_KNOTS as KNOTS  # torque values per motor, defined once: in the dynamics


class GenomeParts(NamedTuple):
    """A genome's gene groups (dynamics.GENE_GROUPS), in genome order: concatenated, they are the genome."""

    start: np.ndarray  #: the first swing's (α0, θ0, ω0) [rad, rad, rad/s]
    knots_a: np.ndarray  #: motor A's torque at its N_KNOTS knots [N m]
    knots_b: np.ndarray  #: motor B's [N m]


def _group_slices() -> dict[str, slice]:
    slices, at = {}, 0
    for name, genes in GENE_GROUPS:
        slices[name] = slice(at, at + len(genes))
        at += len(genes)
    return slices


#: Where each gene group lies in a genome, by group name; TORQUES is both motors' knots, A's then B's.
GROUP_SLICES: dict[str, slice] = _group_slices()
assert tuple(GROUP_SLICES) == GenomeParts._fields, "GenomeParts names the groups of dynamics.GENE_GROUPS in order"
TORQUES = slice(GROUP_SLICES["knots_a"].start, GROUP_SLICES["knots_b"].stop)


def _genomes(genome) -> np.ndarray:
    g = np.asarray(genome)
    if g.ndim == 0 or g.shape[-1] != GENOME_SIZE:
        raise ValueError(f"a genome has {GENOME_SIZE} genes ({', '.join(GENE_NAMES[:4])}, …), got shape {g.shape}")
    return g


def split(genome) -> GenomeParts:
    """The gene groups of a genome (or of every row of an (n, GENOME_SIZE) array), as views of it."""
    g = _genomes(genome)
    return GenomeParts(*(g[..., s] for s in GROUP_SLICES.values()))


def torques(genome) -> np.ndarray:
    """Both motors' knots, A's then B's (2 N_KNOTS numbers, the form `return_map` takes), a view."""
    return _genomes(genome)[..., TORQUES]


class BoundsError(ValueError):
    """Genome bounds that are empty, reversed, not finite or out of their range."""


#: The ranges the search bounds must lie in (docs/evolution.md, "Settings and presets"): every torso
#: angle is within one turn either way, and beyond these the bound widths, the mutation steps and the
#: energies overflow a float.
STATE_RANGE = {"theta0": 2 * math.pi, "omega0": 100.0}  # |bound| at most: rad, rad/s
TORQUE_MAX = 1000.0  # N m
WALK_MAX = 10.0  # walk_slope and walk_turbulence, in torque_max per knot


def _f(default, unit: str, doc: str):
    return field(default=default, metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True)
class GenomeBounds:
    """Where the first population is drawn and where variation keeps children.

    Defaults: the initial-state bounds of docs/model.md (Genome), and ±1 N·m torques, at
    which about half of a random first generation reaches a positive distance
    (measured: docs/evolution.md, "The first generation"), as in the paper.
    """

    alpha0: tuple[float, float] = _f((0.05, 1.55), "rad", "half-angle between the arms at t = 0")
    theta0: tuple[float, float] = _f((-0.5, 0.5), "rad", "torso angle at t = 0")
    omega0: tuple[float, float] = _f((-2.0, 2.0), "rad/s", "torso angular velocity at t = 0")
    torque_max: float = _f(1.0, "N m", "every torque value lies within ±torque_max")
    walk_slope: float = _f(
        0.3, "1", "first slope of a random torque curve: uniform within ±walk_slope·torque_max per knot"
    )
    walk_turbulence: float = _f(
        0.1, "1", "change of the slope at every knot: uniform within ±walk_turbulence·torque_max per knot"
    )

    def __post_init__(self) -> None:
        for name in ("alpha0", "theta0", "omega0"):
            lo_hi = getattr(self, name)
            if not isinstance(lo_hi, (tuple, list)) or len(lo_hi) != 2:
                raise BoundsError(f"{name} must be a pair [low, high], got {lo_hi!r}")
            lo, hi = lo_hi
            for v in (lo, hi):
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
                    raise BoundsError(f"{name} bounds must be finite numbers, got {lo_hi!r}")
            if not lo <= hi:
                raise BoundsError(f"{name} bounds must be [low, high] with low <= high, got {list(lo_hi)}")
            most = STATE_RANGE.get(name)
            if most is not None and not -most <= lo <= hi <= most:
                unit = "rad" if name == "theta0" else "rad/s"
                raise BoundsError(f"{name} bounds must lie within [{-most:.6g}, {most:.6g}] {unit}, got {list(lo_hi)}")
            object.__setattr__(self, name, (float(lo), float(hi)))
        for name, most in (("torque_max", TORQUE_MAX), ("walk_slope", WALK_MAX), ("walk_turbulence", WALK_MAX)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v) or v < 0:
                raise BoundsError(f"{name} must be a finite number >= 0, got {v!r}")
            if v > most:
                unit = "N m" if name == "torque_max" else "(torque_max per knot)"
                raise BoundsError(f"{name} must lie within [0, {most:g}] {unit}, got {v:g}")
            object.__setattr__(self, name, float(v))
        if self.alpha0[0] <= 0.0 or self.alpha0[1] >= math.pi / 2:
            raise BoundsError(
                f"alpha0 bounds must lie inside (0, π/2) rad (the free hand starts below the ceiling), "
                f"got {list(self.alpha0)}"
            )

    @property
    def lower(self) -> np.ndarray:
        """The 25 lower bounds, in genome order."""
        t = self.torque_max
        return np.array([self.alpha0[0], self.theta0[0], self.omega0[0]] + [-t] * (2 * KNOTS))

    @property
    def upper(self) -> np.ndarray:
        """The 25 upper bounds, in genome order."""
        t = self.torque_max
        return np.array([self.alpha0[1], self.theta0[1], self.omega0[1]] + [t] * (2 * KNOTS))

    def to_dict(self) -> dict:
        return {f.name: (list(v) if isinstance((v := getattr(self, f.name)), tuple) else v) for f in fields(self)}


def _finite(v) -> bool:
    """A finite float, or an int small enough to be one."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


def random_torque_curves(rng: np.random.Generator, n: int, bounds: GenomeBounds) -> np.ndarray:
    """`n` smooth random torque curves of 11 knots each, within ±torque_max: shape (n, 11)."""
    t = bounds.torque_max
    curves = np.empty((n, KNOTS))
    value = rng.uniform(-t, t, size=n)
    slope = rng.uniform(-bounds.walk_slope * t, bounds.walk_slope * t, size=n)
    curves[:, 0] = value
    for k in range(1, KNOTS):
        slope = slope + rng.uniform(-bounds.walk_turbulence * t, bounds.walk_turbulence * t, size=n)
        value = value + slope
        over = np.abs(value) > t
        value = np.clip(value, -t, t)
        slope = np.where(over, -slope, slope)
        curves[:, k] = value
    return curves


def random_population(rng: np.random.Generator, n: int, bounds: GenomeBounds) -> np.ndarray:
    """The paper's first population: initial states uniform in their bounds, smooth random torques.

    Returns an (n, 25) array. The draws are made in a fixed order (states,
    then motor A's curves, then motor B's) so a seed gives the same
    population on every machine.
    """
    lo, hi = split(bounds.lower).start, split(bounds.upper).start
    states = lo + (hi - lo) * rng.random((n, lo.shape[0]))
    a = random_torque_curves(rng, n, bounds)
    b = random_torque_curves(rng, n, bounds)
    return np.hstack([states, a, b])
