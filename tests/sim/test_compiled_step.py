"""The compiled control step (hydroarm.sim.step.compiled_control_step) against ControlStep.

Two instances of each built-in controller are fed the same sequence of measurements and
references, one through :class:`ControlStep` (``update_record``: Pinocchio's M, C, G, then the
controller's compiled kernel), one through :class:`CompiledControlStep` (one compiled call: the
same kernel on the same kind of arrays, M, C, G from :func:`hydroarm.sim._rigid.mass_coriolis_gravity`).
The two M, C, G agree to a few 1e-15 relative (tests/sim/test_compiled_loop.py); the laws are
smooth in them, so the ``CMD`` blocks, the returned commands and the controllers' states agree to
1e-9 of each quantity's largest value (measured: about 1e-14).

The measurements are those of a simulated closed-loop run (realistic and different on every
joint), disturbed per joint by unequal offsets and noise, so the two controllers are driven
open loop through states none of them produced.
"""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.control import BSMC, FBSMC, Measurement, Reference

from hydroarm.errors import MeasurementError, SimulationDiverged
from hydroarm.sim import _loop, build_controller, load_scenario, simulate
from hydroarm.sim.step import (
    LOG_COLUMNS,
    CompiledControlStep,
    ControlStep,
    Layout,
    compiled_control_step,
    unchecked_measurement,
)

from .helpers import JointPD

NAMES = ("bsmc", "fbsmc", "afbsmc", "pid")
N = 300


def _scenario(name):
    return load_scenario("paper-sim-sine", overrides={"duration": N * 1e-3, "controller.name": name,
                                                       "payload.times": [0.0], "payload.masses": [6.0]})


@pytest.fixture(scope="module")
def samples():
    """(t, measurement, reference) of N periods: a PID run's logged measurements and reference,
    offset and shaken unequally per joint."""
    res = simulate(_scenario("pid"), progress=False)
    s = res.series
    rng = np.random.default_rng(7)
    out = []
    for k in range(N):
        q = s["q_meas"][k] + np.array([0.02, -0.035, 0.05]) * np.sin(0.05 * k + np.array([0.0, 1.0, 2.5])) \
            + rng.normal(0, [1e-3, 3e-3, 2e-3])
        qd = s["qd_meas"][k] + rng.normal(0, [0.05, 0.2, 0.1])
        p = s["p_meas"][k] * (1.0 + rng.normal(0, [0.01, 0.02, 0.015, 0.03, 0.005, 0.025]))
        m = Measurement(float(s["t"][k]), q, qd, p, qd_measured=True)
        out.append((float(s["t"][k]), m, Reference(s["q_d"][k], s["qd_d"][k], s["qdd_d"][k])))
    return out


def _close(a, b, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, what
    assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max()), (what, np.abs(a - b).max())


def _states(controller):
    """The controller's own arrays that its law changes."""
    arrays = controller.loop_kernel()[1]
    return {k: np.array(v) for k, v in arrays.items() if k in ("work", "state", "rec")}


def _pair(name):
    sc = _scenario(name)
    return build_controller(sc), build_controller(sc)


@pytest.mark.parametrize("name", NAMES)
def test_compiled_step_writes_the_row_and_state_of_control_step(name, samples):
    layout = Layout(LOG_COLUMNS)
    cmd = layout.block("CMD")
    py_ctrl, c_ctrl = _pair(name)
    slow = ControlStep(py_ctrl, layout)
    fast = compiled_control_step(c_ctrl, layout)
    assert isinstance(fast, CompiledControlStep)
    rows_py, rows_c = np.zeros((N, layout.width)), np.full((N, layout.width), -7.0)
    for k, (t, m, r) in enumerate(samples):
        u_py = np.array(slow.run(rows_py[k], t, m, r))
        u_c = np.array(fast.run(rows_c[k], t, m, r))
        _close(u_c, u_py, f"u at {k}")
        assert np.array_equal(u_c, rows_c[k, layout["u"]])
    _close(rows_c[:, cmd], rows_py[:, cmd], "CMD block")
    assert np.all(rows_c[:, :cmd.start] == -7.0) and np.all(rows_c[:, cmd.stop:] == -7.0)  # nothing else
    assert np.abs(rows_py[:, layout["u"]]).max() > 0.1  # the law acted, not a row of zeros
    for key, v in _states(py_ctrl).items():
        _close(_states(c_ctrl)[key], v, key)
    if name == "afbsmc":
        _close(c_ctrl.observer.d_hat, py_ctrl.observer.d_hat, "d_hat")
        _close(c_ctrl.upsilon2, py_ctrl.upsilon2, "upsilon2")
    # the controller's own update carries on from the state the compiled step left
    t, m, r = samples[-1]
    _close(c_ctrl.update(t + 1e-3, m, r).u, py_ctrl.update(t + 1e-3, m, r).u, "update after")


