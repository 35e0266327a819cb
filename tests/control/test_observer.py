"""The disturbance observer (Sec. 3.3) on an arm driven by ideal torque (no hydraulics).

The plant is integrated here with RK4 at 0.1 [ms] on ``M q̈ + C q̇ + G = τ + d`` (Pinocchio's
ABA), τ held over each 1 [ms] control period; the observer is updated once per period with the
sample and the torque applied over the period that ended at it.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from hydroarm.control import DisturbanceObserver
from hydroarm.control.observer import X, expm3

from hydroarm.analytic import PaperModel
from hydroarm.arm import load_arm
from hydroarm.errors import MeasurementError, ParameterError

DT = 1e-3  # [s] control period
H = 1e-4  # [s] plant step
G_ACC = 9.81
Q0 = np.array([0.1, 0.6, 0.8])  # the paper's initial state [rad]
QD0 = np.zeros(3)  # [rad/s] starting at rest
STEPS = round(DT / H)  # plant steps per control period


@pytest.fixture(scope="module")
def model():
    """The observer's model: the nominal arm, no payload."""
    return load_arm()


def rk4_period(plant, q, qd, tau, d, steps=STEPS, hook=None):
    """Advance the plant one control period with τ, d held; ``hook(q, qd)`` at every RK stage."""
    def f(q, qd):
        if hook is not None:
            hook(q, qd)
        return qd, plant.forward_dynamics(q, qd, tau + d)

    for _ in range(steps):
        k1q, k1v = f(q, qd)
        k2q, k2v = f(q + 0.5 * H * k1q, qd + 0.5 * H * k1v)
        k3q, k3v = f(q + 0.5 * H * k2q, qd + 0.5 * H * k2v)
        k4q, k4v = f(q + H * k3q, qd + H * k3v)
        q = q + H / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + H / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, qd


def run(plant, observer, torque, d_of_t, T, q0=Q0, qd0=QD0, before_period=None):
    """Closed loop; returns times, q, qd, d̂ and d at every sample."""
    q, qd = q0.copy(), qd0.copy()
    observer.reset(q, qd)
    ts, Q, V, D_hat, D = [], [], [], [], []
    tau = None
    for k in range(round(T / DT) + 1):
        t = k * DT
        d_hat = observer.d_hat if tau is None else observer.update(q, qd, tau)
        ts.append(t)
        Q.append(q)
        V.append(qd)
        D_hat.append(d_hat)
        D.append(d_of_t(t))
        if before_period is not None:
            before_period(t)
        tau = torque(t, q, qd)
        q, qd = rk4_period(plant, q, qd, tau, d_of_t(t))
    return np.array(ts), np.array(Q), np.array(V), np.array(D_hat), np.array(D)


def hold_torque(model, q_hold, kp=(800.0, 2000.0, 300.0), kd=(80.0, 200.0, 15.0)):
    """PD about q_hold plus the model's gravity (the model has no payload)."""
    kp, kd = np.array(kp), np.array(kd)

    def torque(t, q, qd):
        return model.gravity(q) + kp * (q_hold - q) - kd * qd

    return torque


# ---- the matrix exponential ---------------------------------------------------------------------------


def test_expm3_equals_scipy(rng):
    for scale in (1e-6, 1e-3, 0.1, 0.49, 0.51, 1.0, 3.0, 7.0):  # general matrices
        for _ in range(20):
            A = rng.normal(size=(3, 3)) * scale
            want = sla.expm(A)
            assert np.allclose(expm3(A), want, rtol=1e-11, atol=1e-13 * np.abs(want).max()), (scale, A)
    for _ in range(200):  # the observer's matrices −α dt X M⁻¹, M SPD, α dt over 9 decades
        B = rng.normal(size=(3, 3))
        M = B @ B.T + 0.05 * np.eye(3)
        A = -10 ** rng.uniform(-6, 3) * X @ np.linalg.inv(M)
        assert np.allclose(expm3(A), sla.expm(A), rtol=1e-10, atol=1e-12), A


# ---- Sec. 3.3: the estimate obeys d/dt d̂ = L (d − d̂) with p = α X q̇ -------------------------------


