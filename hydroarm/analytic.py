"""The paper's closed-form model of the arm: Appendix A (M, C, G) and Appendix B (FK, J0).

``PaperModel(variant=...)`` offers the same method names as :class:`hydroarm.arm.Arm`
(``mass_matrix``, ``coriolis_matrix``, ``gravity``, ``ee_position``, ``ee_jacobian``):

- ``"printed"`` transcribes the seed exactly as printed. The PDF dump lost the operators between
  terms; a lost operator is read as ``+`` (the literal reading), and the printed trigonometry is
  kept (m11 in cos q2, cos q23; FK without l1; "C13 = C31").
- ``"printed-signs"`` keeps the printed terms but restores the lost minus signs so that C is the
  Christoffel matrix of the printed M. It is the printed M, C in *their own* convention (q2 from
  the horizontal, q3 of opposite sense), the evidence for the convention finding below.
- ``"corrected"`` is one consistent model in the convention of Appendix B and of G (q2 from the
  vertical, q3 relative, z up, base origin l1 below the shoulder): it equals Pinocchio on the
  point-mass URDF to round-off.

The findings (docs/paper-notes.md, tests/test_analytic.py): Appendix B and G use q2 from the
vertical, while m11 of Appendix A was written for q2 from the horizontal; the signs of C and G
were lost in the text; C31 = −C13 (the text says C13 = C31); Appendix B measures z from the
shoulder (no l1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydroarm.errors import ParameterError

__all__ = ["PaperModel", "VARIANTS", "horizontal_from_vertical"]

VARIANTS = ("printed", "printed-signs", "corrected")


def horizontal_from_vertical(q) -> tuple[np.ndarray, np.ndarray]:
    """Map joint angles of Appendix B's convention to the printed M's convention.

    Returns ``(q_h, T)`` with ``q_h = [q1, π/2 − q2, −q3]`` and ``T = ∂q_h/∂q = diag(1, −1, −1)``,
    so that ``M_vertical(q) = Tᵀ M_horizontal(q_h) T``.
    """
    q = np.asarray(q, float)
    return np.array([q[0], np.pi / 2 - q[1], -q[2]]), np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class PaperModel:
    """Appendix A/B of the paper for point masses m2, m3 at the ends of links 2 and 3."""

    variant: str = "corrected"  # one of VARIANTS
    m2: float = 5.0  # [kg] link 2 (Table 3)
    m3: float = 5.0  # [kg] link 3 (Table 3)
    l1: float = 0.3  # [m] base height (Table 3)
    l2: float = 0.5  # [m] (Table 3)
    l3: float = 0.2  # [m] (Table 3)
    g: float = 9.81  # [m/s²]

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ParameterError(f"PaperModel variant must be one of {VARIANTS}, got {self.variant!r}")
        for name in ("m2", "m3", "l2", "l3", "g"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"PaperModel.{name} must be > 0, got {getattr(self, name)!r}")

    # Appendix A ---------------------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """M(q) [kg·m²], Appendix A."""
        m2, m3, l2, l3 = self.m2, self.m3, self.l2, self.l3
        q1, q2, q3 = np.asarray(q, float)
        c3 = np.cos(q3)
        if self.variant == "corrected":
            s2, s23 = np.sin(q2), np.sin(q2 + q3)
            m11 = (m2 + m3) * l2**2 * s2**2 + 2 * m3 * l2 * l3 * s2 * s23 + m3 * l3**2 * s23**2
        else:  # as printed: m11 in cos q2, cos q23
            c2, c23 = np.cos(q2), np.cos(q2 + q3)
            m11 = m3 * l3**2 * c23**2 + 2 * m3 * l2 * l3 * c2 * c23 + (m2 + m3) * l2**2 * c2**2
        m22 = (m2 + m3) * l2**2 + 2 * m3 * l2 * l3 * c3 + m3 * l3**2
        m23 = m3 * l3**2 + m3 * l2 * l3 * c3
        m33 = m3 * l3**2
        return np.array([[m11, 0.0, 0.0], [0.0, m22, m23], [0.0, m23, m33]])

    def coriolis_matrix(self, q, v) -> np.ndarray:
        """C(q, q̇) [N·m·s], Appendix A."""
        m2, m3, l2, l3 = self.m2, self.m3, self.l2, self.l3
        q1, q2, q3 = np.asarray(q, float)
        d1, d2, d3 = np.asarray(v, float)
        s2, c2, s3 = np.sin(q2), np.cos(q2), np.sin(q3)
        s23, c23 = np.sin(q2 + q3), np.cos(q2 + q3)
        k = m3 * l2 * l3 * s3
        if self.variant == "corrected":
            # half partial derivatives of m11 = (m2+m3) l2² s2² + 2 m3 l2 l3 s2 s23 + m3 l3² s23²
            a2 = (m2 + m3) * l2**2 * s2 * c2 + m3 * l2 * l3 * (c2 * s23 + s2 * c23) + m3 * l3**2 * s23 * c23
            a3 = m3 * l2 * l3 * s2 * c23 + m3 * l3**2 * s23 * c23
            return np.array([
                [a2 * d2 + a3 * d3, a2 * d1, a3 * d1],
                [-a2 * d1, -k * d3, -k * (d2 + d3)],
                [-a3 * d1, k * d2, 0.0],
            ])
        # the printed terms; b2, b3 are the printed groups (−½ ∂m11/∂q of the printed m11)
        b11 = (m3 * l3**2 * c23 * s23 * (d2 + d3) + (m2 + m3) * l2**2 * c2 * s2 * d2
               + m3 * l2 * l3 * (s2 * c23 * d2 + c2 * s23 * (d2 + d3)))
        b2 = m3 * l3**2 * s23 * c23 + m3 * l2 * l3 * s2 * c23 + (m2 + m3) * l2**2 * s2 * c2 + m3 * l2 * l3 * c2 * s23
        b3 = m3 * l3**2 * s23 * c23 + m3 * l2 * l3 * c2 * s23
        if self.variant == "printed":  # lost operators read as '+'; "C13 = c31"
            return np.array([
                [b11, b2 * d1, b3 * d1],
                [b2 * d1, k * d3, k * d3 + k * d2],
                [b3 * d1, k * d2, 0.0],
            ])
        # "printed-signs": minus signs restored, C21, C31, C32 positive as printed
        return np.array([
            [-b11, -b2 * d1, -b3 * d1],
            [b2 * d1, -k * d3, -k * d3 - k * d2],
            [b3 * d1, k * d2, 0.0],
        ])

    def gravity(self, q) -> np.ndarray:
        """G(q) [N·m], Appendix A."""
        m2, m3, l2, l3, g = self.m2, self.m3, self.l2, self.l3, self.g
        q1, q2, q3 = np.asarray(q, float)
        s2, s23 = np.sin(q2), np.sin(q2 + q3)
        g2 = m3 * g * l3 * s23 + (m2 + m3) * g * l2 * s2
        g3 = m3 * g * l3 * s23
        if self.variant == "corrected":  # G = ∂U/∂q with U = Σ m g z, z = l1 + l2 c2 + l3 c23
            return np.array([0.0, -g2, -g3])
        if self.variant == "printed-signs":  # the printed M's own convention: U = Σ m g (l2 s2 + l3 s23)
            c2, c23 = np.cos(q2), np.cos(q2 + q3)
            return np.array([0.0, (m2 + m3) * g * l2 * c2 + m3 * g * l3 * c23, m3 * g * l3 * c23])
        return np.array([0.0, g2, g3])

    # Appendix B ---------------------------------------------------------------------------
    def ee_position(self, q) -> np.ndarray:
        """End-effector position [m], Appendix B (printed: from the shoulder; corrected: base)."""
        l2, l3 = self.l2, self.l3
        q1, q2, q3 = np.asarray(q, float)
        r = l2 * np.sin(q2) + l3 * np.sin(q2 + q3)
        z = l2 * np.cos(q2) + l3 * np.cos(q2 + q3)
        if self.variant == "corrected":
            z = z + self.l1
        return np.array([r * np.cos(q1), r * np.sin(q1), z])

    def ee_jacobian(self, q) -> np.ndarray:
        """J0 = ∂p/∂q [m/rad], Appendix B."""
        l2, l3 = self.l2, self.l3
        q1, q2, q3 = np.asarray(q, float)
        s1, c1 = np.sin(q1), np.cos(q1)
        s2, c2, s23, c23 = np.sin(q2), np.cos(q2), np.sin(q2 + q3), np.cos(q2 + q3)
        r = l2 * s2 + l3 * s23
        rz = l2 * c2 + l3 * c23
        if self.variant == "printed":  # three minus signs lost: J11, J32, J33
            return np.array([
                [s1 * r, c1 * rz, l3 * c1 * c23],
                [c1 * r, s1 * rz, l3 * s1 * c23],
                [0.0, l2 * s2 + l3 * s23, l3 * s23],
            ])
        return np.array([
            [-s1 * r, c1 * rz, l3 * c1 * c23],
            [c1 * r, s1 * rz, l3 * s1 * c23],
            [0.0, -l2 * s2 - l3 * s23, -l3 * s23],
        ])
