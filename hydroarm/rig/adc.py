"""Analog-to-digital conversion of the pressure sensors: range, resolution and noise.

A pressure transducer read by a ``bits``-bit ADC over the sensor's span ``[lo, hi]`` [Pa] has a
step of ``(hi − lo) / (2**bits − 1)`` (16 bits over 0–250 bar: 38 [Pa], 0.38 [mbar]); values
outside the span clip to its ends (the conversion is
:func:`hydroarm.sensors.adc_code`). White noise (std ``noise_Pa``, seeded by the caller) is added
before the conversion, as on a real front end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydroarm.errors import ParameterError
from hydroarm.sensors import adc_code

__all__ = ["AdcModel"]


@dataclass(frozen=True)
class AdcModel:
    """A ``bits``-bit converter over ``[lo_Pa, hi_Pa]`` with input noise ``noise_Pa``."""

    bits: int = 16  # [-] resolution
    lo_Pa: float = 0.0  # [Pa] bottom of the sensor span
    hi_Pa: float = 250e5  # [Pa] top of the sensor span (250 bar)
    noise_Pa: float = 0.0  # [Pa] white noise std before conversion

    def __post_init__(self) -> None:
        if isinstance(self.bits, bool) or int(self.bits) != self.bits or not 1 <= self.bits <= 32:
            raise ParameterError(f"AdcModel.bits must be an integer in [1, 32], got {self.bits!r}")
        if not (math.isfinite(self.lo_Pa) and math.isfinite(self.hi_Pa) and self.lo_Pa < self.hi_Pa):
            raise ParameterError(f"AdcModel needs lo_Pa < hi_Pa (finite), got {self.lo_Pa=} {self.hi_Pa=}")
        if not (math.isfinite(self.noise_Pa) and self.noise_Pa >= 0.0):
            raise ParameterError(f"AdcModel.noise_Pa must be >= 0 [Pa], got {self.noise_Pa!r}")

    @property
    def lsb_Pa(self) -> float:
        """One ADC step [Pa]."""
        return (self.hi_Pa - self.lo_Pa) / (2 ** int(self.bits) - 1)

    def codes(self, p, rng: np.random.Generator | None = None) -> np.ndarray:
        """ADC codes (int64, 0 … 2**bits − 1) for true pressures ``p`` [Pa]."""
        p = np.asarray(p, dtype=np.float64)
        if self.noise_Pa and rng is not None:
            p = p + self.noise_Pa * rng.standard_normal(p.shape)
        top, lo, lsb = float(2 ** int(self.bits) - 1), float(self.lo_Pa), self.lsb_Pa
        codes = np.array([adc_code(v, lo, lsb, top) for v in p.ravel().tolist()], dtype=np.int64)
        return codes.reshape(p.shape)

    def pressure(self, codes) -> np.ndarray:
        """Pressures [Pa] for ADC codes."""
        return self.lo_Pa + np.asarray(codes, dtype=np.float64) * self.lsb_Pa

    def measure(self, p, rng: np.random.Generator | None = None) -> np.ndarray:
        """Measured pressures [Pa]: noise, clipping to the span, quantisation."""
        return self.pressure(self.codes(p, rng))
