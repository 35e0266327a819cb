"""Actuator friction: viscous plus smooth Coulomb (Sec. 2.2, ``b_act`` and ``d_act``).

The paper's actuator equation (Eq. 7) has a viscous term ``b_act q̇`` and lumps the rest of the
friction into the unknown ``d_act``. hydroarm models seal friction as

    F_f(v) = b v + F_c tanh(v / v_c)

in the actuator's own coordinate (N and m/s for the cylinder, N·m and rad/s for a rotary). The
tanh replaces sign(v) so that the force is smooth; its largest slope is b + F_c / v_c, which the
simulator's step must resolve together with the joint inertia (docs/parameters.md). The law is
the compiled scalar :func:`friction_force`, which the actuator kernel calls and
:meth:`Friction.force` wraps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hydroarm.actuators import _validate as v
from hydroarm.actuators._ufunc import ufunc
from numba import njit


@njit(cache=True, inline="always")
def friction_force(vel, b, fc, vc):
    """F_f = b vel + F_c tanh(vel / v_c) at the velocity vel, with its sign (module docstring)."""
    return b * vel + fc * math.tanh(vel / vc)


@ufunc
def _friction_ufunc(vel, b, fc, vc):
    return friction_force(vel, b, fc, vc)


@dataclass(frozen=True)
class Friction(v.Replaceable):
    """Viscous + smooth Coulomb friction, in the actuator coordinate's units."""

    viscous: float  # [N·s/m] or [N·m·s/rad] b
    coulomb: float  # [N] or [N·m] F_c
    coulomb_velocity: float  # [m/s] or [rad/s] v_c, the tanh's velocity scale

    def __post_init__(self) -> None:
        v.nonnegative(self, "viscous", "N·s/m or N·m·s/rad")
        v.nonnegative(self, "coulomb", "N or N·m")
        v.positive(self, "coulomb_velocity", "m/s or rad/s")

    def force(self, velocity):
        """Friction force/torque opposing ``velocity`` (returned with the sign of velocity)."""
        f = _friction_ufunc(np.asarray(velocity, dtype=float), self.viscous, self.coulomb, self.coulomb_velocity)
        return f if f.ndim else float(f)

    @property
    def max_slope(self) -> float:
        """dF_f/dv at v = 0, the largest slope: b + F_c / v_c."""
        return self.viscous + self.coulomb / self.coulomb_velocity
