"""Reference trajectories: formulas of Sec. 4/5, and q̇_d, q̈_d consistent with q_d."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydroarm.arm import load_arm
from hydroarm.errors import ScenarioError
from hydroarm.sim import load_scenario
from hydroarm.sim.reference import (
    check_within_limits,
    evaluate_callable,
    evaluate_reference,
    read_table,
    schroeder_phases,
    task_path,
)
from hydroarm.sim.scenario import ReferenceSection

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


# ---- references for studies: chirp, multi-sine, table, user code; joint limits ----------------


def _fd_errors(q, qd, qdd, dt):
    """Largest |central difference − analytic| of q̇_d and q̈_d (interior samples)."""
    fd_v = (q[2:] - q[:-2]) / (2 * dt)
    fd_a = (qd[2:] - qd[:-2]) / (2 * dt)
    return np.abs(fd_v - qd[1:-1]).max(), np.abs(fd_a - qdd[1:-1]).max()


def _chirp(**kw):
    base = dict(type="joint-chirp", amplitude_deg=(20.0, 12.0, 7.0), offset_deg=(5.0, 50.0, 80.0),
                phase_rad=(-np.pi / 2, 0.3, 1.1), chirp_f0_hz=(0.05, 0.2, 0.5), chirp_f1_hz=(1.5, 0.6, 0.1),
                chirp_time=6.0)
    base.update(kw)
    return ReferenceSection(**base)


@pytest.mark.parametrize("sweep", ["linear", "exponential"])
def test_chirp_derivatives_match_finite_differences(sweep):
    """q̇_d, q̈_d against central differences at 1e-4 s over the sweep and after it (held at f1).
    The difference's truncation error is q⁽³⁾ dt²/6 ≤ A (2π f1)³ dt²/6 ≈ 1.2e-7 rad/s for
    q̇_d and q⁽⁴⁾ dt²/12 ≈ 8e-8 rad/s² for q̈_d; round-off ~ 1e-16/dt² adds 1e-8 rad/s². The
    samples skip the instant the sweep ends, where q̈_d jumps (φ̈ → 0)."""
    ref = _chirp(chirp_sweep=sweep)
    dt = 1e-4
    for t0 in (0.0, 2.7, 5.5, 6.0 + 3 * dt, 9.0):  # start, mid-sweep, near its end, after it
        t = t0 + np.arange(2001) * dt
        if t0 == 5.5:  # up to the end of the sweep, not across it
            t = t[t < 6.0 - 2 * dt]
        q, qd, qdd = evaluate_reference(ref, t)
        ev, ea = _fd_errors(q, qd, qdd, dt)
        assert ev < 1e-6 and ea < 1e-5, (sweep, t0, ev, ea)


@pytest.mark.parametrize("sweep", ["linear", "exponential"])
def test_chirp_equals_scipy_signal_chirp(sweep):
    """Over the sweep, q_d − offset = A sin(φ + phase) = A cos(φ + phase − π/2), with φ the phase
    of scipy.signal.chirp (f0 at t = 0, f1 at t1 = chirp_time; 'logarithmic' is the exponential
    law); after the sweep the phase runs on at f1 (checked through the frequency via q̇_d)."""
    from scipy.signal import chirp

    ref = _chirp(chirp_sweep=sweep)
    t = np.linspace(0.0, 6.0, 4001)
    q, _, _ = evaluate_reference(ref, t)
    A, off = np.radians(ref.amplitude_deg), np.radians(ref.offset_deg)
    for j in range(3):
        expected = off[j] + A[j] * chirp(t, ref.chirp_f0_hz[j], 6.0, ref.chirp_f1_hz[j],
                                         method="linear" if sweep == "linear" else "logarithmic",
                                         phi=np.degrees(ref.phase_rad[j] - np.pi / 2))
        assert np.abs(q[:, j] - expected).max() < 1e-9 * max(1.0, A[j])
    # after the sweep: a sine at f1 (zero crossings of q − offset every 1/(2 f1))
    t2 = np.linspace(7.0, 17.0, 200001)
    q2, _, _ = evaluate_reference(ref, t2)
    for j in range(3):
        x = q2[:, j] - off[j]
        crossings = t2[1:][np.sign(x[1:]) != np.sign(x[:-1])]
        assert np.allclose(np.diff(crossings), 1 / (2 * ref.chirp_f1_hz[j]), atol=2e-4)


def test_exponential_chirp_rejects_zero_frequency():
    with pytest.raises(ScenarioError, match="exponential chirp"):
        _chirp(chirp_sweep="exponential", chirp_f0_hz=(0.0, 0.2, 0.5))


def test_multisine_is_the_sum_of_its_components():
    """Brute force: the sum of the sines written out one by one at random times; derivatives by
    finite differences; no phases given means Schroeder's."""
    hz = ((0.1, 0.35, 0.9), (0.2, 0.45), (0.15, 0.3, 0.6, 1.3))
    deg = ((12.0, 5.0, 2.0), (9.0, 3.0), (10.0, 6.0, 2.5, 1.0))
    ph = ((0.1, -1.0, 2.0), (0.5, 0.0), (0.0, 1.0, -2.0, 0.3))
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 30.0, 200))
    for phases in (ph, ()):
        ref = ReferenceSection(type="joint-multisine", offset_deg=(3.0, 55.0, 85.0), multisine_hz=hz,
                               multisine_deg=deg, multisine_phase_rad=phases)
        q, _, _ = evaluate_reference(ref, t)
        for j in range(3):
            phj = phases[j] if phases else [-np.pi * k * (k - 1) / len(hz[j]) for k in range(1, len(hz[j]) + 1)]
            want = np.radians(ref.offset_deg[j]) + sum(
                np.radians(a) * np.sin(2 * np.pi * f * t + p) for f, a, p in zip(hz[j], deg[j], phj, strict=True))
            assert np.abs(q[:, j] - want).max() < 1e-12
        dt = 1e-4
        tt = 4.0 + np.arange(3001) * dt
        ev, ea = _fd_errors(*evaluate_reference(ref, tt), dt)
        assert ev < 1e-6 and ea < 1e-5, (ev, ea)
    assert np.allclose(schroeder_phases(4), [0.0, -np.pi / 2, -3 * np.pi / 2, -3 * np.pi])


