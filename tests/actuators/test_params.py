"""Parameter validation: every dataclass rejects bad values with the field name and the value."""

from __future__ import annotations

import math

import pytest
from hydroarm.actuators import (
    ArmActuators,
    Chamber,
    Cylinder,
    Fluid,
    Friction,
    HingeLinkage,
    Orifice,
    ReliefValve,
    RotaryActuator,
    ServoValve,
    Supply,
)

from hydroarm.errors import HydroarmError, ParameterError

ROT = dict(lower_limit=-1.0, upper_limit=1.0)
CASES = [
    (Supply, {}, "supply_pressure", -1.0),
    (Supply, {}, "return_pressure", -2.0),
    (Supply, {}, "supply_pressure", math.nan),
    (Fluid, {}, "bulk_modulus", 0.0),
    (Fluid, {}, "density", -870.0),
    (Fluid, {}, "cavitation_band", 0.0),
    (Fluid, {}, "cavitation_pressure", -1e5),
    (Orifice, {}, "transition_pressure", 0.0),
    (ServoValve, {"flow_gain": 1e-8}, "max_command", 0.0),
    (ServoValve, {}, "flow_gain", -2.16e-8),
    (ServoValve, {"flow_gain": 1e-8}, "spool_natural_frequency", -1.0),
    (ServoValve, {"flow_gain": 1e-8}, "spool_damping", 0.0),
    (ReliefValve, {}, "gain", 0.0),
    (ReliefValve, {}, "cracking_pressure", math.inf),
    (ReliefValve, {}, "smoothing_band", -1.0),
    (Chamber, {}, "dead_volume", 0.0),
    (Chamber, {"dead_volume": 1e-4}, "external_leakage", -1e-13),
    (Friction, {"viscous": 1.0, "coulomb": 1.0}, "coulomb_velocity", 0.0),
    (Friction, {"coulomb": 1.0, "coulomb_velocity": 1.0}, "viscous", -1.0),
    (RotaryActuator, ROT, "displacement", 0.0),
    (RotaryActuator, ROT, "dead_volume_1", -1e-4),
    (RotaryActuator, ROT, "internal_leakage", -1e-13),
    (RotaryActuator, ROT, "coulomb_friction", -5.0),
    (RotaryActuator, {"lower_limit": -1.0}, "upper_limit", "2"),
    (Cylinder, {"stroke": 0.1}, "bore_area", 0.0),
    (Cylinder, {"stroke": 0.1}, "dead_volume_2", 0.0),
    (Cylinder, {}, "stroke", -0.1),
    (Cylinder, {"stroke": 0.1}, "viscous_friction", True),
    (HingeLinkage, {"d1": 0.3, "d2": 0.075}, "d0", 0.0),
    (HingeLinkage, {"d0": 0.2, "d2": 0.075}, "d1", -0.3),
]


@pytest.mark.parametrize(("cls", "fields", "name", "bad"), CASES)
def test_bad_field_raises_parameter_error_naming_field_and_value(cls, fields, name, bad):
    with pytest.raises(ParameterError) as err:
        cls(**fields, **{name: bad})
    msg = str(err.value)
    assert name in msg and repr(bad) in msg, msg
    assert isinstance(err.value, ValueError) and isinstance(err.value, HydroarmError)


@pytest.mark.parametrize(
    ("build", "words"),
    [
        (lambda: Supply(supply_pressure=1e5, return_pressure=2e5), ["return_pressure", "200000.0"]),
        (lambda: RotaryActuator(lower_limit=1.0, upper_limit=0.5), ["lower_limit", "0.5"]),
        (lambda: RotaryActuator(lower_limit=-4.0, upper_limit=4.0), ["2π", "8.0"]),
        (lambda: Cylinder(stroke=0.1, bore_area=1e-3, annulus_area=2e-3), ["annulus_area", "0.002"]),
        (lambda: HingeLinkage(d0=0.5, d1=0.3, d2=0.075), ["d0", "0.5"]),
        (lambda: HingeLinkage(d0=0.1, d1=0.3, d2=0.075), ["d0", "0.1"]),
        (lambda: Cylinder.from_diameters(0.02, 0.03, stroke=0.1), ["rod_diameter", "0.03"]),
        (lambda: Orifice().replace(transition=1.0), ["transition", "transition_pressure"]),
    ],
)
def test_inconsistent_fields_raise_with_values(build, words):
    with pytest.raises(ParameterError) as err:
        build()
    for w in words:
        assert w in str(err.value), str(err.value)


def test_arm_actuators_cross_checks():
    acts = ArmActuators.paper()
    with pytest.raises(ParameterError, match="stroke"):
        acts.replace(joint_3__stroke=0.5)
    with pytest.raises(ParameterError, match="all be static or all dynamic"):
        acts.replace(valve_1__spool_natural_frequency=500.0)
    with pytest.raises(ParameterError, match="joint_3 must be a Cylinder"):
        acts.replace(joint_3=acts.joint_1)
    with pytest.raises(ParameterError, match="xi_floor_pressure"):
        acts.replace(xi_floor_pressure=0.0)


def test_valid_values_are_coerced_to_float():
    s = Supply(supply_pressure=10_000_000, return_pressure=200_000)
    assert isinstance(s.supply_pressure, float) and s == Supply()
    assert Cylinder.from_diameters(0.0442, 0.025, stroke=0.14).bore_area == pytest.approx(
        math.pi * 0.0442**2 / 4, rel=1e-15
    )
