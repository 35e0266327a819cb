"""Pressure ADC: 16-bit over the sensor span, clipping, noise."""

import numpy as np
import pytest

from hydroarm.errors import ParameterError
from hydroarm.rig import AdcModel


def test_sixteen_bits_over_250_bar():
    adc = AdcModel(16, 0.0, 250e5)
    assert adc.lsb_Pa == pytest.approx(250e5 / 65535)
    p = np.linspace(0, 250e5, 1001)
    err = adc.measure(p) - p
    assert np.abs(err).max() <= adc.lsb_Pa / 2 + 1e-6
    assert np.array_equal(adc.codes([-1e5, 300e5]), [0, 65535])  # clipped to the span


def test_noise_is_seeded_and_has_its_std():
    adc = AdcModel(16, 0.0, 250e5, noise_Pa=2e4)
    p = np.full(20000, 50e5)
    a = adc.measure(p, np.random.default_rng(3))
    b = adc.measure(p, np.random.default_rng(3))
    assert np.array_equal(a, b)
    assert np.std(a) == pytest.approx(2e4, rel=0.05)


def test_bad_span():
    with pytest.raises(ParameterError, match="lo_Pa < hi_Pa"):
        AdcModel(16, 1.0, 1.0)
