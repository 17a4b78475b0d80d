"""Body presets are frozen, validated and carry their units (docs/model.md, Body)."""

from __future__ import annotations

import dataclasses

import pytest

import brachiate
from brachiate import Body, BodyError


def test_presets_have_the_papers_numbers():
    paper, gibbon = brachiate.PRESETS["paper"], brachiate.PRESETS["gibbon"]
    assert paper.arm_length == 1.37 and gibbon.arm_length == 0.92
    for b in (paper, gibbon):
        assert b.arm_mass == 0.8 and b.arm_inertia == 0.055 and b.torso_mass == 6.0 and b.torso_length == 0.5
        assert b.arm_com == pytest.approx(0.125 * b.arm_length)
        assert b.torso_com == 0.25
        assert b.torso_inertia == pytest.approx(6.0 * 0.5**2 / 12)
        assert b.total_mass == pytest.approx(7.6)


def test_body_is_frozen_and_round_trips():
    b = Body(arm_length=1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.arm_length = 2.0  # type: ignore[misc]
    assert Body.from_dict(b.to_dict()) == b
    assert Body.units()["arm_inertia"] == "kg m^2"


@pytest.mark.parametrize(
    "kwargs, word",
    [({"arm_length": -1.0}, "arm_length"), ({"arm_mass": float("nan")}, "arm_mass"),
     ({"arm_com_fraction": 1.5}, "arm_com_fraction"), ({"gravity": "9.81"}, "gravity")],
)
def test_unphysical_bodies_are_refused_by_name(kwargs, word):
    with pytest.raises(BodyError, match=word):
        Body(**kwargs)


def test_unknown_names_are_refused():
    with pytest.raises(BodyError, match="unknown body"):
        brachiate.get_body("orangutan")
    with pytest.raises(BodyError, match="arm_lenght"):
        Body.from_dict({"arm_lenght": 1.0})


def test_settings_refuse_a_step_that_straddles_the_knots():
    with pytest.raises(brachiate.SettingsError, match="must divide"):
        brachiate.Settings(dt=7e-4)
    assert brachiate.Settings(dt=2.5e-4).steps_per_knot == 600
