"""Parameter names, bounds and the machine they give."""

from __future__ import annotations

import pytest
from hydroarm.actuators.hydraulics import load_hydraulics
from hydroarm.urdf import hydraulics_path

from hydroarm.errors import ScenarioError
from hydroarm.identify.params import apply_params, expand_names, parse_params


@pytest.fixture(scope="module")
def paper():
    return load_hydraulics(hydraulics_path())


def test_groups_expand_per_joint_without_repeats():
    assert expand_names("flow_gain, joint2.flow_gain,bulk_modulus,payload") == [
        "joint1.flow_gain", "joint2.flow_gain", "joint3.flow_gain", "fluid.bulk_modulus", "payload_kg"]


def test_nominal_units_and_default_bounds(paper):
    specs = {s.name: s for s in parse_params("joint3.viscous_friction,joint1.dead_volume_2,bulk_modulus,"
                                             "joint2.external_leakage_1,payload", paper, 0.0)}
    v = specs["joint3.viscous_friction"]
    assert (v.nominal, v.unit, v.lower, v.upper) == (paper.joint3.viscous_friction, "N·s/m", 0.0,
                                                     10 * paper.joint3.viscous_friction)
    dv = specs["joint1.dead_volume_2"]
    assert dv.unit == "m³" and dv.lower == pytest.approx(paper.joint1.dead_volume_2 / 10)
    assert specs["fluid.bulk_modulus"].nominal == paper.fluid.bulk_modulus
    leak = specs["joint2.external_leakage_1"]  # nominal 0: a typical value sets the scale
    assert leak.nominal == 0.0 and leak.ref > 0.0 and leak.lower == 0.0
    assert (specs["payload_kg"].ref, specs["payload_kg"].upper) == (1.0, 50.0)


def test_apply_changes_only_the_named_fields(paper):
    specs = parse_params("joint3.flow_gain,joint1.coulomb_friction,payload", paper, 2.0)
    h, kg = apply_params(paper, specs, [4.0e-8, 12.5, 6.0])
    assert (h.joint3.flow_gain, h.joint1.coulomb_friction, kg) == (4.0e-8, 12.5, 6.0)
    assert h.joint2 == paper.joint2 and h.fluid == paper.fluid
    assert h.joint3.bore_diameter == paper.joint3.bore_diameter


@pytest.mark.parametrize("text, bounds, needle", [
    ("joint3.bore_diameter", None, "unknown parameter"),
    ("", None, "name at least one parameter"),
    ("joint3.flow_gain", {"joint3.flow_gain": (0.0, 1.0)}, "lower bound must be > 0"),
    ("joint3.leakage", {"joint3.leakage": (-1.0, 1.0)}, "lower bound must be >= 0"),
])
def test_bad_names_and_bounds(paper, text, bounds, needle):
    with pytest.raises(ScenarioError, match=needle):
        parse_params(text, paper, 0.0, bounds)
