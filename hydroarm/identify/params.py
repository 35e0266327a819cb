"""The parameters ``identify`` can fit: names, nominal values, bounds, and the machine they give.

A parameter is named as in the hydraulics file (:mod:`hydroarm.actuators.hydraulics`):
``joint3.flow_gain``, ``joint1.viscous_friction``, ``joint2.dead_volume_1``, ``fluid.bulk_modulus``,
plus ``payload_kg`` (one payload held over every log, replacing the logs' payload schedule). A
per-joint field without a joint (``flow_gain``) stands for all three joints; ``bulk_modulus`` is
``fluid.bulk_modulus`` and ``payload`` is ``payload_kg``.

The fit works on dimensionless values z = p / p_ref, where p_ref is the nominal value (a
parameter whose nominal is zero, an external leakage or no payload, takes a typical value
instead, :data:`TYPICAL`), so every z starts near 1 and finite-difference steps are alike.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from hydroarm.errors import ScenarioError

__all__ = ["FITTABLE", "ParamSpec", "apply_params", "expand_names", "parse_params"]

#: Per-joint fields of the hydraulics file that can be fitted, with their units (rotary, cylinder).
FITTABLE = {
    "flow_gain": ("m³/(s·V·√Pa)", "m³/(s·V·√Pa)"),
    "leakage": ("m³/(s·Pa)", "m³/(s·Pa)"),
    "external_leakage_1": ("m³/(s·Pa)", "m³/(s·Pa)"),
    "external_leakage_2": ("m³/(s·Pa)", "m³/(s·Pa)"),
    "viscous_friction": ("N·m·s/rad", "N·s/m"),
    "coulomb_friction": ("N·m", "N"),
    "dead_volume_1": ("m³", "m³"),
    "dead_volume_2": ("m³", "m³"),
}
JOINTS = ("joint1", "joint2", "joint3")

#: p_ref of a parameter whose nominal value is 0: an external leakage as large as a typical
#: cross-port leakage, a payload of 1 kg.
TYPICAL = {"external_leakage_1": 1e-13, "external_leakage_2": 1e-13, "payload_kg": 1.0}

#: Default bounds as factors of p_ref: a strictly positive physical value (flow gain, volumes,
#: β) within [p_ref / 10, 10 p_ref]; a value that may vanish (friction, leakage, payload) in
#: [0, 10 p_ref] (payload: [0, 50] kg).
BOUND_FACTOR = 10.0
PAYLOAD_MAX_KG = 50.0


@dataclass(frozen=True)
class ParamSpec:
    """One fitted parameter: its name, unit, nominal value and bounds (physical units)."""

    name: str  # "joint3.flow_gain", "fluid.bulk_modulus", "payload_kg"
    unit: str
    nominal: float
    ref: float  # p = z * ref
    lower: float
    upper: float

    def z_bounds(self) -> tuple[float, float]:
        return self.lower / self.ref, self.upper / self.ref


def _expand(token: str) -> list[str]:
    t = token.strip()
    if t in ("payload", "payload_kg"):
        return ["payload_kg"]
    if t in ("bulk_modulus", "fluid.bulk_modulus"):
        return ["fluid.bulk_modulus"]
    if t in FITTABLE:
        return [f"{j}.{t}" for j in JOINTS]
    section, _, fld = t.partition(".")
    if section in JOINTS and fld in FITTABLE:
        return [t]
    known = ", ".join(list(FITTABLE) + ["bulk_modulus", "payload_kg"])
    raise ScenarioError(f"--params: unknown parameter {t!r}; a parameter is [jointN.]FIELD with FIELD one of "
                        f"{known} (jointN: joint1, joint2, joint3; no joint: all three)")


def expand_names(text: str | list[str]) -> list[str]:
    """Full parameter names of a comma-separated ``--params`` text (groups expanded, no repeats)."""
    tokens = text.split(",") if isinstance(text, str) else list(text)
    names: list[str] = []
    for tok in tokens:
        if tok.strip():
            names += [n for n in _expand(tok) if n not in names]
    return names


def _value(h, name: str) -> float:
    section, _, fld = name.partition(".")
    return float(getattr(getattr(h, section), fld))


def _unit(name: str) -> str:
    if name == "payload_kg":
        return "kg"
    if name == "fluid.bulk_modulus":
        return "Pa"
    section, _, fld = name.partition(".")
    return FITTABLE[fld][1 if section == "joint3" else 0]


def parse_params(text: str | list[str], hydraulics, payload_kg: float, bounds: dict | None = None) -> list[ParamSpec]:
    """The :class:`ParamSpec` list of a ``--params`` text (comma-separated names, see module
    docstring), nominal values from ``hydraulics`` (a :class:`Hydraulics`) and ``payload_kg``.

    ``bounds`` maps a full name to (lower, upper) in physical units, replacing the defaults."""
    names = expand_names(text)
    if not names:
        raise ScenarioError("--params: name at least one parameter, e.g. --params joint3.flow_gain,bulk_modulus")
    specs = []
    bounds = dict(bounds or {})
    for n in names:
        nominal = float(payload_kg) if n == "payload_kg" else _value(hydraulics, n)
        fld = n.partition(".")[2] or n
        ref = abs(nominal) if nominal != 0.0 else TYPICAL.get(fld, 1.0)
        may_vanish = fld in ("leakage", "external_leakage_1", "external_leakage_2", "viscous_friction",
                             "coulomb_friction", "payload_kg")
        lo = 0.0 if may_vanish else ref / BOUND_FACTOR
        hi = PAYLOAD_MAX_KG if n == "payload_kg" else BOUND_FACTOR * ref
        if n in bounds:
            lo, hi = (float(b) for b in bounds.pop(n))
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ScenarioError(f"--bounds {n}: expected LOWER < UPPER, finite, got {lo:g}:{hi:g}")
            if lo < 0.0 or (not may_vanish and lo <= 0.0):
                raise ScenarioError(f"--bounds {n}: the lower bound must be {'>= 0' if may_vanish else '> 0'} "
                                    f"[{_unit(n)}], got {lo:g}")
        if not lo <= nominal <= hi:
            nominal = min(max(nominal, lo), hi)
        specs.append(ParamSpec(n, _unit(n), nominal, ref, lo, hi))
    if bounds:
        raise ScenarioError(f"--bounds names parameters that are not fitted: {', '.join(sorted(bounds))}")
    return specs


def apply_params(hydraulics, specs, values):
    """(Hydraulics with the fitted values, payload [kg] or None) for values in physical units."""
    rep = dataclasses.replace
    changes: dict[str, dict[str, float]] = {}
    payload = None
    for s, v in zip(specs, values, strict=True):
        if s.name == "payload_kg":
            payload = float(v)
            continue
        section, _, fld = s.name.partition(".")
        changes.setdefault(section, {})[fld] = float(v)
    h = hydraulics
    if changes:
        h = rep(h, **{sec: rep(getattr(h, sec), **f) for sec, f in changes.items()})
    return h, payload