@pytest.mark.parametrize("bad, message", [
    (dict(multisine_hz=((0.1,), (0.2,))), "one list per joint"),
    (dict(multisine_deg=((1.0, 2.0), (1.0,), (1.0,))), "joint 1 has 1 multisine_hz but 2 multisine_deg"),
    (dict(multisine_hz=((0.1,), (-0.2,), (0.3,))), r"multisine_hz\[1\]\[0\]: must be > 0"),
])
def test_multisine_validation(bad, message):
    base = dict(type="joint-multisine", multisine_hz=((0.1,), (0.2,), (0.3,)), multisine_deg=((1.0,), (1.0,), (1.0,)))
    with pytest.raises(ScenarioError, match=message):
        ReferenceSection(**{**base, **bad})


def _write_table(path, header, rows):
    path.write_text("# a comment line\n" + header + "\n" + "\n".join(",".join(f"{x:.17g}" for x in r) for r in rows))
    return path


def test_joint_table_spline_interpolates_and_differentiates(tmp_path):
    """The spline passes through every row; a table sampled every 20 ms from a known smooth
    motion gives that motion's q̇ and q̈ to the spline's accuracy (O(h³), O(h²)); q̇_d, q̈_d
    match finite differences of q_d (the spline's own derivatives)."""
    tt = np.arange(0.0, 4.0 + 1e-9, 0.02)
    w = np.array([1.3, 2.1, 0.7])
    amp = np.array([0.3, 0.2, 0.4])
    off = np.array([0.1, 0.9, 1.2])
    rows = np.column_stack([tt, off + amp * np.sin(np.outer(tt, w))])
    f = _write_table(tmp_path / "q.csv", "t,q1,q2,q3", rows)
    ref = ReferenceSection(type="table", table_file=str(f))
    q, _, _ = evaluate_reference(ref, tt)
    assert np.abs(q - rows[:, 1:]).max() < 1e-12
    t = np.linspace(0.2, 3.8, 777)  # away from the ends (not-a-knot)
    q, qd, qdd = evaluate_reference(ref, t)
    assert np.abs(q - (off + amp * np.sin(np.outer(t, w)))).max() < 1e-7
    assert np.abs(qd - amp * w * np.cos(np.outer(t, w))).max() < 1e-5
    assert np.abs(qdd + amp * w**2 * np.sin(np.outer(t, w))).max() < 2e-3
    dt = 1e-4
    ev, ea = _fd_errors(*evaluate_reference(ref, 1.0 + np.arange(5001) * dt), dt)
    assert ev < 1e-6 and ea < 1e-4, (ev, ea)
    # degrees, and a clamped spline starts and ends at rest
    fdeg = _write_table(tmp_path / "qdeg.csv", "t,q1_deg,q2_deg,q3_deg",
                        np.column_stack([tt, np.degrees(rows[:, 1:])]))
    ref_deg = ReferenceSection(type="table", table_file=str(fdeg), table_spline="clamped")
    qa, qda, _ = evaluate_reference(ref_deg, tt)
    assert np.abs(qa - rows[:, 1:]).max() < 1e-12
    assert np.abs(qda[[0, -1]]).max() < 1e-12