def test_corrected_observer_satisfies_the_error_identity(model, rng):
    """Continuous time, random states: d/dt d̂ = ż + (∂p/∂q̇) q̈ equals L (d − d̂) to round-off."""
    alpha = 17.0
    for _ in range(200):
        q = rng.uniform(model.lower_limits, model.upper_limits)
        qd = rng.uniform(-2, 2, 3)
        tau = rng.uniform(-100, 100, 3)
        d = rng.uniform(-50, 50, 3)
        z = rng.uniform(-50, 50, 3)
        M = model.mass_matrix(q)
        L = alpha * X @ np.linalg.inv(M)
        p = alpha * X @ qd
        qdd = model.forward_dynamics(q, qd, tau + d)  # the plant's acceleration
        z_dot = -L @ z + L @ (model.nonlinear_effects(q, qd) - tau - p)
        d_hat_dot = z_dot + alpha * X @ qdd  # p depends on q̇ only: ∂p/∂q = 0
        want = L @ (d - (z + p))
        assert np.allclose(d_hat_dot, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_printed_variant_fails_to_track_on_a_moving_arm_where_the_corrected_one_does(model):
    """The seed's p = α X q̈ (erratum): with the true q̈ given it still misses a constant load."""
    d = np.array([2.0, -15.0, 4.0])
    q_ref = lambda t: Q0 + np.array([0.4, 0.3, 0.4]) * np.sin(2 * np.pi * t / 1.5)  # noqa: E731
    kp, kd = np.array([800.0, 2000.0, 300.0]), np.array([80.0, 200.0, 15.0])

    def torque(t, q, qd):
        return model.gravity(q) + kp * (q_ref(t) - q) - kd * qd

    errors = {}
    for variant in ("corrected", "printed"):
        obs = DisturbanceObserver(model, alpha=40.0, dt=DT, variant=variant)
        q, qd = Q0.copy(), np.zeros(3)
        obs.reset(q, qd)
        tau = torque(0.0, q, qd)
        est = []
        for k in range(1, 3001):
            q, qd = rk4_period(model, q, qd, tau, d)
            qdd = model.forward_dynamics(q, qd, tau + d)  # the true acceleration at the sample
            est.append(obs.update(q, qd, tau, qdd=qdd))
            tau = torque(k * DT, q, qd)
        errors[variant] = np.abs(np.array(est[1500:]) - d).max()
    assert errors["corrected"] < 1e-3 * np.abs(d).max(), errors
    assert errors["printed"] > 0.5 * np.abs(d).max(), errors


# ---- a constant external torque, estimated at the rate α implies -------------------


@pytest.mark.parametrize("method", ["exact", "implicit"])
def test_constant_torque_on_an_arm_at_rest_follows_the_closed_form(model, method):
    """At rest M is constant, so e(t) = d − d̂(t) = exp(−α X M⁻¹ t) d exactly (exact method) and
    (I + α X M⁻¹ dt)^(−k) d for backward Euler."""
    alpha = 20.0
    d = np.array([3.0, -12.0, 5.0])
    obs = DisturbanceObserver(model, alpha, DT, method=method)
    t, Q, V, D_hat, _ = run(model, obs, lambda t, q, qd: model.gravity(Q0) - d, lambda t: d, T=1.0)
    assert np.abs(Q - Q0).max() < 1e-10 and np.abs(V).max() < 1e-9  # the plant did stay at rest
    L = alpha * X @ np.linalg.inv(model.mass_matrix(Q0))
    if method == "exact":
        want = np.array([d - sla.expm(-L * tk) @ d for tk in t])
    else:
        step = np.linalg.inv(np.eye(3) + L * DT)
        want = np.array([d - np.linalg.matrix_power(step, k) @ d for k in range(len(t))])
    assert np.abs(D_hat - want).max() < 1e-8 * np.abs(d).max()
    assert np.abs(D_hat[-1] - d).max() < 1e-2 * np.abs(d).max()  # and it converged


def test_error_modes_decay_at_the_eigenvalues_of_alpha_X_Minv(model):
    """Modal error coordinates decay as exp(−λ t), λ = α eig(X M⁻¹): first order, rate ∝ α."""
    d = np.array([3.0, -12.0, 5.0])
    rates = {}
    for alpha in (10.0, 40.0):
        obs = DisturbanceObserver(model, alpha, DT)
        t, _, _, D_hat, _ = run(model, obs, lambda t, q, qd: model.gravity(Q0) - d, lambda t: d, T=0.3)
        lam, V = np.linalg.eig(alpha * X @ np.linalg.inv(model.mass_matrix(Q0)))
        assert np.allclose(lam.imag, 0) and (lam.real > 0).all()
        lam, V = lam.real, V.real
        modal = np.linalg.solve(V, (d - D_hat).T).T  # shape (n, 3)
        fitted = []
        for i in range(3):
            keep = np.abs(modal[:, i]) > 1e-9 * np.abs(modal[0, i])
            slope = np.polyfit(t[keep], np.log(np.abs(modal[keep, i])), 1)[0]
            fitted.append(-slope)
        assert np.allclose(fitted, lam, rtol=1e-6), (fitted, lam)
        rates[alpha] = np.sort(lam)
    assert np.allclose(rates[40.0], 4 * rates[10.0])


def test_constant_torque_on_a_moving_arm_matches_the_linear_error_dynamics(model):
    """While the arm moves, e = d − d̂ follows ė = −α X M(q(t))⁻¹ e along the trajectory."""
    alpha = 30.0
    d = np.array([4.0, -20.0, 6.0])
    q_ref = lambda t: Q0 + np.array([0.5, 0.3, 0.4]) * np.sin(2 * np.pi * t / 2.0)  # noqa: E731
    kp, kd = np.array([800.0, 2000.0, 300.0]), np.array([80.0, 200.0, 15.0])
    obs = DisturbanceObserver(model, alpha, DT)
    q, qd = Q0.copy(), np.zeros(3)
    obs.reset(q, qd)
    e_ref = d.copy()  # continuous error, integrated along the plant's own RK4 stages
    max_dev, moved = 0.0, 0.0
    tau = model.gravity(q)
    for k in range(1, 2001):
        # integrate plant and error ODE together with the same RK4 steps
        for _ in range(round(DT / H)):
            def f(q, qd, e, tau=tau):
                L = alpha * X @ np.linalg.inv(model.mass_matrix(q))
                return qd, model.forward_dynamics(q, qd, tau + d), -L @ e

            k1 = f(q, qd, e_ref)
            k2 = f(q + 0.5 * H * k1[0], qd + 0.5 * H * k1[1], e_ref + 0.5 * H * k1[2])
            k3 = f(q + 0.5 * H * k2[0], qd + 0.5 * H * k2[1], e_ref + 0.5 * H * k2[2])
            k4 = f(q + H * k3[0], qd + H * k3[1], e_ref + H * k3[2])
            q = q + H / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            qd = qd + H / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            e_ref = e_ref + H / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        e = d - obs.update(q, qd, tau)
        max_dev = max(max_dev, np.abs(e - e_ref).max())
        moved = max(moved, np.abs(q - Q0).max())
        tau = model.gravity(q) + kp * (q_ref(k * DT) - q) - kd * qd
    assert moved > 0.25  # the arm really moved
    assert np.abs(e_ref).max() < 1e-3 * np.abs(d).max()  # the reference error decayed
    assert max_dev < 1e-4 * np.abs(d).max(), max_dev  # second order in dt: ~2e-6 relative
    assert np.abs(e).max() < 1e-4 * np.abs(d).max()


# ---- a payload step is estimated as its gravity torque -----------------------------------


def test_payload_step_is_estimated_as_the_payload_gravity_torque(model):
    """20 kg at the end effector of the plant only, from t = 0.5 s; after settling d̂ equals
    J_ee(q)ᵀ (0, 0, −m g) within 2 %: positive on joints 2 and 3 for this pose (the weight pulls
    the arm down), zero on the base yaw."""
    plant = load_arm()
    m = 20.0
    obs = DisturbanceObserver(model, alpha=50.0, dt=DT)

    def before_period(t):
        if t >= 0.5 and plant.payload_kg != m:
            plant.set_payload(m)

    t, Q, V, D_hat, _ = run(plant, obs, hold_torque(model, Q0), lambda t: np.zeros(3), T=3.5,
                            before_period=before_period)
    pre = t < 0.5
    assert np.abs(D_hat[pre]).max() < 1e-6  # no payload, no estimate
    q_end = Q[-1]
    assert np.abs(V[-1]).max() < 1e-4 and np.abs(q_end - Q0).max() > 0.01  # it sagged and settled
    want = plant.ee_jacobian(q_end).T @ np.array([0.0, 0.0, -m * G_ACC])
    assert want[1] > 50 and want[2] > 10 and abs(want[0]) < 1e-9
    got = D_hat[-1]
    assert abs(got[0]) < 0.02 * np.abs(want).max()
    assert np.allclose(got[1:], want[1:], rtol=0.02), (got, want)
    # the closed form is the plant's gravity difference (the model has no payload)
    assert np.allclose(want, model.gravity(q_end) - plant.gravity(q_end), rtol=1e-9, atol=1e-9)
    # settled well before the end: the last 0.5 s are all within 2 %
    late = t > 3.0
    assert np.abs(D_hat[late, 1:] - want[1:]).max() < 0.02 * np.abs(want[1:]).min()


# ---- discretisation -------------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["exact", "implicit"])
def test_stable_where_forward_euler_diverges(model, method):
    """α dt λ_max ≈ 75: explicit Euler on ż explodes, the chosen discretisations converge."""
    alpha = 1e4
    d = np.array([1.0, -2.0, 3.0])
    tau = model.gravity(Q0) - d
    obs = DisturbanceObserver(model, alpha, DT, method=method)
    obs.reset(Q0, np.zeros(3))
    for _ in range(200):
        d_hat = obs.update(Q0, np.zeros(3), tau)
    assert np.allclose(d_hat, d, rtol=1e-9)
    # forward Euler, written out: z += dt (−L z + L w)
    L = alpha * X @ np.linalg.inv(model.mass_matrix(Q0))
    assert np.abs(np.linalg.eigvals(np.eye(3) - DT * L)).max() > 1
    z, w = np.zeros(3), model.gravity(Q0) - tau
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(200):
            z = z + DT * (-L @ z + L @ w)
    assert not np.isfinite(z).all() or np.abs(z).max() > 1e6


def test_model_without_nonlinear_effects_uses_coriolis_and_gravity(point_mass_arm, rng):
    """A PaperModel (no nonlinear_effects) and Pinocchio on the same point-mass arm agree."""
    a = DisturbanceObserver(point_mass_arm, 25.0, DT)
    b = DisturbanceObserver(PaperModel("corrected"), 25.0, DT)
    q, qd = Q0.copy(), np.zeros(3)
    a.reset(q, qd)
    b.reset(q, qd)
    for _ in range(100):
        q = q + rng.normal(0, 0.01, 3)
        qd = rng.normal(0, 0.5, 3)
        tau = rng.uniform(-50, 50, 3)
        assert np.allclose(a.update(q, qd, tau), b.update(q, qd, tau), rtol=1e-8, atol=1e-8)


# ---- degenerate inputs --------------------------------------------------------------------------------


def test_parameter_and_measurement_errors(model):
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ParameterError, match="alpha"):
            DisturbanceObserver(model, bad, DT)
        with pytest.raises(ParameterError, match="dt"):
            DisturbanceObserver(model, 1.0, bad)
    with pytest.raises(ParameterError, match="method"):
        DisturbanceObserver(model, 1.0, DT, method="rk4")
    with pytest.raises(ParameterError, match="variant"):
        DisturbanceObserver(model, 1.0, DT, variant="qdd")
    with pytest.raises(ParameterError, match="mass_matrix"):
        DisturbanceObserver(object(), 1.0, DT)
    obs = DisturbanceObserver(model, 10.0, DT)
    obs.reset(Q0, np.zeros(3))
    with pytest.raises(MeasurementError, match="not finite"):
        obs.update(Q0, np.array([0.0, np.nan, 0.0]), np.zeros(3))
    with pytest.raises(MeasurementError, match="shape"):
        obs.update(Q0, np.zeros(2), np.zeros(3))
    with pytest.raises(MeasurementError, match="qd"):
        obs.reset(Q0, [0.0, np.inf, 0.0])


