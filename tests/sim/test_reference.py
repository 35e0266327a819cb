"""Reference trajectories: formulas of Sec. 4/5, and q̇_d, q̈_d consistent with q_d."""

from __future__ import annotations

import numpy as np
import pytest

from hydroarm.arm import load_arm
from hydroarm.sim import load_scenario
from hydroarm.sim.reference import evaluate_reference, task_path

DT = 1e-3


@pytest.mark.parametrize("name, tol_v, tol_a", [
    ("paper-sim-sine", 1e-6, 1e-5), ("paper-sim-sawtooth", 5e-4, 5e-3), ("paper-exp-step", 1e-4, None),
    ("paper-exp-sine-noload", 1e-6, 1e-5)])
def test_derivatives_match_finite_differences(name, tol_v, tol_a):
    sc = load_scenario(name)
    t = np.arange(0.0, 12.0, DT)
    q, qd, qdd = evaluate_reference(sc.reference, t)
    fd_v = (q[2:] - q[:-2]) / (2 * DT)
    assert np.abs(fd_v - qd[1:-1]).max() < tol_v
    if tol_a is not None:
        fd_a = (qd[2:] - qd[:-2]) / (2 * DT)
        assert np.abs(fd_a - qdd[1:-1]).max() < tol_a


def test_paper_sine_formula():
    sc = load_scenario("paper-sim-sine")
    t = np.array([0.0, 2.5, 5.0])
    q, _, _ = evaluate_reference(sc.reference, t)
    expected = np.radians([[-60, 20, 30], [0, 60, 90], [60, 100, 150]])  # Sec. 4 Case 2 at t = 0, 2.5, 5 s
    assert np.allclose(q, expected, atol=1e-12)


def test_experiment_sine_formula():
    sc = load_scenario("paper-exp-sine-5kg")
    t = np.array([0.0, 1.25])
    q, _, _ = evaluate_reference(sc.reference, t)
    # q1d = 30 sin(2πt/5), q2d = 30 + 20 sin(2πt/5 + π/2), q3d = 40 + 20 sin(2πt/5) [deg]
    assert np.allclose(np.degrees(q), [[0, 50, 40], [30, 30, 60]], atol=1e-9)


def test_sawtooth_is_a_shaped_triangle():
    sc = load_scenario("paper-sim-sawtooth")
    t = np.arange(0.0, 20.0, DT)
    q, qd, _ = evaluate_reference(sc.reference, t)
    off, amp = np.radians(sc.reference.offset_deg), np.radians(sc.reference.amplitude_deg)
    assert np.all(q.max(axis=0) <= off + amp + 1e-9) and np.all(q.min(axis=0) >= off - amp - 1e-5)
    # between corners the slope is the triangle's 4A/period
    mid = (t > 1.5) & (t < 3.5)
    assert np.allclose(qd[mid], 4 * amp / sc.reference.period, rtol=1e-6)


def test_task_paths_pass_through_ik():
    arm = load_arm()
    for name in ("paper-sim-taskspace", "paper-sim-taskspace-printed"):
        sc = load_scenario(name)
        t = np.arange(0.0, 10.0, 0.05)
        q, qd, _ = evaluate_reference(sc.reference, t, arm=arm, q_start=np.asarray(sc.initial.q))
        p, pv, _ = task_path(sc.reference, t)
        for i in range(0, len(t), 10):
            assert np.linalg.norm(arm.ee_position(q[i]) - p[i]) < 1e-9
            assert np.allclose(arm.ee_jacobian(q[i]) @ qd[i], pv[i], atol=1e-9)
    # the printed path is a straight segment, the ellipse is not
    lin, _, _ = task_path(load_scenario("paper-sim-taskspace-printed").reference, t)
    ell, _, _ = task_path(load_scenario("paper-sim-taskspace").reference, t)
    assert np.linalg.matrix_rank(lin - lin.mean(axis=0), tol=1e-9) == 1
    assert np.linalg.matrix_rank(ell - ell.mean(axis=0), tol=1e-9) == 2
