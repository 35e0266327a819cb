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

Each law is written once, as a compiled scalar function: the metering edge each branch opens
(:func:`drop_1`, :func:`drop_2`), the flows (:func:`flow_1`, Eq. 11; :func:`flow_2`, Eq. 12),
the ξ factors (:func:`xi_1`, :func:`xi_2`), :func:`saturate` and the spool (:func:`spool_acceleration`,
Eq. 13). The actuator kernel and the controllers' kernels call them; :class:`ServoValve`'s
methods are their numpy ufuncs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from hydroarm.actuators import _validate as v
from hydroarm.actuators._ufunc import ufunc
from hydroarm.actuators.orifice import Orifice, orifice_root
from hydroarm.actuators.supply import Supply
from numba import njit


@njit(cache=True, inline="always")
def saturate(u, umax):
    """u clipped to ±umax [V]."""
    if u > umax:
        return umax
    if u < -umax:
        return -umax
    return u


@njit(cache=True, inline="always")
def drop_1(positive, p1, ps, pr):
    """Pressure drop [Pa] across chamber 1's open metering edge (Eq. 11): Ps − P1 when the
    opening is ≥ 0 (supply → chamber 1), P1 − Pr otherwise (chamber 1 → return)."""
    return ps - p1 if positive else p1 - pr


@njit(cache=True, inline="always")
def drop_2(positive, p2, ps, pr):
    """Pressure drop [Pa] across chamber 2's open metering edge (Eq. 12): P2 − Pr when the
    opening is ≥ 0 (chamber 2 → return), Ps − P2 otherwise (supply → chamber 2)."""
    return p2 - pr if positive else ps - p2


@njit(cache=True, inline="always")
def flow_1(x, p1, ps, pr, kq, pt):
    """Q1 into chamber 1 [m³/s] at the (saturated) opening x [V] (Eq. 11, regularised root)."""
    return kq * x * orifice_root(drop_1(x >= 0.0, p1, ps, pr), pt)


@njit(cache=True, inline="always")
def flow_2(x, p2, ps, pr, kq, pt):
    """Q2 out of chamber 2 [m³/s] at the (saturated) opening x [V] (Eq. 12, regularised root)."""
    return kq * x * orifice_root(drop_2(x >= 0.0, p2, ps, pr), pt)


@njit(cache=True, inline="always")
def xi_1(positive, p1, ps, pr, kq, floor):
    """ξ1 [m³/(s·V)] of Eq. 15–16 (ξ1 U = Q1, printed sqrt) with Remark 2's floor [Pa]."""
    return kq * math.sqrt(max(drop_1(positive, p1, ps, pr), floor))


@njit(cache=True, inline="always")
def xi_2(positive, p2, ps, pr, kq, floor):
    """ξ2 [m³/(s·V)] of Eq. 15–16 (ξ2 U = Q2, printed sqrt) with Remark 2's floor [Pa]."""
    return kq * math.sqrt(max(drop_2(positive, p2, ps, pr), floor))


@njit(cache=True, inline="always")
def spool_acceleration(x, v, u, w, zeta):
    """ẍ_v [V/s²] of the normalised spool at opening x [V], rate v [V/s], saturated command u
    [V], natural frequency w [rad/s] and damping zeta (Eq. 13)."""
    return w * w * (u - x) - 2.0 * zeta * w * v


@ufunc
def _saturate_ufunc(u, umax):
    return saturate(u, umax)


@ufunc
def _flow_1_ufunc(x, p1, ps, pr, kq, pt):
    return flow_1(x, p1, ps, pr, kq, pt)


@ufunc
def _flow_2_ufunc(x, p2, ps, pr, kq, pt):
    return flow_2(x, p2, ps, pr, kq, pt)


@ufunc
def _xi_1_ufunc(u_sign, p1, ps, pr, kq, floor):
    return xi_1(u_sign >= 0.0, p1, ps, pr, kq, floor)


@ufunc
def _xi_2_ufunc(u_sign, p2, ps, pr, kq, floor):
    return xi_2(u_sign >= 0.0, p2, ps, pr, kq, floor)


@ufunc
def _drop_1_ufunc(x, p1, ps, pr):
    return drop_1(x >= 0.0, p1, ps, pr)


@ufunc
def _drop_2_ufunc(x, p2, ps, pr):
    return drop_2(x >= 0.0, p2, ps, pr)


@ufunc
def _spool_acceleration_ufunc(x, v, u, w, zeta):
    return spool_acceleration(x, v, u, w, zeta)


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
        return _ret(_saturate_ufunc(np.asarray(u, dtype=float), self.max_command))

    def flows(self, x_v, p1, p2, supply: Supply):
        """(Q1 into chamber 1, Q2 out of chamber 2) [m³/s], Eq. 11–12 with the regularised root."""
        x = _saturate_ufunc(np.asarray(x_v, dtype=float), self.max_command)
        ps, pr = supply.supply_pressure, supply.return_pressure
        kq, pt = self.flow_gain, self.transition_pressure
        q1 = _flow_1_ufunc(x, np.asarray(p1, dtype=float), ps, pr, kq, pt)  # Eq. 11
        q2 = _flow_2_ufunc(x, np.asarray(p2, dtype=float), ps, pr, kq, pt)  # Eq. 12
        return _ret(q1), _ret(q2)

    def flows_printed(self, x_v, p1, p2, supply: Supply):
        """Eq. 11–12 exactly as printed (plain sqrt; NaN where its argument is negative)."""
        x = _saturate_ufunc(np.asarray(x_v, dtype=float), self.max_command)
        ps, pr = supply.supply_pressure, supply.return_pressure
        with np.errstate(invalid="ignore"):
            q1 = self.flow_gain * x * np.sqrt(_drop_1_ufunc(x, np.asarray(p1, float), ps, pr))
            q2 = self.flow_gain * x * np.sqrt(_drop_2_ufunc(x, np.asarray(p2, float), ps, pr))
        return _ret(q1), _ret(q2)

    def xi(self, p1, p2, u_sign, supply: Supply, floor_pressure: float):
        """(ξ1, ξ2) [m³/(s·V)] of Eq. 15–16: ξ1 U = Q1, ξ2 U = Q2, with Remark 2's floor.

        ``u_sign`` ≥ 0 selects the supply → chamber 1 branch. ξ_i ≥ k_q sqrt(floor_pressure).
        """
        sign = np.asarray(u_sign, dtype=float)
        ps, pr = supply.supply_pressure, supply.return_pressure
        floor = float(floor_pressure)
        xi1 = _xi_1_ufunc(sign, np.asarray(p1, dtype=float), ps, pr, self.flow_gain, floor)  # Remark 2
        xi2 = _xi_2_ufunc(sign, np.asarray(p2, dtype=float), ps, pr, self.flow_gain, floor)
        return _ret(xi1), _ret(xi2)

    def spool_rates(self, x_v, v_v, u):
        """(dx_v/dt, dv_v/dt) of the normalised second-order spool (Eq. 13) [V/s, V/s²]."""
        vv = np.asarray(v_v, dtype=float)
        acc = _spool_acceleration_ufunc(np.asarray(x_v, dtype=float), vv, np.asarray(self.saturate(u)),
                                        self.spool_natural_frequency, self.spool_damping)
        return _ret(np.array(vv, dtype=float)), _ret(acc)