def test_precomputed_model_terms_give_the_same_estimate(model, rng):
    a = DisturbanceObserver(model, 20.0, DT)
    b = DisturbanceObserver(model, 20.0, DT)
    a.reset(Q0, np.zeros(3))
    b.reset(Q0, np.zeros(3))
    for _ in range(20):
        q = Q0 + rng.normal(0, 0.05, 3)
        qd = rng.normal(0, 0.5, 3)
        tau = rng.uniform(-50, 50, 3)
        got = b.update(q, qd, tau, M=model.mass_matrix(q), n=model.nonlinear_effects(q, qd))
        assert np.array_equal(a.update(q, qd, tau), got)
    with pytest.raises(MeasurementError, match="shape"):
        b.update(Q0, np.zeros(3), np.zeros(3), M=np.eye(2))


def test_reset_sets_the_initial_estimate(model):
    obs = DisturbanceObserver(model, 10.0, DT)
    with pytest.raises(ParameterError, match="before reset"):
        obs.update(Q0, np.zeros(3), np.zeros(3))
    obs.reset(Q0, np.array([0.3, -0.2, 0.1]), d_hat=[1.0, 2.0, 3.0])
    assert np.array_equal(obs.d_hat, [1.0, 2.0, 3.0])
    obs.reset(Q0, np.array([0.3, -0.2, 0.1]))
    assert np.array_equal(obs.d_hat, np.zeros(3))
