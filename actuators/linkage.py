"""Hinge linkage between the elbow cylinder and joint 3 (Sec. 2.1, Eq. 3–6, Fig. 2).

The cylinder is pinned at distance d1 from the elbow axis on the upper arm and its rod at
distance d2 on the forearm; q3 is the elbow angle relative to the upper arm (q3 = 0: forearm in
line). The pin-to-pin length is

    L(q3) = d3 + d0 = sqrt(d1² + d2² − 2 d1 d2 cos(π − q3))             (Eq. 3)
          = sqrt(d1² + d2² + 2 d1 d2 cos q3)

with d0 the fully retracted length, so the stroke is y = d3 = L(q3) − d0, and

    J_a3 = dy/dq3 = −d1 d2 sin(π − q3) / L(q3) = −d1 d2 sin q3 / L        (Eq. 4)
    q3(y) = π − arccos((d1² + d2² − (y + d0)²) / (2 d1 d2))               (Eq. 3 inverted)
    τ3 = J_a3 F3                                                           (Eq. 5)

Sign: on 0 < q3 < π, L decreases as q3 grows, so **J_a3 < 0**: extending the piston (ẏ > 0,
positive force F) closes the elbow angle. The torque law τ3 = J_a3 F is the virtual-work dual of
ẏ = J_a3 q̇3 (τ3 q̇3 = F ẏ), so the signs of force and torque stay consistent. The seed prints
Eq. 4 without the minus sign (docs/paper-notes.md).

Eq. 3 and Eq. 4 are written once, as the compiled scalar functions :func:`hinge_length` and
:func:`hinge_jacobian`; the actuator kernel (:mod:`hydroarm.actuators.kernel`), the controllers'
kernels and :class:`HingeLinkage` (through numpy ufuncs built from them) all call these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hydroarm.actuators import _validate as v
from hydroarm.actuators._ufunc import ufunc
from numba import njit


@njit(cache=True, inline="always")
def hinge_length(q3, d1, d2):
    """Pin-to-pin length L(q3) [m] (Eq. 3, with cos(π − q3) = −cos q3)."""
    return math.sqrt(d1 * d1 + d2 * d2 + 2.0 * d1 * d2 * math.cos(q3))  # Eq. 3


@njit(cache=True, inline="always")
def hinge_jacobian(q3, d1, d2, length):
    """J_a3 = dy/dq3 [m/rad] at q3 where the pin-to-pin length is ``length`` (Eq. 4, < 0 on 0 < q3 < π)."""
    return -d1 * d2 * math.sin(q3) / length  # Eq. 4, sin(π − q3) = sin q3


@ufunc
def _length_ufunc(q3, d1, d2):
    return hinge_length(q3, d1, d2)


@ufunc
def _jacobian_ufunc(q3, d1, d2):
    return hinge_jacobian(q3, d1, d2, hinge_length(q3, d1, d2))


def _ret(a: np.ndarray):
    return a if a.ndim else float(a)


@dataclass(frozen=True)
class HingeLinkage(v.Replaceable):
    """Triangle d1–d2–L of the elbow cylinder (Eq. 3–6)."""

    d0: float  # [m] pin-to-pin length fully retracted (y = 0)
    d1: float  # [m] elbow axis to the cylinder's pin on the upper arm
    d2: float  # [m] elbow axis to the rod's pin on the forearm

    def __post_init__(self) -> None:
        d0 = v.positive(self, "d0", "m")
        d1 = v.positive(self, "d1", "m")
        d2 = v.positive(self, "d2", "m")
        if not abs(d1 - d2) <= d0 < d1 + d2:
            v.fail(
                self,
                f"need |d1 − d2| <= d0 < d1 + d2 (the retracted cylinder must fit the "
                f"triangle), got d0={d0!r} [m], d1={d1!r} [m], d2={d2!r} [m]",
            )

    @classmethod
    def covering(cls, q3_min: float, q3_max: float, d1: float, d2: float) -> HingeLinkage:
        """The linkage whose y = 0 is at ``q3_max`` (d0 = L(q3_max)); see :meth:`stroke_between`."""
        if not 0.0 < q3_min < q3_max < math.pi:
            from hydroarm.errors import ParameterError

            raise ParameterError(
                f"HingeLinkage.covering: need 0 < q3_min < q3_max < π, got "
                f"{q3_min=!r} [rad], {q3_max=!r} [rad]"
            )
        return cls(d0=float(hinge_length(q3_max, d1, d2)), d1=d1, d2=d2)

    def length(self, q3):
        """Pin-to-pin length L(q3) = y + d0 [m] (Eq. 3)."""
        q3 = np.asarray(q3, dtype=float)
        if not q3.ndim:  # a float: the scalar law itself (no ufunc to build)
            return float(hinge_length(float(q3), self.d1, self.d2))
        return _length_ufunc(q3, self.d1, self.d2)

    def position(self, q3):
        """Stroke y(q3) = L(q3) − d0 [m] (Eq. 3)."""
        return _ret(np.asarray(self.length(q3)) - self.d0)

    def joint_angle(self, y):
        """q3(y) ∈ [0, π] [rad], the inverse of :meth:`position` (Eq. 3)."""
        L = np.asarray(y, dtype=float) + self.d0
        d1, d2 = self.d1, self.d2
        c = np.clip((d1 * d1 + d2 * d2 - L * L) / (2.0 * d1 * d2), -1.0, 1.0)
        return _ret(np.pi - np.arccos(c))

    def jacobian(self, q3):
        """J_a3 = dy/dq3 [m/rad] (Eq. 4 with its minus sign): < 0 on 0 < q3 < π."""
        q3 = np.asarray(q3, dtype=float)
        if not q3.ndim:
            q, d1, d2 = float(q3), self.d1, self.d2
            return float(hinge_jacobian(q, d1, d2, hinge_length(q, d1, d2)))
        return _jacobian_ufunc(q3, self.d1, self.d2)

    def jacobian_derivative(self, q3):
        """dJ_a3/dq3 [m/rad²], for controllers that differentiate J_a3 along a trajectory."""
        q3 = np.asarray(q3, dtype=float)
        L = np.asarray(self.length(q3))
        J = np.asarray(self.jacobian(q3))
        # J L = −d1 d2 sin q3  →  J' L + J L' = −d1 d2 cos q3, with L' = J
        return _ret((-self.d1 * self.d2 * np.cos(q3) - J * J) / L)

    def joint_torque(self, q3, force):
        """τ3 = J_a3 F [N·m] (Eq. 5)."""
        return _ret(np.asarray(self.jacobian(q3)) * np.asarray(force, dtype=float))

    def stroke_between(self, q3_min: float, q3_max: float) -> float:
        """Stroke needed to move from q3_max (y = 0 if built by :meth:`covering`) to q3_min [m]."""
        return float(self.length(q3_min) - self.length(q3_max))
