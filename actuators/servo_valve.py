"""Critically-centred 4-way servo valve: flow law, saturation and spool dynamics (Eq. 11–14).

Flow law (Eq. 11–12), s(x) = 1 if x ≥ 0 else 0, x_v the spool opening in volts:

    Q1 = k_q x_v [ s(x_v) root(Ps − P1) + s(−x_v) root(P1 − Pr) ]       (Eq. 11, into chamber 1)
    Q2 = k_q x_v [ s(x_v) root(P2 − Pr) + s(−x_v) root(Ps − P2) ]       (Eq. 12, out of chamber 2)

``root`` is the orifice law of :mod:`hydroarm.actuators.orifice` (the printed sqrt above the
laminar transition). k_q is the paper's lumped flow gain of Sec. 4 in m³/(s·V·√Pa): it already
contains Cd, the area gradient, sqrt(2/ρ) and the valve gain x_v = k_v u of Eq. 14 (see
:func:`flow_gain_as_printed` and docs/paper-notes.md for the reading of Eq. 11 with an extra
sqrt(2/ρ)). The command is saturated to ±``max_command`` (the paper's ±15 V).

Spool (Eq. 13, optional): the paper neglects the spool dynamics and uses x_v = u (Eq. 14). With
``spool_natural_frequency`` ω_v > 0 the opening follows a unit-gain second-order lag,

    ẍ_v + 2 ζ_v ω_v ẋ_v + ω_v² x_v = ω_v² sat(u)                         (Eq. 13, normalised)

and the flow uses sat(x_v) (the spool's travel ends at the same opening the command saturates at).

ξ factors for the controller (Eq. 15–16): ξ1 U = Q1 and ξ2 U = Q2 with the printed sqrt; Remark 2's
floor keeps ξ_i ≥ k_q sqrt(p_floor) > 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hydroarm.actuators import _validate as v
from hydroarm.actuators.orifice import Orifice
from hydroarm.actuators.supply import Supply


def flow_gain_as_printed(flow_gain: float, density: float) -> float:
    """The gain Eq. 11 multiplies by if Sec. 4's k_q is read *without* sqrt(2/ρ) inside.

    Eq. 11 is printed as ``Q1 = k_q sqrt(2/ρ) [...]``; read literally with Sec. 4's
    k_q = 2.16e-8, the effective gain is k_q sqrt(2/ρ) ≈ 1.04e-9 m³/(s·V·√Pa), too small for
    the paper's own trajectories (docs/paper-notes.md). hydroarm uses k_q as the lumped gain.
    """
    return float(flow_gain * np.sqrt(2.0 / density))


def _ret(a: np.ndarray):
    return a if a.ndim else float(a)


@dataclass(frozen=True)
class ServoValve(v.Replaceable):
    """Critically-centred servo valve with the paper's lumped flow gain (Sec. 4, Eq. 11–14)."""

    flow_gain: float  # [m³/(s·V·√Pa)] k_q, Sec. 4 (2.16e-8 rotary, 3.5e-8 cylinder)
    max_command: float = 15.0  # [V] command saturation, Sec. 4 (±15 V)
    transition_pressure: float = 5.0e5  # [Pa] p_t of the metering edges' laminar region
    spool_natural_frequency: float = 0.0  # [rad/s] ω_v; 0 = static valve (paper, Eq. 14)
    spool_damping: float = 0.7  # [-] ζ_v of the spool (used when ω_v > 0)

    def __post_init__(self) -> None:
        v.positive(self, "flow_gain", "m³/(s·V·√Pa)")
        v.positive(self, "max_command", "V")
        v.positive(self, "transition_pressure", "Pa")
        v.nonnegative(self, "spool_natural_frequency", "rad/s")
        v.positive(self, "spool_damping", "-")

    @classmethod
    def paper_rotary(cls) -> ServoValve:
        """The valve of joints 1 and 2 (k_q = 2.16e-8, Sec. 4)."""
        return cls(flow_gain=2.16e-8)

    @classmethod
    def paper_cylinder(cls) -> ServoValve:
        """The valve of joint 3 (k_q = 3.5e-8, Sec. 4)."""
        return cls(flow_gain=3.5e-8)

    @property
    def orifice(self) -> Orifice:
        """The metering edges' orifice law."""
        return Orifice(self.transition_pressure)

    @property
    def is_dynamic(self) -> bool:
        """True when the spool has second-order dynamics (Eq. 13), False for Eq. 14."""
        return self.spool_natural_frequency > 0.0

    def saturate(self, u):
        """Clip a command or opening to ±max_command [V]."""
        return _ret(np.clip(np.asarray(u, dtype=float), -self.max_command, self.max_command))

    def flows(self, x_v, p1, p2, supply: Supply):
        """(Q1 into chamber 1, Q2 out of chamber 2) [m³/s], Eq. 11–12 with the regularised root."""
        x = np.clip(np.asarray(x_v, dtype=float), -self.max_command, self.max_command)
        p1 = np.asarray(p1, dtype=float)
        p2 = np.asarray(p2, dtype=float)
        ps, pr = supply.supply_pressure, supply.return_pressure
        root = self.orifice.root
        pos = x >= 0.0
        r1 = np.where(pos, root(ps - p1), root(p1 - pr))  # Eq. 11
        r2 = np.where(pos, root(p2 - pr), root(ps - p2))  # Eq. 12
        return _ret(self.flow_gain * x * r1), _ret(self.flow_gain * x * r2)

    def flows_printed(self, x_v, p1, p2, supply: Supply):
        """Eq. 11–12 exactly as printed (plain sqrt; NaN where its argument is negative)."""
        x = np.clip(np.asarray(x_v, dtype=float), -self.max_command, self.max_command)
        ps, pr = supply.supply_pressure, supply.return_pressure
        pos = x >= 0.0
        with np.errstate(invalid="ignore"):
            a1 = np.where(pos, ps - np.asarray(p1, float), np.asarray(p1, float) - pr)
            a2 = np.where(pos, np.asarray(p2, float) - pr, ps - np.asarray(p2, float))
            q1 = self.flow_gain * x * np.sqrt(a1)
            q2 = self.flow_gain * x * np.sqrt(a2)
        return _ret(q1), _ret(q2)

    def xi(self, p1, p2, u_sign, supply: Supply, floor_pressure: float):
        """(ξ1, ξ2) [m³/(s·V)] of Eq. 15–16: ξ1 U = Q1, ξ2 U = Q2, with Remark 2's floor.

        ``u_sign`` ≥ 0 selects the supply → chamber 1 branch. ξ_i ≥ k_q sqrt(floor_pressure).
        """
        pos = np.asarray(u_sign, dtype=float) >= 0.0
        p1 = np.asarray(p1, dtype=float)
        p2 = np.asarray(p2, dtype=float)
        ps, pr = supply.supply_pressure, supply.return_pressure
        a1 = np.where(pos, ps - p1, p1 - pr)
        a2 = np.where(pos, p2 - pr, ps - p2)
        xi1 = self.flow_gain * np.sqrt(np.maximum(a1, floor_pressure))  # Remark 2
        xi2 = self.flow_gain * np.sqrt(np.maximum(a2, floor_pressure))
        return _ret(xi1), _ret(xi2)

    def spool_rates(self, x_v, v_v, u):
        """(dx_v/dt, dv_v/dt) of the normalised second-order spool (Eq. 13) [V/s, V/s²]."""
        w = self.spool_natural_frequency
        x = np.asarray(x_v, dtype=float)
        vv = np.asarray(v_v, dtype=float)
        acc = w * w * (np.asarray(self.saturate(u)) - x) - 2.0 * self.spool_damping * w * vv
        return _ret(np.array(vv, dtype=float)), _ret(acc)