@pytest.mark.parametrize("header, body, message", [
    ("t,a,b,c", "0,1,2,3\n1,1,2,3\n2,1,2,3\n3,1,2,3", "header 't,a,b,c'"),
    ("t,q1,q2,q3", "0,1,2,3\n1,1,2,3\n1,1,2,3\n3,1,2,3", "times must increase, t = 1"),
    ("t,q1,q2,q3", "0,1,2,3\n1,1,x,3\n2,1,2,3\n3,1,2,3", r"q.csv:4: expected 4 numbers"),
    ("t,q1,q2,q3", "0,1,2,3\n1,1,2,3", "need at least 4 rows"),
])
def test_table_errors_name_file_and_line(tmp_path, header, body, message):
    f = tmp_path / "q.csv"
    f.write_text("# c\n" + header + "\n" + body + "\n")
    with pytest.raises(ScenarioError, match=message):
        read_table(f)


def test_table_must_cover_the_run(tmp_path):
    f = _write_table(tmp_path / "q.csv", "t,q1,q2,q3", [[0, 0, 1, 1], [1, 0, 1, 1], [2, 0, 1, 1], [3, 0, 1, 1]])
    with pytest.raises(ScenarioError, match=r"covers t = 0 \.\. 3 \[s\], the run needs 0 \.\. 4"):
        evaluate_reference(ReferenceSection(type="table", table_file=str(f)), np.linspace(0, 4, 9))


def test_task_table_goes_through_ik(tmp_path):
    """A table of x, y, z: the end effector of q_d is on the spline of the table's points, J q̇_d
    is the spline's velocity, and q̇_d, q̈_d match finite differences of q_d."""
    from scipy.interpolate import CubicSpline

    arm = load_arm()
    tt = np.arange(0.0, 3.0 + 1e-9, 0.1)
    p = np.column_stack([0.3 + 0.08 * np.sin(1.7 * tt), 0.1 * np.cos(1.1 * tt), 0.6 + 0.05 * np.sin(0.9 * tt)])
    f = _write_table(tmp_path / "p.csv", "t,x,y,z", np.column_stack([tt, p]))
    ref = ReferenceSection(type="table", table_file=str(f))
    cs = CubicSpline(tt, p, axis=0)
    dt = 1e-3
    t = np.arange(0.0, 3.0, dt)
    q, qd, qdd = evaluate_reference(ref, t, arm=arm, q_start=np.array([0.1, 0.6, 0.8]))
    for i in range(0, len(t), 97):
        assert np.linalg.norm(arm.ee_position(q[i]) - cs(t[i])) < 1e-9
        assert np.allclose(arm.ee_jacobian(q[i]) @ qd[i], cs(t[i], 1), atol=1e-9)
    ev, ea = _fd_errors(q, qd, qdd, dt)
    assert ev < 1e-5 and ea < 5e-3, (ev, ea)  # q⁽³⁾ dt²/6 with the spline's jumps in p⁽³⁾ at knots


