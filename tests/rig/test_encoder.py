"""Encoder scale: counts ↔ angle, zero at the mechanical limit, direction, quantisation."""

import math

import numpy as np
import pytest

from hydroarm.errors import ParameterError
from hydroarm.rig import EncoderScale


def test_e40h6_x4_resolution_and_zero_offset():
    enc = EncoderScale((20000,) * 3, (1, -1, 1), (math.radians(120), math.radians(120), math.radians(10)))
    assert np.allclose(enc.resolution_rad, 2 * math.pi / 20000)
    # count 0 is the mechanical limit; a quarter turn of counts moves 90 deg in each joint's direction
    assert np.allclose(np.degrees(enc.angle([0, 0, 0])), [120, 120, 10])
    assert np.allclose(np.degrees(enc.angle([-5000, 5000, 5000])), [30, 30, 100])


def test_counts_round_trip_within_one_count(rng):
    enc = EncoderScale((20000, 20000, 8000), (1, -1, 1), (2.0, 2.0, 0.2))
    for _ in range(200):
        q = rng.uniform(-2, 2, 3)
        back = enc.angle(enc.counts(q))
        err = (q - back) * np.array(enc.direction)
        assert np.all(err >= -1e-9) and np.all(err < enc.resolution_rad + 1e-12), (q, back)


@pytest.mark.parametrize("kw", [dict(counts_per_rev=(0, 1, 1)), dict(direction=(1, 0, 1)),
                                dict(zero_rad=(0.0, math.nan, 0.0)), dict(counts_per_rev=(1, 1))])
def test_bad_parameters_are_named(kw):
    with pytest.raises(ParameterError, match=next(iter(kw))):
        EncoderScale(**kw)
