"""The arm's three electro-hydraulic actuators together, and the controller's terms (Eq. 3–16).

:class:`ArmActuators` holds the supply, the fluid, the relief valves, two rotary actuators
(joints 1, 2; y = q, J_a = 1), the cylinder of joint 3 with its hinge (y = L(q3) − d0,
J_a3 = dy/dq3 < 0) and the three servo valves. It gives

* the plant: :meth:`~ArmActuators.pressure_derivatives` (the compiled kernel, Eq. 9–12),
  :meth:`~ArmActuators.derivatives` (with the spool states, Eq. 13), and
  :meth:`~ArmActuators.joint_torques` (Eq. 5, 8 with friction);
* the controller's terms (Eq. 15–16) for these nominal parameters:
  x3 = A1 P1 − A2 P2, κ_i = β A_i / V_i, F1 = −(κ1 A1 + κ2 A2) J_a,
  F2 = κ1 ξ1(P1, U) + κ2 ξ2(P2, U) with Remark 2's floor, so that
  ẋ3 = F1 q̇ + F2 U + Δ_leak with Δ_leak = −(κ1 + κ2) C_in (P1 − P2) − κ1 C_ex1 (P1 − Pr)
  + κ2 C_ex2 (P2 − Pr) (:meth:`~ArmActuators.force_rate_leakage`), wherever the orifice is
  outside its laminar region and the chambers are away from the cavitation floor and the relief;
* an equilibrium initial state (:meth:`~ArmActuators.initial_pressures`), the stroke and joint
  limits, and the hydraulic natural frequencies.

Sign conventions: a positive valve command sends supply flow into chamber 1 and pushes
y positive. For joints 1–2 that turns q positive; for joint 3 it extends the cylinder, which
**closes** the elbow (J_a3 < 0): τ3 = J_a3 F3 and F1 of joint 3 is positive.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from hydroarm.actuators import _validate as v
from hydroarm.actuators import kernel
from hydroarm.actuators.cylinder import Cylinder
from hydroarm.actuators.fluid import Fluid
from hydroarm.actuators.linkage import HingeLinkage
from hydroarm.actuators.relief_valve import ReliefValve
from hydroarm.actuators.rotary import RotaryActuator
from hydroarm.actuators.servo_valve import ServoValve
from hydroarm.actuators.supply import Supply

from hydroarm.errors import ParameterError


class ControlTerms(NamedTuple):
    """Eq. 15–16 terms per joint, each shape (3,)."""

    x3: np.ndarray  # [N·m, N·m, N] actuator torque/force A1 P1 − A2 P2
    F1: np.ndarray  # [N·m/rad, N·m/rad, N/rad] coefficient of q̇ in ẋ3
    F2: np.ndarray  # [N·m/(s·V), N·m/(s·V), N/(s·V)] coefficient of U in ẋ3
    Ja: np.ndarray  # [1, 1, m/rad] dy/dq


def _vec(name: str, a, n: int = 3) -> np.ndarray:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.shape != (n,):
        raise ParameterError(f"{name} must have shape ({n},), got {arr.shape}")
    return arr


@dataclass(frozen=True)
class ArmActuators(v.Replaceable):
    """Supply, fluid, relief, the three actuators, the hinge and the three servo valves."""

    supply: Supply
    fluid: Fluid
    relief: ReliefValve
    joint_1: RotaryActuator
    joint_2: RotaryActuator
    joint_3: Cylinder
    linkage: HingeLinkage
    valve_1: ServoValve
    valve_2: ServoValve
    valve_3: ServoValve
    xi_floor_pressure: float = 1.0e4  # [Pa] Remark 2: ξ_i >= k_q sqrt(xi_floor_pressure)

    def __post_init__(self) -> None:
        expected = {
            "supply": Supply,
            "fluid": Fluid,
            "relief": ReliefValve,
            "joint_1": RotaryActuator,
            "joint_2": RotaryActuator,
            "joint_3": Cylinder,
            "linkage": HingeLinkage,
            "valve_1": ServoValve,
            "valve_2": ServoValve,
            "valve_3": ServoValve,
        }
        for name, cls in expected.items():
            value = getattr(self, name)
            if not isinstance(value, cls):
                v.fail(self, f"{name} must be a {cls.__name__}, got {value!r}")
        v.positive(self, "xi_floor_pressure", "Pa")
        dyn = [val.is_dynamic for val in self.valves]
        if any(dyn) and not all(dyn):
            v.fail(self, f"valves must all be static or all dynamic, got is_dynamic={dyn}")
        lk, cyl = self.linkage, self.joint_3
        if cyl.stroke + lk.d0 > lk.d1 + lk.d2:
            v.fail(
                self,
                f"cylinder stroke {cyl.stroke!r} [m] + d0 {lk.d0!r} [m] exceeds the hinge's "
                f"longest pin distance d1 + d2 = {lk.d1 + lk.d2!r} [m]",
            )
        if self.supply.supply_pressure >= self.relief.cracking_pressure:
            v.fail(
                self,
                f"relief cracking_pressure {self.relief.cracking_pressure!r} [Pa] must exceed "
                f"supply_pressure {self.supply.supply_pressure!r} [Pa]",
            )
        prm = kernel.pack(self.supply, self.fluid, self.relief, self.actuators, self.valves, lk)
        prm.flags.writeable = False
        object.__setattr__(self, "_packed", prm)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_file(cls, path, overrides: dict | None = None, where: str | None = None) -> ArmActuators:
        """The actuators of a hydraulics file (:mod:`hydroarm.actuators.hydraulics`), with
        overrides given as the file's tables (``{"joint3": {"flow_gain_scale": 1.3}}``)."""
        from hydroarm.actuators.hydraulics import load_hydraulics, to_actuators

        return to_actuators(load_hydraulics(path, overrides, where), str(path))

    @classmethod
    def paper(cls, spool_dynamics: bool = False) -> ArmActuators:
        """The paper's actuators (Table 4, Sec. 4): the shipped ``urdf/hydroarm.hydraulics.toml``.

        ``spool_dynamics=True`` gives every valve the file's second-order spool (Eq. 13, 80 Hz,
        ζ = 0.7) instead of the paper's static x_v = u (Eq. 14).
        """
        from hydroarm import urdf

        return cls.from_file(urdf.hydraulics_path(urdf.PAPER_HYDRAULICS),
                             {"valve_dynamics": True} if spool_dynamics else None)

    def replace(self, **changes: object) -> ArmActuators:
        """A modified plant. Keys are this class's fields (``fluid=Fluid(...)``), a component
        field as ``component__field`` (``valve_3__flow_gain=4e-8``), or a bare field name that
        exists in exactly one component (``bulk_modulus=0.875e9``, ``supply_pressure=...``)."""
        own = {f.name for f in dataclasses.fields(self)}
        top: dict[str, object] = {}
        sub: dict[str, dict[str, object]] = {}
        for key, value in changes.items():
            if key in own:
                top[key] = value
                continue
            if "__" in key:
                comp, field = key.split("__", 1)
                if comp not in own or comp == "xi_floor_pressure":
                    raise ParameterError(
                        f"ArmActuators has no component {comp!r}; components: "
                        f"{sorted(own - {'xi_floor_pressure'})}"
                    )
            else:
                owners = [
                    c
                    for c in sorted(own - {"xi_floor_pressure"})
                    if key in {f.name for f in dataclasses.fields(getattr(self, c))}
                ]
                if len(owners) != 1:
                    where = (
                        f"it is a field of {owners}; write e.g. {owners[0]}__{key}=..."
                        if owners
                        else "no component has it"
                    )
                    raise ParameterError(f"ArmActuators.replace: ambiguous or unknown {key!r}: {where}")
                comp, field = owners[0], key
            sub.setdefault(comp, {})[field] = value
        for comp, fields in sub.items():
            base = top.get(comp, getattr(self, comp))
            top[comp] = base.replace(**fields)
        return dataclasses.replace(self, **top)

    # ------------------------------------------------------------------ structure
    @property
    def actuators(self) -> tuple[RotaryActuator, RotaryActuator, Cylinder]:
        """(joint_1, joint_2, joint_3)."""
        return (self.joint_1, self.joint_2, self.joint_3)

    @property
    def valves(self) -> tuple[ServoValve, ServoValve, ServoValve]:
        """(valve_1, valve_2, valve_3)."""
        return (self.valve_1, self.valve_2, self.valve_3)

    @property
    def packed_params(self) -> np.ndarray:
        """Read-only flat parameter array of :mod:`hydroarm.actuators.kernel` (its layout)."""
        return self._packed  # type: ignore[attr-defined]

    @property
    def n_spool_states(self) -> int:
        """6 with spool dynamics ([x_v1..3, ẋ_v1..3] [V, V/s]), 0 for static valves."""
        return 6 if self.valve_1.is_dynamic else 0

    @property
    def max_commands(self) -> np.ndarray:
        """Valve command saturation per joint [V], shape (3,)."""
        return np.array([val.max_command for val in self.valves])

    @property
    def stroke_limits(self) -> np.ndarray:
        """(3, 2) actuator position limits [[rad], [rad], [m]]: [y_min, y_max] per actuator."""
        return np.array([[a.position_min, a.position_max] for a in self.actuators])

    @property
    def joint_limits(self) -> np.ndarray:
        """(3, 2) joint limits [rad] implied by the stops; joint 3 via the hinge (y = stroke
        is the lower limit q3_min, y = 0 the upper limit q3_max)."""
        lk = self.linkage
        return np.array(
            [
                [self.joint_1.lower_limit, self.joint_1.upper_limit],
                [self.joint_2.lower_limit, self.joint_2.upper_limit],
                [lk.joint_angle(self.joint_3.stroke), lk.joint_angle(0.0)],
            ]
        )

    def actuator_positions(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(y, Ja) each (3,): actuator positions [rad, rad, m] and J_a = dy/dq (Eq. 3–4, 6)."""
        q = _vec("q", q)
        y = np.empty(3)
        ja = np.empty(3)
        kernel.actuator_positions(q, self.packed_params, y, ja)
        return y, ja

    # ------------------------------------------------------------------ plant
    def pressure_derivatives(self, q, qd, p, u) -> np.ndarray:
        """dP/dt (6,) [Pa/s] for valve openings u (3,) [V] (compiled kernel, Eq. 9–12).

        For static valves u is the command; with spool dynamics pass the spool position
        (or use :meth:`derivatives`).
        """
        out = np.empty(6)
        kernel.pressure_rates(
            _vec("q", q), _vec("qd", qd), _vec("p", p, 6), _vec("u", u), self.packed_params, out
        )
        return out

    def derivatives(self, q, qd, p, xv, u) -> tuple[np.ndarray, np.ndarray]:
        """(dp (6,), dxv (n_spool_states,)) for command u (3,) [V] and spool state xv.

        Static valves: xv has shape (0,) and the opening is u. Spool dynamics: xv (6,) =
        [x_v1, x_v2, x_v3, ẋ_v1, ẋ_v2, ẋ_v3] [V, V/s], the opening is x_v (Eq. 13).
        """
        n = self.n_spool_states
        xv = _vec("xv", xv, n)
        u = _vec("u", u)
        dp = np.empty(6)
        dxv = np.empty(n)
        prm = self.packed_params
        if n:
            kernel.pressure_rates(_vec("q", q), _vec("qd", qd), _vec("p", p, 6), xv[:3], prm, dp)
            kernel.spool_rates(xv, u, prm, dxv)
        else:
            kernel.pressure_rates(_vec("q", q), _vec("qd", qd), _vec("p", p, 6), u, prm, dp)
        return dp, dxv

    def spool_derivatives(self, xv, u) -> np.ndarray:
        """dxv (6,) [V/s, V/s²] of the spool states (Eq. 13); needs spool dynamics."""
        if not self.n_spool_states:
            raise ParameterError("spool_derivatives: these valves are static (n_spool_states=0)")
        out = np.empty(6)
        kernel.spool_rates(_vec("xv", xv, 6), _vec("u", u), self.packed_params, out)
        return out

    def joint_torques(self, q, qd, p) -> np.ndarray:
        """Joint torques (3,) [N·m]: D (P1 − P2) − F_f(q̇) for joints 1–2,
        J_a3 (A1 P1 − A2 P2 − F_f(J_a3 q̇3)) for joint 3 (Eq. 5, 8)."""
        out = np.empty(3)
        kernel.actuator_torques(_vec("q", q), _vec("qd", qd), _vec("p", p, 6), self.packed_params, out)
        return out

    # ------------------------------------------------------------------ controller terms
    def actuator_forces(self, p) -> np.ndarray:
        """x3 (3,): A1 P1 − A2 P2 per actuator [N·m, N·m, N] (Eq. 8, 15)."""
        p = _vec("p", p, 6)
        return np.array(
            [act.force(p[2 * i], p[2 * i + 1]) for i, act in enumerate(self.actuators)]
        )

    def _kappas(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(κ1, κ2, J_a), each (3,), at q: κ_i = β A_i / V_i (Eq. 15, the compiled kernel)."""
        out = np.empty((3, 3))
        kernel.actuator_stiffnesses(q, self.packed_params, out)
        return out[0], out[1], out[2]

    def control_terms(self, q, qd, p, u_sign) -> ControlTerms:
        """(x3, F1, F2, Ja), each (3,), of Eq. 15–16 for these nominal parameters.

        x3 = A1 P1 − A2 P2; F1 = −(κ1 A1 + κ2 A2) J_a; F2 = κ1 ξ1 + κ2 ξ2 (k_q included,
        ξ_i ≥ k_q sqrt(xi_floor_pressure), Remark 2); Ja = dy/dq. ``u_sign`` (3,) selects the
        square-root branch (≥ 0: supply → chamber 1). ``qd`` is accepted for a uniform
        signature; the terms do not depend on it. Computed by the compiled code the
        controllers run (:func:`hydroarm.actuators.kernel.actuator_terms`).
        """
        q, p, u_sign = _vec("q", q), _vec("p", p, 6), _vec("u_sign", u_sign)
        _vec("qd", qd)
        out = np.empty((4, 3))
        kernel.actuator_terms(q, p, self.packed_params, float(self.xi_floor_pressure), u_sign, out)
        return ControlTerms(out[0], out[1], out[2], out[3])

    def force_rate_leakage(self, q, p) -> np.ndarray:
        """Δ_leak (3,): the modelled leakage's part of ẋ3 [N·m/s, N·m/s, N/s] (see module doc)."""
        q, p = _vec("q", q), _vec("p", p, 6)
        k1, k2, _ = self._kappas(q)
        pr = self.supply.return_pressure
        out = np.empty(3)
        for i, act in enumerate(self.actuators):
            p1, p2 = p[2 * i], p[2 * i + 1]
            out[i] = (
                -(k1[i] + k2[i]) * act.internal_leakage * (p1 - p2)
                - k1[i] * act.external_leakage_1 * (p1 - pr)
                + k2[i] * act.external_leakage_2 * (p2 - pr)
            )
        return out

    # ------------------------------------------------------------------ states and figures
    def initial_pressures(self, q, load_torque=None) -> np.ndarray:
        """Equilibrium chamber pressures (6,) [Pa] that hold ``load_torque`` (3,) [N·m] at q.

        Each actuator's force F = τ / J_a is split with P1 + P2 = Ps + Pr, the pressure pair at
        which a critically-centred valve holding the actuator still (ẏ = 0) feeds the cross-port
        leakage through both metering edges alike (Q1 = Q2 ⇒ Ps − P1 = P2 − Pr):
        P1 = (F + A2 (Ps + Pr)) / (A1 + A2), P2 = Ps + Pr − P1. ``None`` means zero torque.
        Raises ParameterError if a torque needs a pressure outside [Pr, Ps].
        """
        q = _vec("q", q)
        tau = np.zeros(3) if load_torque is None else _vec("load_torque", load_torque)
        _, ja = self.actuator_positions(q)
        ps, pr = self.supply.supply_pressure, self.supply.return_pressure
        out = np.empty(6)
        for i, act in enumerate(self.actuators):
            force = tau[i] / ja[i]
            p1 = (force + act.area_2 * (ps + pr)) / (act.area_1 + act.area_2)
            p2 = ps + pr - p1
            if not (pr <= p1 <= ps and pr <= p2 <= ps):
                raise ParameterError(
                    f"initial_pressures: joint {i + 1} load torque {tau[i]!r} [N·m] needs "
                    f"P1={p1!r}, P2={p2!r} [Pa], outside [Pr, Ps] = [{pr!r}, {ps!r}] [Pa]"
                )
            out[2 * i], out[2 * i + 1] = p1, p2
        return out

    def hydraulic_stiffness(self, q) -> np.ndarray:
        """Joint-space oil-column stiffness (3,) [N·m/rad]: β (A1²/V1 + A2²/V2) J_a²."""
        terms = self.control_terms(q, np.zeros(3), np.zeros(6), np.ones(3))  # F1 depends on q only
        return -terms.F1 * terms.Ja  # (κ1 A1 + κ2 A2) J_a² = −F1 J_a (Eq. 16)

    def hydraulic_natural_frequencies(self, q, inertia_diag) -> np.ndarray:
        """ω_h (3,) [rad/s] = sqrt(β (A1²/V1 + A2²/V2) J_a² / J) for joint inertias J (3,)
        [kg·m²] (for a rotary: sqrt(β D² (1/V1 + 1/V2) / J))."""
        inertia = _vec("inertia_diag", inertia_diag)
        if np.any(inertia <= 0.0):
            raise ParameterError(f"inertia_diag must be > 0 [kg·m²], got {inertia!r}")
        return np.sqrt(self.hydraulic_stiffness(q) / inertia)
