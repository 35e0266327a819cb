"""Controller gains: one frozen, validated record with units, named presets, dict overrides.

:class:`Gains` holds every gain of the controllers in :mod:`hydroarm.control` (BSMC Eq. 17–29,
FBSMC, AFBSMC Eq. 35 and the observer of Sec. 3.3, and the joint PID baseline). Per-joint gains
are tuples of three floats ``(joint 1, joint 2, joint 3)``; the inner-loop gains act on the
actuator coordinate x3, which is a torque [N·m] for the rotary joints 1–2 and a force [N] for
the cylinder of joint 3.

Presets (:data:`GAIN_PRESETS`, details and evidence in docs/parameters.md, ``## Controllers``):

- ``"paper-sim"``: Sec. 4 as printed: λ = diag(60, 60, 50), K2 = diag(1e3, 1e3, 5e4),
  Γ = diag(2e6, 2e6, 2e7), η2 = (1e4, 1e4, 1e5) and sign() (no boundary layer). η21 is not
  printed; 1e4 is chosen because every other inner-loop gain of joint 1 equals joint 2's (both
  are the same rotary actuator). The fixed K1 of the plain BSMC is not printed either: it is set
  to the FLS 1 output at zero error (Table 1, cell Z/Z = "M"), so BSMC and FBSMC agree on the
  sliding surface, and η = K1/1000 as for FBSMC.
- ``"paper-exp"``: Sec. 5: λ = diag(35, 30, 25), K1 = diag(40, 40, 40), η = diag(1.8, 1.8, 1).
  The inner-loop gains of the experiments are not printed: those of ``"hydroarm"``.
- ``"hydroarm"``: the paper's λ, η2 and (FLS-scheduled) K1 with the inner loop retuned for this
  project's model sampled at 1 [kHz]: K2 = 300 [1/s], Γ = 2e4 [1/s²] and boundary layers
  φ1 = 0.05 [rad/s], φ2 = (40, 40, 400) [N·m, N·m, N], ẋ3d low-pass 50 [Hz]. The paper-sim inner
  loop is unstable sampled (joint 3: K2 dt = 50 at 1 [ms], 5 at 0.1 [ms];
  :func:`inner_loop_spectral_radius`); this one has spectral radius 0.962 at 1 [ms].

All presets: α = 30 [kg·m²/s], no d̂ feed-forward, the −J_a s1 cross term, PID kp = (30, 30, 20)
[V/rad], ki = (10, 10, 5) [V/(rad·s)], kd = 0 [V·s/rad].

A preset can also be a TOML file (``Gains.preset("tuned.toml")``, ``controller.preset = "tuned.toml"``
in a scenario, as ``hydroarm tune`` writes them): ``base`` names the preset it starts from and the
table ``[gains]`` overrides any of :data:`GAIN_KEYS` (:func:`load_preset_file`)::

    base = "hydroarm"
    [gains]
    K2 = [420.0, 380.0, 510.0]

Overrides: ``Gains.preset("paper-sim", {"lambda": [60, 60, 50], "K2": 400})`` — a scalar is
broadcast to the three joints; unknown keys raise :class:`~hydroarm.errors.ParameterError`
listing the valid ones; every value is validated and a bad one is named with its value.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from hydroarm.errors import ParameterError, ScenarioError
from hydroarm.schema import build, field, to_dict, validate

__all__ = ["CROSS_TERMS", "GAIN_KEYS", "GAIN_PRESETS", "Gains", "inner_loop_spectral_radius", "is_preset_file",
           "load_preset_file"]

Vec3 = tuple[float, float, float]

#: Choices of the cross term of Eq. 29 (see :mod:`hydroarm.control.bsmc`).
CROSS_TERMS = ("corrected", "printed")

# The inner-loop gains act on x3: a torque for the rotary joints 1–2, a force for the cylinder of joint 3.
_X3_RATE = ("N·m/s", "N·m/s", "N/s")
_X3 = ("N·m", "N·m", "N")


@dataclass(frozen=True)
class Gains:
    """All controller gains, SI units, validated on construction (by :func:`hydroarm.schema.validate`).

    The dict key of each field is its name, except ``lambda_`` whose key is ``"lambda"``. Per-joint
    gains accept one number for the three joints. A bad value raises
    :class:`~hydroarm.errors.ParameterError` naming the gain, the joint, the bound and the unit.
    """

    # --- outer loop, Eq. 17–21 (BSMC / FBSMC / AFBSMC)
    lambda_: Vec3 = field(key="lambda", per_joint=True, gt=0.0, unit="1/s",
                          doc="sliding surface s1 = ė + λ e (Eq. 17)")
    K1: Vec3 = field(per_joint=True, gt=0.0, unit="N·m·s/rad",
                     doc="fixed outer gain of the plain BSMC (FBSMC/AFBSMC take K1 from FLS 1), Eq. 21")
    eta: Vec3 = field(per_joint=True, ge=0.0, unit="N·m",
                      doc="fixed robust gain η of the plain BSMC (FBSMC/AFBSMC: eta_ratio·K1)")
    eta_ratio: float = field(ge=0.0, unit="s/rad", doc="η = eta_ratio·K1 for FBSMC/AFBSMC (paper: 1/1000)")
    phi1: Vec3 = field(per_joint=True, ge=0.0, unit="rad/s",
                       doc="boundary layer of sign(s1): sat(s1/φ1); 0 = sign() as printed")
    # --- inner loop, Eq. 24–29
    K2: Vec3 = field(per_joint=True, gt=0.0, unit="1/s", doc="proportional gain on s2 = x3 − x3d")
    Gamma: Vec3 = field(per_joint=True, ge=0.0, unit="1/s²", doc="gain of the integral υ2 = ∫ s2 dt")
    eta2: Vec3 = field(per_joint=True, ge=0.0, unit=_X3_RATE, doc="robust gain η2 on sign(s2)")
    phi2: Vec3 = field(per_joint=True, ge=0.0, unit=_X3, doc="boundary layer of sign(s2): sat(s2/φ2); 0 = sign()")
    xd_cutoff_hz: float = field(gt=0.0, inf_ok=True, unit="Hz",
                                doc="low-pass cutoff of the ẋ3d backward difference; inf = raw difference")
    cross_term: str = field("corrected", choices=CROSS_TERMS,
                            doc='Eq. 29 coupling: "corrected" (−J_a s1) or "printed" (−s1)')
    # --- AFBSMC: disturbance observer (Sec. 3.3) and d̂ feed-forward
    alpha: float = field(30.0, gt=0.0, unit="kg·m²/s",
                         doc="observer gain α (error rates: eigenvalues of α X M⁻¹)")
    d_hat_feedforward: float = field(0.0, ge=0.0, le=1.0, unit="-", doc="fraction of d̂ subtracted from τ_d")
    # --- joint PID baseline (valve voltage from the joint error)
    kp: Vec3 = field((30.0, 30.0, 20.0), per_joint=True, ge=0.0, unit="V/rad")
    ki: Vec3 = field((10.0, 10.0, 5.0), per_joint=True, ge=0.0, unit="V/(rad·s)")
    kd: Vec3 = field((0.0, 0.0, 0.0), per_joint=True, ge=0.0, unit="V·s/rad")

    def __post_init__(self) -> None:
        try:
            validate(self, "gains")
        except ScenarioError as exc:
            raise ParameterError(str(exc)) from None

    # ---- construction -------------------------------------------------------------------------
    @classmethod
    def preset(cls, name: str = "paper-sim", overrides: Mapping[str, Any] | None = None) -> Gains:
        """The named preset (:data:`GAIN_PRESETS`) or preset file (:func:`load_preset_file`) with
        ``overrides`` (dict keys :data:`GAIN_KEYS`)."""
        if is_preset_file(name):
            return load_preset_file(name).override(overrides)
        try:
            base = GAIN_PRESETS[name]
        except (KeyError, TypeError):
            raise ParameterError(f"unknown gain preset {name!r}; presets: {', '.join(GAIN_PRESETS)} "
                                 "or a preset file (*.toml)") from None
        return base.override(overrides)

    def override(self, overrides: Mapping[str, Any] | None) -> Gains:
        """A validated copy with the gains named in ``overrides`` replaced (unknown keys are an error)."""
        if not overrides:
            return self
        if not isinstance(overrides, Mapping):
            raise ParameterError(f"gains must be a dict of gain name -> value, got {type(overrides).__name__}")
        unknown = sorted(str(k) for k in overrides if k not in GAIN_KEYS)
        if unknown:
            raise ParameterError(f"unknown gain(s) {', '.join(map(repr, unknown))}; "
                                 f"valid gains: {', '.join(GAIN_KEYS)}")
        try:
            return build(Gains, {**self.to_dict(), **overrides}, "gains")
        except ScenarioError as exc:
            raise ParameterError(str(exc)) from None

    def to_dict(self) -> dict[str, Any]:
        """The gains by dict key (lists for the per-joint gains), e.g. for a scenario file."""
        return to_dict(self)


#: The keys accepted by :meth:`Gains.preset` / :meth:`Gains.override` (and scenario files).
GAIN_KEYS: tuple[str, ...] = tuple(sorted(f.metadata.get("key") or f.name for f in fields(Gains)))


def is_preset_file(name) -> bool:
    """True when a preset name is a file path (it ends with ``.toml``) rather than a named preset."""
    return isinstance(name, (str, os.PathLike)) and str(name).endswith(".toml")


def load_preset_file(path) -> Gains:
    """The gains of a preset file: the named preset ``base`` with the file's ``[gains]`` over it.

    Keys besides ``base`` and ``gains`` (``controller``, ``description``, ``source``...) are notes
    and are ignored. Raises :class:`~hydroarm.errors.ParameterError` naming the file and the bad entry."""
    import tomllib

    p = Path(path).expanduser()
    if not p.is_file():
        raise ParameterError(f"gain preset file {str(path)!r} does not exist")
    try:
        data = tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"gain preset file {str(p)!r}: invalid TOML: {exc}") from None
    base = data.get("base", "hydroarm")
    if base not in GAIN_PRESETS:
        raise ParameterError(f"gain preset file {str(p)!r}: base = {base!r} is not a named preset; "
                             f"presets: {', '.join(GAIN_PRESETS)}")
    gains = data.get("gains", {})
    if not isinstance(gains, Mapping):
        raise ParameterError(f"gain preset file {str(p)!r}: [gains] must be a table of gain = value")
    try:
        return GAIN_PRESETS[base].override(gains)
    except ParameterError as exc:
        raise ParameterError(f"gain preset file {str(p)!r}: {exc}") from None


def inner_loop_spectral_radius(K2: float, Gamma: float, dt: float, eta2: float = 0.0, phi2: float = 0.0) -> float:
    """Spectral radius of one joint's sampled inner loop (> 1: unstable, = 1: marginal).

    With F1 q̇ and ẋ3d cancelled exactly and x3 an integrator of F2 U held over ``dt``, the
    law of :mod:`hydroarm.control.bsmc` (υ2 integrated with the current sample,
    ``υ2_k = υ2_{k−1} + dt s2_k``) gives, with K = K2 + η2/φ2 inside the boundary layer,

        s2_{k+1} = (1 − K dt − Γ dt²) s2_k − Γ dt υ2_{k−1},   υ2_k = υ2_{k−1} + dt s2_k,

    whose characteristic polynomial is z² − (2 − K dt − Γ dt²) z + (1 − K dt). Jury: stable iff
    0 < K dt < 2 and Γ dt² < 4 − 2 K dt. ``phi2 = 0`` (sign) adds no linear gain: the relay then
    chatters with amplitude η2 dt instead.
    """
    K = K2 + (eta2 / phi2 if phi2 > 0.0 else 0.0)
    b = -(2.0 - K * dt - Gamma * dt * dt)
    c = 1.0 - K * dt
    disc = complex(b * b - 4.0 * c)
    r1 = (-b + disc ** 0.5) / 2.0
    r2 = (-b - disc ** 0.5) / 2.0
    return max(abs(r1), abs(r2))


# FLS 1 output at (e, ė) = (0, 0): the centre of set "M" of the shipped control/data/fls1_gain_k1.toml
# (universes [20, 200] for joints 1–2, [5, 50] for joint 3). tests/control/test_gains.py checks it.
_K1_AT_ZERO = (110.0, 110.0, 27.5)

GAIN_PRESETS: dict[str, Gains] = {
    "paper-sim": Gains(
        lambda_=(60.0, 60.0, 50.0),
        K1=_K1_AT_ZERO,
        eta=tuple(k / 1000.0 for k in _K1_AT_ZERO),  # type: ignore[arg-type]
        eta_ratio=1e-3,
        phi1=(0.0, 0.0, 0.0),
        K2=(1e3, 1e3, 5e4),
        Gamma=(2e6, 2e6, 2e7),
        eta2=(1e4, 1e4, 1e5),
        phi2=(0.0, 0.0, 0.0),
        xd_cutoff_hz=math.inf,
    ),
    "paper-exp": Gains(
        lambda_=(35.0, 30.0, 25.0),
        K1=(40.0, 40.0, 40.0),
        eta=(1.8, 1.8, 1.0),
        eta_ratio=1e-3,
        phi1=(0.05, 0.05, 0.05),
        K2=(300.0, 300.0, 300.0),
        Gamma=(2e4, 2e4, 2e4),
        eta2=(1e4, 1e4, 1e5),
        phi2=(40.0, 40.0, 400.0),
        xd_cutoff_hz=50.0,
    ),
    "hydroarm": Gains(
        lambda_=(60.0, 60.0, 50.0),
        K1=_K1_AT_ZERO,
        eta=tuple(k / 1000.0 for k in _K1_AT_ZERO),  # type: ignore[arg-type]
        eta_ratio=1e-3,
        phi1=(0.05, 0.05, 0.05),
        K2=(300.0, 300.0, 300.0),
        Gamma=(2e4, 2e4, 2e4),
        eta2=(1e4, 1e4, 1e5),
        phi2=(40.0, 40.0, 400.0),
        xd_cutoff_hz=50.0,
    ),
}
"""Named gain sets (module docstring; docs/parameters.md ``## Controllers``)."""