@pytest.mark.parametrize("name", NAMES)
def test_a_non_finite_measurement_raises_as_in_python(name, samples):
    layout = Layout(LOG_COLUMNS)
    py_ctrl, c_ctrl = _pair(name)
    slow, fast = ControlStep(py_ctrl, layout), compiled_control_step(c_ctrl, layout)
    row_py, row_c = np.zeros(layout.width), np.zeros(layout.width)
    for t, m, r in samples[:20]:
        slow.run(row_py, t, m, r)
        fast.run(row_c, t, m, r)
    t, m, r = samples[20]
    v = np.concatenate([m.q, m.qd, m.p])
    v[4] = np.nan  # qd of joint 2
    bad = unchecked_measurement(t, v, True)
    errors = []
    for step, row in ((slow, row_py), (fast, row_c)):
        keep = row.copy()
        with pytest.raises(MeasurementError) as info:
            step.run(row, t, bad, r)
        assert np.array_equal(row, keep)  # the row is not written
        errors.append(info.value)
    assert type(errors[0]) is type(errors[1])
    assert str(errors[0]) == str(errors[1]) and "non-finite input" in str(errors[1])
    for t, m, r in samples[21:40]:  # both carry on from the same state
        _close(fast.run(row_c, t, m, r), slow.run(row_py, t, m, r), "u after the error")


def test_a_non_finite_valve_command_and_observer_raise_as_in_python(samples):
    from hydroarm.control import _bsmc_kernel as bk
    from hydroarm.control import _fused_kernel as fk

    layout = Layout(LOG_COLUMNS)
    for name, spoil, kind, words in (
            ("bsmc", lambda c: c._g.__setitem__((bk.G_K2, 1), np.nan), SimulationDiverged, "non-finite valve command"),
            ("afbsmc", lambda c: c._cfg.__setitem__(fk.C_ALPHA, np.nan), MeasurementError,
             "observer estimate is not finite")):
        errors = []
        for make in (ControlStep, compiled_control_step):
            ctrl = build_controller(_scenario(name))
            spoil(ctrl)
            step = make(ctrl, layout)
            with pytest.raises((SimulationDiverged, MeasurementError)) as info:
                for t, m, r in samples[:5]:
                    step.run(np.zeros(layout.width), t, m, r)
            errors.append(info.value)
        assert type(errors[0]) is type(errors[1]) is kind
        assert str(errors[0]) == str(errors[1]) and words in str(errors[1])


def test_user_controllers_and_changed_laws_keep_control_step(monkeypatch):
    class Renamed(FBSMC):  # the same law
        name = "renamed"

    class LouderUpdate(BSMC):
        def update(self, t, measurement, reference):
            return super().update(t, measurement, reference)

    class LouderStep(FBSMC):
        def _step(self, q, qd, p, reference, M, C, G):
            return super()._step(q, qd, p, reference, M, C, G)

    layout = Layout(LOG_COLUMNS)
    base = build_controller(_scenario("fbsmc"))
    args = (base.model_arm, base.actuators, base.dt, base.gains)
    assert compiled_control_step(JointPD(1e-3), layout) is None
    assert compiled_control_step(LouderUpdate(*args), layout) is None
    assert compiled_control_step(LouderStep(*args), layout) is None
    assert isinstance(compiled_control_step(Renamed(*args), layout), CompiledControlStep)
    # the rule is the simulator's compiled loop's
    assert _loop.loop_kernel_of(LouderStep(*args)) is None
    assert _loop.loop_kernel_of(Renamed(*args))[0] == _loop.KINDS["fbsmc"]


@pytest.mark.parametrize("name", NAMES)
def test_a_rehearsal_changes_nothing_but_the_caches(name, samples):
    """Rehearsals between the periods (on other measurements, as a real-time loop runs them
    before its deadlines) leave the rows, the commands and the controller's state bit for bit
    those of the same run without them."""
    layout = Layout(LOG_COLUMNS)
    plain_ctrl, rehearsed_ctrl = _pair(name)
    plain, rehearsed = compiled_control_step(plain_ctrl, layout), compiled_control_step(rehearsed_ctrl, layout)
    rows_a, rows_b = np.zeros((N, layout.width)), np.zeros((N, layout.width))
    for k, (t, m, r) in enumerate(samples):
        if k:
            _, m_other, r_other = samples[(7 * k) % N]
            rehearsed.rehearse(m_other, r_other)
        u_a = np.array(plain.run(rows_a[k], t, m, r))
        u_b = np.array(rehearsed.run(rows_b[k], t, m, r))
        assert np.array_equal(u_a, u_b), k
    assert np.array_equal(rows_a, rows_b)
    for key, v in _states(plain_ctrl).items():
        assert np.array_equal(_states(rehearsed_ctrl)[key], v), key
    assert np.abs(rows_a[:, layout["u"]]).max() > 0.1
