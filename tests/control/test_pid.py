"""The joint PID baseline: its law, the sign of the cylinder joint, saturation and wind-up."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from hydroarm.control.gains import Gains
from hydroarm.control.interface import Measurement, Reference
from hydroarm.control.pid import JointPID

from hydroarm.errors import MeasurementError

DT = 1e-3
Q = np.array([0.1, 0.6, 0.8])


def test_law_and_the_sign_of_the_cylinder_joint(arm, acts):
    """u = −σ (kp e + ki ∫e + kd ė), σ = (1, 1, −1): a positive command closes the elbow."""
    g = Gains.preset("hydroarm", {"kp": [10, 20, 30], "ki": [1, 2, 3], "kd": [0.1, 0.2, 0.3]})
    ctrl = JointPID(arm, acts, DT, g)
    p = acts.initial_pressures(Q, arm.gravity(Q))
    e = np.array([0.01, -0.02, 0.03])
    ed = np.array([0.1, 0.2, -0.3])
    cmd = ctrl.update(0.0, Measurement(0.0, Q + e, ed, p), Reference(Q, np.zeros(3), np.zeros(3)))
    sigma = np.array([1.0, 1.0, -1.0])
    want = -sigma * (np.array(g.kp) * e + np.array(g.ki) * DT * e + np.array(g.kd) * ed)
    np.testing.assert_allclose(cmd.u, want, rtol=1e-12)
    np.testing.assert_allclose(ctrl.integral, DT * e, rtol=1e-12)
    cmd2 = ctrl.update(DT, Measurement(DT, Q + e, ed, p), Reference(Q, np.zeros(3), np.zeros(3)))
    np.testing.assert_allclose(ctrl.integral, 2 * DT * e, rtol=1e-12)
    np.testing.assert_allclose(cmd2.u - cmd.u, -sigma * np.array(g.ki) * DT * e, rtol=1e-9)


def test_saturation_holds_the_integral(arm, acts):
    ctrl = JointPID(arm, acts, DT, Gains.preset("hydroarm"), voltage_limit=5.0)
    p = acts.initial_pressures(Q, arm.gravity(Q))
    m = Measurement(0.0, Q, np.zeros(3), p)
    far = Reference.hold(Q + np.array([1.0, -1.0, 1.0]))
    for k in range(1000):
        cmd = ctrl.update(k * DT, m, far)
    assert np.all(cmd.diagnostics.saturated)
    np.testing.assert_allclose(np.abs(cmd.u), 5.0)
    np.testing.assert_array_equal(ctrl.integral, 0.0)
    ctrl.reset()
    cmd = ctrl.update(0.0, m, Reference.hold(Q + 1e-3))
    assert not np.any(cmd.diagnostics.saturated) and np.all(ctrl.integral != 0.0)


def test_nan_raises_measurement_error(arm, acts):
    ctrl = JointPID(arm, acts, DT)
    p = acts.initial_pressures(Q, arm.gravity(Q))
    bad = SimpleNamespace(t=0.0, q=np.array([0.1, np.nan, 0.8]), qd=np.zeros(3), p=p)
    with pytest.raises(MeasurementError, match="non-finite"):
        ctrl.update(0.0, bad, Reference.hold(Q))
    assert ctrl.model_arm is arm and ctrl.name == "pid"
