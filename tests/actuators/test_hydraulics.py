"""The hydraulics file: the shipped paper file against Table 4 and the hinge's closed form, field
validation, per-joint overrides, the machine check against a brute-force scan of the hinge law,
and the unloaded speed against the kernel's own steady state."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hydroarm.actuators import (
    ArmActuators,
    Cylinder,
    Fluid,
    HingeLinkage,
    ReliefValve,
    RotaryActuator,
    ServoValve,
    Supply,
)
from hydroarm.actuators import kernel as K
from hydroarm.actuators.hydraulics import (
    check_covers,
    covered_ranges,
    joint_figures,
    load_hydraulics,
    to_actuators,
    unloaded_actuator_speeds,
)
from hydroarm.urdf import hydraulics_path

from hydroarm.errors import MachineError, ScenarioError

PAPER = hydraulics_path()


def _hinge_length(q, d1=0.30, d2=0.075):
    return math.sqrt(d1 * d1 + d2 * d2 + 2.0 * d1 * d2 * math.cos(q))  # Eq. 3


def test_shipped_file_is_table_4_with_the_hinge_covering_10_to_160_degrees():
    """Composed by hand from Table 4 and the documented choices (docs/parameters.md), the actuators
    equal the file's to the last bit: the file's stroke and d0 are L(10°) − L(160°) and L(160°)."""
    lo, hi = math.radians(10.0), math.radians(160.0)
    stroke = _hinge_length(lo) - _hinge_length(hi)
    assert load_hydraulics(PAPER).joint3.stroke == pytest.approx(stroke, rel=1e-15)
    assert load_hydraulics(PAPER).joint3.d0 == pytest.approx(_hinge_length(hi), rel=1e-15)

    def rotary(lo_deg, hi_deg):
        return RotaryActuator(displacement=1.15e-4, lower_limit=math.radians(lo_deg), upper_limit=math.radians(hi_deg),
                              dead_volume_1=1.2e-4, dead_volume_2=1.2e-4, internal_leakage=5e-13,
                              external_leakage_1=0.0, external_leakage_2=0.0, viscous_friction=5.0,
                              coulomb_friction=10.0, coulomb_velocity=0.05)

    by_hand = ArmActuators(
        supply=Supply(supply_pressure=100e5, return_pressure=2e5),
        fluid=Fluid(density=870.0, bulk_modulus=1.25e9, cavitation_pressure=0.0, cavitation_band=2e5),
        relief=ReliefValve(cracking_pressure=110e5, smoothing_band=1e5, gain=8e-10),
        joint_1=rotary(-120.0, 120.0), joint_2=rotary(-30.0, 120.0),
        joint_3=Cylinder.from_diameters(0.0442, 0.025, stroke=stroke, dead_volume_1=1.2e-4, dead_volume_2=1.2e-4,
                                        internal_leakage=1e-13, external_leakage_1=0.0, external_leakage_2=0.0,
                                        viscous_friction=1000.0, coulomb_friction=150.0, coulomb_velocity=5e-3),
        linkage=HingeLinkage(d0=_hinge_length(hi), d1=0.30, d2=0.075),
        valve_1=ServoValve(flow_gain=2.16e-8, max_command=15.0, transition_pressure=5e5, spool_natural_frequency=0.0,
                           spool_damping=0.7),
        valve_2=ServoValve(flow_gain=2.16e-8, max_command=15.0, transition_pressure=5e5, spool_natural_frequency=0.0,
                           spool_damping=0.7),
        valve_3=ServoValve(flow_gain=3.5e-8, max_command=15.0, transition_pressure=5e5, spool_natural_frequency=0.0,
                           spool_damping=0.7),
        xi_floor_pressure=1e4,
    )
    np.testing.assert_allclose(ArmActuators.paper().packed_params, by_hand.packed_params, rtol=1e-15, atol=0.0)
    spool = ArmActuators.paper(spool_dynamics=True)
    assert [v.spool_natural_frequency for v in spool.valves] == [2.0 * math.pi * 80.0] * 3
    np.testing.assert_allclose(covered_ranges(ArmActuators.paper())[2], [lo, hi], rtol=0, atol=1e-12)


@pytest.mark.parametrize("table, key, value, message", [
    ("joint3", "flow_gain", -1.0, r"joint3.flow_gain: must be > 0 \[m³/\(s·V·√Pa\)\], got -1"),
    ("joint1", "dead_volume_2", 0.0, r"joint1.dead_volume_2: must be > 0 \[m³\], got 0"),
    ("fluid", "bulk_modulus", "stiff", r"fluid.bulk_modulus: expected a number, got 'stiff'"),
    ("joint2", "leakaeg", 1e-13, r"unknown field joint2.leakaeg"),
    ("supply", "return_pressure", -1.0, r"supply.return_pressure: must be >= 0 \[Pa\], got -1"),
])
def test_each_field_is_validated_naming_field_value_and_unit(tmp_path, table, key, value, message):
    text = PAPER.read_text()
    f = tmp_path / "arm.hydraulics.toml"
    if isinstance(value, str):
        value = f'"{value}"'
    if f"\n{key} =" in text.split(f"[{table}]")[1].split("\n[")[0]:
        head, rest = text.split(f"[{table}]")
        body, sep, tail = rest.partition("\n[")
        lines = [f"{key} = {value}" if ln.startswith(f"{key} ") else ln for ln in body.splitlines()]
        text = head + f"[{table}]" + "\n".join(lines) + sep + tail
    else:
        text = re.sub(rf"^\[{table}\][^\n]*\n", lambda m: f"{m.group(0)}{key} = {value}\n", text, flags=re.M)
    f.write_text(text)
    with pytest.raises(ScenarioError, match=message) as info:
        ArmActuators.from_file(f)
    assert str(f) in str(info.value)


def test_geometry_has_no_default_and_components_are_checked(tmp_path):
    f = tmp_path / "a.hydraulics.toml"
    f.write_text(PAPER.read_text().replace("displacement = 1.15e-4        # [m^3/rad] D, Table 4\n", ""))
    with pytest.raises(ScenarioError, match="missing field joint1.displacement"):
        ArmActuators.from_file(f)
    f.write_text(PAPER.read_text().replace("rod_diameter = 0.025 ", "rod_diameter = 0.05 "))
    with pytest.raises(ScenarioError, match="rod_diameter"):
        ArmActuators.from_file(f)


def test_a_joint_override_changes_that_joint_only():
    base = ArmActuators.paper().packed_params
    cases = {
        ("joint3", "flow_gain_scale", 1.3): (2 * K.NA + K.I_KQ, 3.5e-8 * 1.3),
        ("joint2", "leakage", 7e-13): (1 * K.NA + K.I_CIN, 7e-13),
        ("joint1", "coulomb_friction_scale", 0.5): (0 * K.NA + K.I_FC, 5.0),
        ("fluid", "bulk_modulus_scale", 0.8): (K.G_BETA, 1.0e9),
    }
    for (table, key, value), (index, expected) in cases.items():
        prm = ArmActuators.from_file(PAPER, {table: {key: value}}).packed_params
        changed = np.nonzero(prm != base)[0]
        assert changed.tolist() == [index], (table, key)
        assert prm[index] == pytest.approx(expected, rel=1e-15)
    with pytest.raises(ScenarioError, match=r"plant.joint3.flow_gain_scale: must be a number > 0, got -1"):
        ArmActuators.from_file(PAPER, {"joint3": {"flow_gain_scale": -1}}, where="plant")
    with pytest.raises(ScenarioError, match=r"plant.joint3.flow_gian"):
        ArmActuators.from_file(PAPER, {"joint3": {"flow_gian": 1e-8}}, where="plant")


def _cylinder_covers_by_scan(acts, lo, hi, n=4001):
    """Brute force: the hinge law y(q3) = L(q3) − d0 on a dense grid of [lo, hi] is strictly
    monotone and inside [0, stroke] (with a round-off margin)."""
    lk, stroke = acts.linkage, acts.joint_3.stroke
    q = np.linspace(lo, hi, n)
    y = np.sqrt(lk.d1**2 + lk.d2**2 + 2 * lk.d1 * lk.d2 * np.cos(q)) - lk.d0
    return bool(np.all(np.diff(y) < 0) and y.min() >= -1e-9 and y.max() <= stroke + 1e-9)


def test_machine_check_agrees_with_a_scan_of_the_hinge_law(rng):
    acts = ArmActuators.paper()
    checked = {True: 0, False: 0}
    for _ in range(300):
        cover = covered_ranges(acts)  # each bound inside (85 %) or outside by up to 0.3 rad
        inward = np.where(rng.random((3, 2)) < 0.85, 1.0, -1.0) * rng.uniform(1e-4, 0.3, (3, 2))
        lower, upper = cover[:, 0] + inward[:, 0], cover[:, 1] - inward[:, 1]
        lo3, hi3 = lower[2], upper[2]
        rot_ok = bool(np.all(lower[:2] >= acts.stroke_limits[:2, 0] - 1e-9) and
                      np.all(upper[:2] <= acts.stroke_limits[:2, 1] + 1e-9))
        cyl_ok = _cylinder_covers_by_scan(acts, lo3, hi3)
        try:
            check_covers(acts, lower, upper)
            ok = True
        except MachineError as exc:
            ok = False
            stops = acts.stroke_limits
            joint1_ok = lower[0] >= stops[0, 0] - 1e-9 and upper[0] <= stops[0, 1] + 1e-9
            first = 1 if not joint1_ok else 2 if not rot_ok else 3
            assert str(exc).startswith(f"joint {first}:"), exc
            assert "uncovered" in str(exc)
        assert ok == (rot_ok and cyl_ok), (lower, upper)
        checked[ok] += 1
    assert min(checked.values()) > 20  # both outcomes were exercised


def test_unloaded_speed_is_the_kernels_steady_state():
    """At full command with no load and no leakage, the chamber pressures the kernel holds still
    (dP1/dt = dP2/dt = 0 with A1 P1 = A2 P2) move each actuator, either way, at the speed of
    unloaded_actuator_speeds; joint_figures divides the faster by the smallest |J_a| of the range."""
    from scipy.optimize import brentq

    acts = ArmActuators.from_file(PAPER, {j: {"leakage": 0.0} for j in ("joint1", "joint2", "joint3")}
                                  | {"supply": {"supply_pressure": 1.6e7}, "relief": {"cracking_pressure": 1.8e7}})
    ps, pr = 1.6e7, 2e5
    q = np.array([0.1, 0.4, math.radians(40.0)])
    _, ja = acts.actuator_positions(q)
    for i, sign in ((0, 1.0), (1, -1.0), (2, 1.0), (2, -1.0)):
        act, valve = acts.actuators[i], acts.valves[i]
        a1, a2 = act.area_1, act.area_2
        u = np.zeros(3)
        u[i] = sign * valve.max_command

        def residual(p1, qd_i, i=i, a1=a1, a2=a2, u=u):
            p = np.full(6, 5e6)
            p[2 * i], p[2 * i + 1] = p1, a1 * p1 / a2
            qd = np.zeros(3)
            qd[i] = qd_i
            return acts.pressure_derivatives(q, qd, p, u)[2 * i : 2 * i + 2]

        def speed_for(p1, residual=residual):  # the joint speed that holds chamber 1 still
            return brentq(lambda w: residual(p1, w)[0], -300.0, 300.0, xtol=1e-13)

        p1 = brentq(lambda p1: residual(p1, speed_for(p1))[1], 2.1e5, (ps - 1e5) * a2 / a1, xtol=1e-7)
        yd = abs(speed_for(p1) * ja[i])
        extend, retract = unloaded_actuator_speeds(a1, a2, valve.flow_gain, valve.max_command, ps, pr,
                                                   valve.transition_pressure)
        assert yd == pytest.approx(extend if sign > 0 else retract, rel=1e-6), (i, sign)
    lo, hi = [-1.0, -0.3, math.radians(40.0)], [1.0, 1.5, math.radians(100.0)]
    figs = joint_figures(acts, lo, hi)
    grid = np.abs(np.asarray(acts.linkage.jacobian(np.linspace(lo[2], hi[2], 100001))))
    c = acts.joint_3
    fastest = max(unloaded_actuator_speeds(c.area_1, c.area_2, acts.valve_3.flow_gain, 15.0, ps, pr,
                                           acts.valve_3.transition_pressure))
    assert figs[2].max_speed == pytest.approx(fastest / grid.min(), rel=1e-6)
    assert figs[2].max_torque == pytest.approx((c.area_1 * ps - c.area_2 * pr) * grid.max(), rel=1e-6)
    assert figs[0].max_speed == pytest.approx(acts.valve_1.flow_gain * 15.0 * math.sqrt((ps - pr) / 2) / 1.15e-4)


def test_to_actuators_names_the_source_of_an_impossible_combination():
    h = load_hydraulics(PAPER, {"joint3": {"stroke": 0.2}})  # stroke + d0 > d1 + d2
    with pytest.raises(ScenarioError, match=r"^plant: hydraulics x: ArmActuators: cylinder stroke"):
        to_actuators(h, "plant: hydraulics x")
