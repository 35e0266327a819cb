"""The compiled closed loop (hydroarm.sim._loop) against the Python loop, and its M, C, G against Pinocchio.

The two loops run the same compiled pieces on the same arrays in the same order; only the
controller's M, C, G differ in how they are computed (``pin.crba`` / ``computeCoriolisMatrix`` /
``computeGeneralizedGravity`` in Python, :func:`hydroarm.sim._rigid.mass_coriolis_gravity` in
the compiled loop), by round-off: a few 1e-15 relative (test below). The closed loop is stable,
so such a difference is carried along without growing, and the logged series agree to 1e-9 of
each series' largest value (measured: about 1e-13). Everything that does not go through the
controller's arithmetic (time, reference, payload) is equal exactly.
"""

from __future__ import annotations

import importlib

import numpy as np
import pinocchio as pin
import pytest
from hydroarm.control import BSMC
from hydroarm.urdf import path

from hydroarm.arm import example_robot_urdf, load_arm
from hydroarm.errors import Interrupted, MeasurementError, SimulationDiverged
from hydroarm.sim import _loop, _rigid, build_controller, load_scenario, simulate

from .helpers import JointPD

ARMS = {
    "paper": lambda: load_arm(),
    "realistic": lambda: load_arm(path("hydroarm_realistic.urdf")),
    "ur5-reduced": lambda: load_arm(example_robot_urdf("ur_description/urdf/ur5_robot.urdf"),
                                    joints=["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]),
}
#: The series that do not pass through the controller's arithmetic.
EXACT = ("t", "payload_kg", "q_d", "qd_d", "qdd_d", "ee_d")


@pytest.mark.parametrize("name", sorted(ARMS))
def test_mass_coriolis_gravity_equal_pinocchio(name):
    arm = ARMS[name]()
    model, data = arm.model, arm.model.createData()
    body = _rigid.pack_model(model)
    rng = np.random.default_rng(21)
    M, C, G, ws = np.empty((3, 3)), np.empty((3, 3)), np.empty(3), _rigid.workspace()
    for i in range(300):
        q = rng.uniform(-3, 3, 3)
        v = rng.normal(0, 2, 3) * (1e-6 if i % 10 == 0 else 1.0)  # also nearly at rest
        _rigid.mass_coriolis_gravity(body, q, v, M, C, G, ws)
        Mp = pin.crba(model, data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        Cp = pin.computeCoriolisMatrix(model, data, q, v)
        Gp = pin.computeGeneralizedGravity(model, data, q)
        assert np.allclose(M, Mp, rtol=0, atol=1e-12 * np.abs(Mp).max())
        # polarisation: the difference of two RNEAs at v ± e_j (|e_j| = 1 rad/s) over 4
        assert np.allclose(C, Cp, rtol=0, atol=1e-12 * max(np.abs(Cp).max(), np.abs(M).max()))
        assert np.allclose(G, Gp, rtol=0, atol=1e-12 * max(1.0, np.abs(Gp).max()))
    # Ṁ − 2C is skew (finite difference of M along v), the property the law's proof uses
    q, v, h = rng.uniform(-3, 3, 3), rng.normal(0, 2, 3), 1e-6
    Ms = []
    for s in (1.0, -1.0):
        _rigid.mass_coriolis_gravity(body, q + s * h * v, v, M, C, G, ws)
        Ms.append(M.copy())
    _rigid.mass_coriolis_gravity(body, q, v, M, C, G, ws)
    S = (Ms[0] - Ms[1]) / (2 * h) - 2 * C  # central difference: error O(h²) plus round-off 1e-16 / h
    assert np.abs(S + S.T).max() < 1e-6 * np.abs(C).max()


def _scenario(controller, method, duration=1.0, **extra):
    over = {"duration": duration, "controller.name": controller, "integrator.method": method,
            "payload.times": [0.0, round(0.45 * duration, 3)], "payload.masses": [3.0, 17.0],
            "sensors.angle_noise_rad": 2e-4, "sensors.velocity_noise_rad_s": 3e-3, "sensors.pressure_noise_Pa": 4e4}
    over.update(extra)
    return load_scenario("paper-sim-sine", overrides=over)


def _assert_same(a, b):
    assert list(a.series) == list(b.series)
    assert len(a) == len(b)
    for name in a.series:
        x, y = a.series[name], b.series[name]
        assert x.shape == y.shape, name
        if name in EXACT:
            assert np.array_equal(x, y), name
        elif x.size:
            assert np.abs(x - y).max() <= 1e-9 * max(1.0, np.abs(y).max()), (name, np.abs(x - y).max())


def _spy(monkeypatch):
    calls = []
    inner = _loop.run_periods

    def spy(*args):
        calls.append((args[0], args[1]))
        return inner(*args)

    monkeypatch.setattr(_loop, "run_periods", spy)
    return calls


CASES = [(c, m) for c in ("bsmc", "fbsmc", "afbsmc", "pid") for m in ("rk4", "dop853")]


@pytest.mark.parametrize(("controller", "method"), CASES)
def test_compiled_and_python_loops_log_the_same_series(controller, method, monkeypatch):
    sc = _scenario(controller, method)
    calls = _spy(monkeypatch)
    fast = simulate(sc, progress=False)
    assert calls and calls[0][0] == 0 and calls[-1][1] == sc.n_control  # the compiled loop ran it all
    assert 450 in [b for _, b in calls]  # a block ends at the payload change (0.45 s)
    calls.clear()
    slow = simulate(sc, progress=False, compiled=False)
    assert not calls
    _assert_same(fast, slow)
    fi, si = fast.meta["integration"], slow.meta["integration"]
    assert fi["holds"] == si["holds"] == sc.n_control
    if method == "rk4":
        assert fi == si
    else:  # step sizes chosen from error estimates that differ by round-off
        assert abs(fi["steps"] - si["steps"]) <= 2 and abs(fi["rhs_evals"] - si["rhs_evals"]) <= 30


def test_encoders_and_estimated_velocity_log_the_same_series():
    sc = _scenario("afbsmc", "rk4", duration=0.6, **{"sensors.encoder_ppr": 5000,
                                                      "sensors.velocity": "filtered-difference"})
    _assert_same(simulate(sc, progress=False), simulate(sc, progress=False, compiled=False))


def test_controller_state_carries_on_after_the_compiled_loop():
    """The compiled loop works on the controller's own arrays: its update continues from there."""
    sc = _scenario("afbsmc", "rk4", duration=0.3)
    ca, cb = build_controller(sc), build_controller(sc)
    simulate(sc, progress=False, controller=ca)
    simulate(sc, progress=False, controller=cb, compiled=False)
    assert np.abs(ca.upsilon2 - cb.upsilon2).max() <= 1e-9 * np.abs(cb.upsilon2).max()
    assert np.abs(ca.observer.d_hat - cb.observer.d_hat).max() <= 1e-9 * np.abs(cb.observer.d_hat).max()


def test_user_controllers_and_changed_laws_run_in_python(monkeypatch):
    class Louder(BSMC):
        name = "louder"

        def _step(self, q, qd, p, reference, M, C, G):
            return super()._step(q, qd, p, reference, M, C, G)

    sc = _scenario("bsmc", "rk4", duration=0.05)
    calls = _spy(monkeypatch)
    base = build_controller(sc)
    louder = Louder(base.model_arm, base.actuators, sc.dt_control, base.gains)
    simulate(sc, progress=False, controller=louder)
    simulate(sc, progress=False, controller=JointPD(sc.dt_control))
    assert not calls
    simulate(sc, progress=False, controller=build_controller(sc))
    assert calls


def _both(sc, prepare=None):
    """The exception and the partial result of both loops."""
    out = []
    for compiled in (True, False):
        ctrl = build_controller(sc)
        if prepare is not None:
            prepare(ctrl)
        with pytest.raises((SimulationDiverged, MeasurementError)) as info:
            simulate(sc, progress=False, controller=ctrl, compiled=compiled)
        out.append(info.value)
    return out


def test_divergence_is_the_same_in_both_loops():
    sc = _scenario("pid", "rk4", duration=1.0, dt_plant=5e-3, dt_control=5e-3)  # RK4 past its bound
    fast, slow = _both(sc)
    assert type(fast) is type(slow) is SimulationDiverged
    assert str(fast) == str(slow) and "t = " in str(fast)
    assert fast.result.status == slow.result.status == "diverged"
    assert 0 < len(fast.result) == len(slow.result) < sc.n_control
    _assert_same(fast.result, slow.result)


def test_non_finite_command_and_observer_raise_as_in_python():
    from hydroarm.control import _bsmc_kernel as bk
    from hydroarm.control import _fused_kernel as fk

    sc = _scenario("bsmc", "rk4", duration=0.1)
    fast, slow = _both(sc, lambda c: c._g.__setitem__((bk.G_K2, 1), np.nan))
    assert type(fast) is type(slow) is SimulationDiverged
    assert str(fast) == str(slow) and "non-finite valve command" in str(fast)
    assert len(fast.result) == len(slow.result) == 1
    _assert_same(fast.result, slow.result)
    sc = _scenario("afbsmc", "rk4", duration=0.1)
    fast, slow = _both(sc, lambda c: c._cfg.__setitem__(fk.C_ALPHA, np.nan))  # the observer's first step
    assert type(fast) is type(slow) is MeasurementError
    assert str(fast) == str(slow) and "observer estimate is not finite" in str(fast)


def test_interrupt_keeps_the_periods_the_compiled_loop_completed(monkeypatch):
    sc = _scenario("fbsmc", "rk4", duration=0.5)
    full = simulate(sc, progress=False)
    monkeypatch.setattr(importlib.import_module("hydroarm.sim.simulate"), "BLOCK", 100)
    inner = _loop.run_periods
    calls = []

    def interrupted(*args):  # Ctrl-C arriving during the third block: raised when it returns
        calls.append(args[1])
        status = inner(*args)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return status

    monkeypatch.setattr(_loop, "run_periods", interrupted)
    with pytest.raises(Interrupted) as info:
        simulate(sc, progress=False)
    res = info.value.result
    assert calls == [100, 200, 225]  # blocks of 100, split at the payload change (0.225 s)
    assert res.status == "interrupted" and len(res) == 225
    for name in full.series:
        assert np.array_equal(res.series[name], full.series[name][:225]), name


def test_progress_lines_every_thousand_periods(monkeypatch, capsys):
    """Blocks end on multiples of 1000 periods (also around a payload change), where the
    line progress reads the clock."""
    monkeypatch.setattr(importlib.import_module("hydroarm.sim.simulate"), "PROGRESS_INTERVAL", 0.0)
    sc = _scenario("pid", "dop853", duration=5.2)
    simulate(sc, progress=True)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if "of 5.2 [s] simulated" in ln]
    assert [ln.split(":")[1].split()[0] for ln in lines] == ["1", "2", "3", "4", "5"]