@pytest.mark.parametrize("name", ["paper-sim-taskspace", "paper-sim-taskspace-printed"])
def test_task_space_accelerations_match_finite_differences(name):
    """q̈_d = J⁻¹(p̈ − J̇ q̇_d) of the IK path against central differences of q̇_d at 1 ms (its
    truncation error q⁽⁴⁾ dt²/12 is ~1e-6 rad/s² for these 0.1 Hz paths), and q̇_d against q_d."""
    arm = load_arm()
    sc = load_scenario(name)
    t = np.arange(0.0, 10.0, DT)
    q, qd, qdd = evaluate_reference(sc.reference, t, arm=arm, q_start=np.asarray(sc.initial.q))
    ev, ea = _fd_errors(q, qd, qdd, DT)
    assert ev < 1e-5 and ea < 1e-4, (ev, ea)


def test_user_callable_is_sampled_and_checked():
    def f(t):
        return [0.1 * t, 0.5, 1.0], [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]

    t = np.linspace(0.0, 1.0, 11)
    q, qd, qdd = evaluate_callable(f, t)
    assert np.allclose(q[:, 0], 0.1 * t) and np.allclose(qd[:, 0], 0.1) and not qdd.any()
    with pytest.raises(ScenarioError, match=r"expected \(q_d, qd_d, qdd_d\).*shape \(3,\)"):
        evaluate_callable(lambda t: [0.0, 0.0, 0.0], t)
    with pytest.raises(ScenarioError, match="not finite"):
        evaluate_callable(lambda t: ([np.nan, 0, 0], [0, 0, 0], [0, 0, 0]), t)


def test_limit_check_names_joint_time_and_excess():
    """A reference that leaves the limits of one joint: the message names that joint, the first
    sample outside, the worst one and the excess, in deg and rad (asymmetric limits)."""
    lo, hi = np.array([-2.0, -0.5, 0.2]), np.array([2.0, 2.1, 2.8])
    t = np.linspace(0.0, 10.0, 10001)
    q = np.column_stack([np.zeros_like(t), 0.8 + 0.2 * np.sin(t), 1.5 + 1.4 * np.sin(2 * np.pi * t / 10)])
    check_within_limits(q[:, :2].repeat([1, 2], axis=1) * [1, 1, 0] + [0, 0, 1.0], t, lo, hi)  # inside: no error
    with pytest.raises(ScenarioError) as exc:
        check_within_limits(q, t, lo, hi, what="reference (x)")
    msg = str(exc.value)
    first = t[np.argmax(q[:, 2] > hi[2])]
    assert "joint 3" in msg and f"from t = {first:.4g} [s]" in msg and "furthest out at t = 2.5 [s]" in msg
    assert f"{np.degrees(0.1):.3g} [deg] (0.1 [rad]) above the upper limit" in msg
    with pytest.raises(ScenarioError, match=r"initial.q: joint 2 at -0.6 \[rad\].*0.1 \[rad\]\) below the lower"):
        check_within_limits([0.0, -0.6, 1.0], [0.0], lo, hi, what="initial.q")
    # the sampled reference is exactly what is checked: a limit touched, not crossed, passes
    check_within_limits(np.clip(q, lo, hi), t, lo, hi)


def test_reference_section_round_trips_new_fields():
    from hydroarm.schema import build

    ref = dataclasses.replace(ReferenceSection(), type="joint-multisine",
                              multisine_phase_rad=((0.1, 0.2, 0.3),) * 3)
    again = build(ReferenceSection, dataclasses.asdict(ref))
    assert again == ref
