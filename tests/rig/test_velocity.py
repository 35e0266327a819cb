"""Velocity from encoder angles: converges on a ramp, uses the time stamps, holds on repeats."""

import numpy as np
import pytest

from hydroarm.rig import VelocityEstimator


def test_ramp_converges_and_lost_samples_do_not_double_it():
    est = VelocityEstimator(40.0)
    v = np.array([0.5, -1.0, 2.0])
    for k in range(200):
        if k % 7 == 3:
            continue  # a lost sample: the next difference spans 2 periods
        out = est.update(k * 1e-3, v * k * 1e-3)
    assert np.allclose(out, v, rtol=1e-6)


def test_repeated_sample_keeps_the_estimate():
    est = VelocityEstimator(40.0)
    est.update(0.0, np.zeros(3))
    a = est.update(1e-3, np.full(3, 1e-3))
    b = est.update(1e-3, np.full(3, 5.0))  # same time stamp: ignored
    assert np.array_equal(a, b)
    assert a[0] == pytest.approx((1.0 - np.exp(-2 * np.pi * 40 * 1e-3)) * 1.0)
