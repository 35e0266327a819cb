"""The valve's metering-edge orifice law, regularised near zero pressure drop (Eq. 11–12).

The paper's flow law (Eq. 11–12) is turbulent, ``Q ∝ sqrt(ΔP)``. Its slope dQ/dΔP is infinite at
ΔP = 0, which makes the chamber equations infinitely stiff whenever a chamber pressure reaches Ps
or Pr with the valve open (a blocked actuator driven to its stop does exactly that); a
fixed-step integrator then oscillates or produces NaN. Real orifices are laminar at small ΔP
(Simscape's *Orifice* blocks switch at a critical pressure for the same reason). hydroarm keeps the
printed law exactly for |ΔP| ≥ p_t (the transition pressure) and uses an odd quintic below it:

    root(ΔP) = sign(ΔP) sqrt(|ΔP|)                       for |ΔP| ≥ p_t      (Eq. 11–12 as printed)
    root(ΔP) = sqrt(p_t) · g(ΔP / p_t),  g(s) = (45 s − 18 s³ + 5 s⁵) / 32     for |ΔP| < p_t

g matches sqrt at s = 1 in value, first and second derivative (C²), is odd (a reversed pressure
drop reverses the flow, as a real orifice does) and strictly increasing, with slope
45/32 / sqrt(p_t) at zero. Because the printed law is used unchanged above p_t, the regularised
law equals it to rounding error there (to 1e-6 relative above 10 p_t at the least).

The law is written once, as the compiled scalar function :func:`orifice_root` that the valve's
flow law (:mod:`hydroarm.actuators.servo_valve`), and through it the actuator kernel, call;
:meth:`Orifice.root` is its numpy ufunc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hydroarm.actuators import _validate as v
from hydroarm.actuators._ufunc import ufunc
from numba import njit

#: g'(0): slope of the normalised laminar polynomial at zero pressure drop.
LAMINAR_SLOPE_COEFF = 45.0 / 32.0


@njit(cache=True, inline="always")
def orifice_root(dp, pt):
    """Regularised signed square root of the pressure drop ``dp`` [√Pa] for the transition
    pressure ``pt`` [Pa]: sqrt above p_t, the C² odd quintic below (the Eq. 11–12 factor)."""
    a = abs(dp)
    if a >= pt:
        r = math.sqrt(a)
    else:
        s = a / pt
        s2 = s * s
        r = math.sqrt(pt) * s * (45.0 - 18.0 * s2 + 5.0 * s2 * s2) * 0.03125  # g(s), 1/32 = 0.03125
    return r if dp >= 0.0 else -r


@ufunc
def _root_ufunc(dp, pt):
    return orifice_root(dp, pt)


def _ret(a: np.ndarray):
    return a if a.ndim else float(a)


@dataclass(frozen=True)
class Orifice(v.Replaceable):
    """Turbulent orifice with a C² laminar region below ``transition_pressure``."""

    transition_pressure: float = 5.0e5  # [Pa] p_t, laminar below (see docs/parameters.md)

    def __post_init__(self) -> None:
        v.positive(self, "transition_pressure", "Pa")

    def root(self, dp):
        """Regularised signed square root of the pressure drop [√Pa] (the Eq. 11–12 factor)."""
        return _ret(_root_ufunc(np.asarray(dp, dtype=float), self.transition_pressure))

    @staticmethod
    def root_printed(dp):
        """The printed law's factor sign(ΔP) sqrt(|ΔP|) [√Pa], unregularised."""
        dp = np.asarray(dp, dtype=float)
        return _ret(np.sign(dp) * np.sqrt(np.abs(dp)))

    @property
    def laminar_slope(self) -> float:
        """d root / dΔP at ΔP = 0 [1/√Pa]: 45/32 / sqrt(p_t)."""
        return LAMINAR_SLOPE_COEFF / float(np.sqrt(self.transition_pressure))
