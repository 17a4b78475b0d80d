"""The brachiator's physical parameters (docs/model.md, Body): presets, units, validation.

Three rigid bodies meet at one shoulder pin: two identical arms and a torso.
Every parameter is a field of a frozen dataclass with its unit beside it, is
validated when the object is made, and is saved with every result.

Presets
-------
- ``paper`` (default): the arm lengthened to 1.37 m, as the paper did because
  the gibbon's 0.92 m arm "evolved nothing good".
- ``gibbon``: Gomes' adult-gibbon arm of 0.92 m.

The paper's "centre of mass location p/L = 0.125" does not say from which end
it is measured; docs/model.md reads it as 0.125 L from the shoulder, and
``arm_com_fraction`` lets other readings be run (0.875 for 0.125 L from the
hand, 0.375 for 0.125 L off the arm's middle). The torso is a uniform rod
(the paper gives no torso inertia).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field


class BodyError(ValueError):
    """A body parameter that is not physical, or an unknown preset."""


#: The largest value of each kind of parameter: far beyond any animal or robot, and small enough that
#: the equations of motion never overflow a float (docs/evolution.md, "Settings and presets").
LENGTH_MAX = 100.0  # m
MASS_MAX = 1e4  # kg
INERTIA_MAX = 1e7  # kg m^2 (a uniform 1e4 kg rod of 100 m has 8.3e6)
GRAVITY_MAX = 100.0  # m/s^2


def _param(unit: str, doc: str, *, default: float, most: float = 1.0, positive: bool = True, fraction: bool = False):
    return field(
        default=default,
        metadata={"unit": unit, "doc": doc, "positive": positive, "fraction": fraction, "max": most},
    )


@dataclass(frozen=True)
class Body:
    """Mass and geometry of the brachiator; SI units throughout."""

    arm_length: float = _param("m", "arm length L, shoulder to hand", default=1.37, most=LENGTH_MAX)
    arm_mass: float = _param("kg", "mass of one arm", default=0.8, most=MASS_MAX)
    arm_com_fraction: float = _param(
        "1", "arm centre of mass, distance from the shoulder as a fraction of L", default=0.125, fraction=True
    )
    arm_inertia: float = _param(
        "kg m^2", "arm moment of inertia about its centre of mass", default=0.055, most=INERTIA_MAX
    )
    torso_length: float = _param("m", "torso length l, shoulder to hip", default=0.50, most=LENGTH_MAX)
    torso_mass: float = _param("kg", "torso mass", default=6.0, most=MASS_MAX)
    torso_com_fraction: float = _param(
        "1", "torso centre of mass, distance from the shoulder as a fraction of l", default=0.5, fraction=True
    )
    torso_inertia: float | None = _param(
        "kg m^2",
        "torso moment of inertia about its centre of mass (None: uniform rod, m l^2 / 12)",
        default=None,
        most=INERTIA_MAX,
    )
    gravity: float = _param("m/s^2", "gravitational acceleration, along -y", default=9.81, most=GRAVITY_MAX)

    def __post_init__(self) -> None:
        derive = self.torso_inertia is None
        for f in dataclasses.fields(self):
            if not (derive and f.name == "torso_inertia"):
                self._check(f, getattr(self, f.name))
        if derive:  # a uniform rod, from a mass and length already checked (so no overflow)
            f = next(f for f in dataclasses.fields(self) if f.name == "torso_inertia")
            inertia = self.torso_mass * self.torso_length**2 / 12.0
            self._check(f, inertia)

    def _check(self, f, value) -> None:
        """Check field `f`'s value and set it as a float; BodyError naming the field and its range."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise BodyError(f"body.{f.name} must be a number, got {value!r}")
        try:
            value = float(value)
        except OverflowError:
            raise BodyError(f"body.{f.name} is too large for a float") from None
        object.__setattr__(self, f.name, value)
        if not math.isfinite(value):
            raise BodyError(f"body.{f.name} must be finite, got {value}")
        if f.metadata["fraction"] and not 0.0 <= value <= 1.0:
            raise BodyError(f"body.{f.name} must lie in [0, 1], got {value}")
        if f.metadata["positive"] and not f.metadata["fraction"] and value <= 0.0:
            raise BodyError(f"body.{f.name} must be positive, got {value} {f.metadata['unit']}")
        if not f.metadata["fraction"] and value > f.metadata["max"]:
            raise BodyError(self._range_message(f, value))

    @staticmethod
    def _range_message(f, value: float) -> str:
        return f"body.{f.name} must lie within (0, {f.metadata['max']:g}] {f.metadata['unit']}, got {value:g}"

    # Derived quantities, named as in docs/model.md.
    @property
    def arm_com(self) -> float:
        """Distance of the arm's centre of mass from the shoulder [m]."""
        return self.arm_com_fraction * self.arm_length

    @property
    def torso_com(self) -> float:
        """Distance of the torso's centre of mass from the shoulder [m]."""
        return self.torso_com_fraction * self.torso_length

    @property
    def total_mass(self) -> float:
        """M = 2 m_arm + m_torso [kg], used by the cost of transport."""
        return 2.0 * self.arm_mass + self.torso_mass

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict) -> Body:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise BodyError(f"unknown body parameter {unknown[0]!r} (known: {', '.join(sorted(known))})")
        return cls(**values)

    @staticmethod
    def units() -> dict[str, str]:
        return {f.name: f.metadata["unit"] for f in dataclasses.fields(Body)}


PRESETS: dict[str, Body] = {
    "paper": Body(),
    "gibbon": Body(arm_length=0.92),
}


def get_body(body: str | Body) -> Body:
    """A preset by name, or the Body itself."""
    if isinstance(body, Body):
        return body
    try:
        return PRESETS[body]
    except (KeyError, TypeError):
        raise BodyError(f"unknown body {body!r} (choose from: {', '.join(PRESETS)})") from None


def preset_name(body: Body) -> str:
    """The name of the preset that `body` is, or "custom"."""
    return next((name for name, preset in PRESETS.items() if preset == body), "custom")
