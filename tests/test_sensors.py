"""The one sensor model (hydroarm.sensors): the filtered-difference velocity estimate against its
closed form, the encoder quantisation against the rig's EncoderScale, the noise stream.

The velocity estimate is the linear recursion v_k = (1 − α) v_{k−1} + α (q_k − q_{k−1}) / Δt,
α = 1 − exp(−2π f_c Δt), v_0 = 0. Its closed forms: on a ramp q = q0 + a t,
v_k = a (1 − (1 − α)^k); on q = A sin(ω t + φ), the steady state Im(A H(e^{iωΔt}) e^{i(ωt_k + φ)})
with H(z) = α (1 − z⁻¹) / (Δt (1 − (1 − α) z⁻¹)), plus the transient (v_1 − v^ss_1)(1 − α)^{k−1}.
These fail on: α = exp(−ω_c Δt) (the filter's complement), a gain from the cutoff in Hz instead
of rad/s, a missing 1/Δt, a difference over two samples, a first sample primed with anything but
itself (v_1 ≠ α (q_1 − q_0)/Δt), the estimator fed the true angle instead of the measured one,
and a fixed Δt where the time stamps are uneven.
"""

import math

import numpy as np
import pytest

from hydroarm.rig.encoder import EncoderScale
from hydroarm.sensors import SensorModel, VelocityEstimator

FC = 27.0  # [Hz] not the default 40, so a default that leaks in shows


def _state(q, qd=(0.0, 0.0, 0.0)):
    x = np.zeros(12)
    x[0:3], x[3:6] = q, qd
    x[6:12] = np.linspace(2e6, 7e6, 6)
    return x


def _estimated(t, q_of_t):
    sm = SensorModel(velocity="filtered-difference", velocity_cutoff_hz=FC)
    return np.array([sm.measure(tk, _state(q_of_t(tk)))[1] for tk in t])


def test_ramp_transient_is_the_closed_form():
    dt = 1e-3
    a = np.array([0.4, -1.3, 2.2])
    t = np.arange(60) * dt
    v = _estimated(t, lambda tk: np.array([0.1, 0.6, 0.8]) + a * tk)
    alpha = 1.0 - math.exp(-2 * math.pi * FC * dt)
    k = np.arange(60)[:, None]
    assert np.allclose(v, a * (1.0 - (1.0 - alpha) ** k), rtol=1e-9, atol=1e-12)


def test_sine_is_the_discrete_filter_response():
    dt = 1e-3
    A = np.array([0.3, 0.05, 0.7])
    w = 2 * np.pi * np.array([0.7, 3.1, 11.0])
    phi = np.array([0.2, -1.0, 2.5])
    n = 400
    t = np.arange(n) * dt
    v = _estimated(t, lambda tk: A * np.sin(w * tk + phi))
    alpha = 1.0 - math.exp(-2 * math.pi * FC * dt)
    z = np.exp(1j * w * dt)
    H = alpha * (1 - 1 / z) / (dt * (1 - (1 - alpha) / z))
    vss = np.imag(A * H * np.exp(1j * (w * t[:, None] + phi)))
    q = A * np.sin(w * t[:, None] + phi)
    v1 = alpha * (q[1] - q[0]) / dt
    k = np.arange(n)[:, None]
    closed = vss + (v1 - vss[1]) * (1 - alpha) ** (k - 1.0)
    closed[0] = 0.0
    assert np.allclose(v, closed, rtol=1e-7, atol=1e-10)
    # and it is a velocity: at low frequency the estimate is q̇ delayed, within a few per cent
    assert np.abs(v[-100:, 0] - (A * w * np.cos(w * t[:, None] + phi))[-100:, 0]).max() < 0.05 * A[0] * w[0]


def test_uneven_time_stamps_use_their_own_interval():
    """A lost sample (Δt = 2 periods) neither doubles the step nor uses the nominal α."""
    a = np.array([0.5, -1.0, 2.0])
    t = [0.0, 1e-3, 3e-3, 4e-3]
    est = VelocityEstimator(FC)
    out = [est.update(tk, a * tk) for tk in t]
    v = 0.0
    for k in range(1, 4):
        dt = t[k] - t[k - 1]
        v = v + (1 - math.exp(-2 * math.pi * FC * dt)) * (a - v)
        assert np.allclose(out[k], v, rtol=1e-12)


def test_estimate_uses_the_measured_quantised_angle():
    """With encoders the estimate differentiates the counts, not the true angle: a motion below
    one count gives no velocity at all."""
    enc = EncoderScale((20000,) * 3, (1, -1, 1), (0.3, -0.2, 1.1))
    sm = SensorModel(encoder=enc, velocity="filtered-difference", velocity_cutoff_hz=FC)
    res = enc.resolution_rad
    q0 = np.array([0.3, -0.2, 1.1]) + res * np.array([10.3, -4.6, 7.2])
    for k in range(5):
        qk, vk, _ = sm.measure(k * 1e-3, _state(q0 + 0.2 * res * k / 5))
        assert np.array_equal(vk, np.zeros(3))
        assert np.array_equal(qk, enc.angle(enc.counts(q0 + 0.2 * res * k / 5)))


@pytest.mark.parametrize("direction", [(1, 1, 1), (1, -1, -1)])
def test_encoder_quantisation_is_the_rig_encoders(direction):
    rng = np.random.default_rng(5)
    enc = EncoderScale((20000, 8000, 4096), direction, (1.5, -0.4, 0.2))
    sm = SensorModel(encoder=enc)
    for _ in range(200):
        q = rng.uniform(-2.0, 2.0, 3)
        qm, _, _ = sm.measure(0.0, _state(q))
        assert np.array_equal(qm, enc.angle(enc.counts(q)))
        assert np.all(np.abs(qm - q) <= enc.resolution_rad * (1 + 1e-9))


def test_noise_stream_is_twelve_normals_a_sample():
    """Same seed, same stream, whatever the block size the model draws in: sample k's noise is
    rows 12k … 12k+11 of the seed's stream (q, q̇, p)."""
    sig = (1e-3, 2e-2, 3e3)
    sm = SensorModel(angle_noise_rad=sig[0], velocity_noise_rad_s=sig[1], pressure_noise_Pa=sig[2], seed=9)
    x = _state([0.1, 0.2, 0.3], [0.4, 0.5, 0.6])
    noise = np.random.default_rng(9).standard_normal((1500, 12))
    for k in range(1500):
        q, v, p = sm.measure(k * 1e-3, x)
        if k in (0, 1, 1023, 1024, 1499):
            assert np.allclose(q, x[0:3] + sig[0] * noise[k, 0:3], rtol=0, atol=1e-15)
            assert np.allclose(v, x[3:6] + sig[1] * noise[k, 3:6], rtol=0, atol=1e-15)
            assert np.allclose(p, x[6:12] + sig[2] * noise[k, 6:12], rtol=0, atol=1e-8)
    sm.reset()
    assert np.array_equal(sm.measure(0.0, x)[0], x[0:3] + sig[0] * noise[0, 0:3])
