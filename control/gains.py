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

Overrides: ``Gains.preset("paper-sim", {"lambda": [60, 60, 50], "K2": 400})`` — a scalar is
broadcast to the three joints; unknown keys raise :class:`~hydroarm.errors.ParameterError`
listing the valid ones; every value is validated and a bad one is named with its value.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hydroarm.errors import ParameterError

__all__ = ["CROSS_TERMS", "GAIN_KEYS", "GAIN_PRESETS", "Gains", "inner_loop_spectral_radius"]

Vec3 = tuple[float, float, float]

#: Choices of the cross term of Eq. 29 (see :mod:`hydroarm.control.bsmc`).
CROSS_TERMS = ("corrected", "printed")

# field name -> (dict key, unit, lower bound, lower bound inclusive?, is a per-joint vector)
_SPEC: dict[str, tuple[str, str, float, bool, bool]] = {
    "lambda_": ("lambda", "1/s", 0.0, False, True),
    "K1": ("K1", "N·m·s/rad", 0.0, False, True),
    "eta": ("eta", "N·m", 0.0, True, True),
    "eta_ratio": ("eta_ratio", "s/rad", 0.0, True, False),
    "phi1": ("phi1", "rad/s", 0.0, True, True),
    "K2": ("K2", "1/s", 0.0, False, True),
    "Gamma": ("Gamma", "1/s²", 0.0, True, True),
    "eta2": ("eta2", "N·m/s, N·m/s, N/s", 0.0, True, True),
    "phi2": ("phi2", "N·m, N·m, N", 0.0, True, True),
    "xd_cutoff_hz": ("xd_cutoff_hz", "Hz", 0.0, False, False),
    "alpha": ("alpha", "kg·m²/s", 0.0, False, False),
    "d_hat_feedforward": ("d_hat_feedforward", "-", 0.0, True, False),
    "kp": ("kp", "V/rad", 0.0, True, True),
    "ki": ("ki", "V/(rad·s)", 0.0, True, True),
    "kd": ("kd", "V·s/rad", 0.0, True, True),
}
_KEY_TO_FIELD = {spec[0]: name for name, spec in _SPEC.items()}
_KEY_TO_FIELD["cross_term"] = "cross_term"

#: The keys accepted by :meth:`Gains.preset` / :meth:`Gains.override` (and scenario files).
GAIN_KEYS: tuple[str, ...] = tuple(sorted(_KEY_TO_FIELD))


@dataclass(frozen=True)
class Gains:
    """All controller gains, SI units, validated on construction.

    The dict key of each field is its name, except ``lambda_`` whose key is ``"lambda"``.
    """

    # --- outer loop, Eq. 17–21 (BSMC / FBSMC / AFBSMC)
    lambda_: Vec3  # [1/s] sliding surface s1 = ė + λ e (Eq. 17), > 0
    K1: Vec3  # [N·m·s/rad] fixed outer gain of the plain BSMC (FBSMC/AFBSMC take K1 from FLS 1), > 0
    eta: Vec3  # [N·m] fixed robust gain η of the plain BSMC (FBSMC/AFBSMC: eta_ratio·K1), >= 0
    eta_ratio: float  # [s/rad] η = eta_ratio·K1 for FBSMC/AFBSMC (paper: 1/1000), >= 0
    phi1: Vec3  # [rad/s] boundary layer of sign(s1): sat(s1/φ1); 0 = sign() as printed, >= 0
    # --- inner loop, Eq. 24–29
    K2: Vec3  # [1/s] proportional gain on s2 = x3 − x3d, > 0
    Gamma: Vec3  # [1/s²] gain of the integral υ2 = ∫ s2 dt, >= 0
    eta2: Vec3  # [N·m/s, N·m/s, N/s] robust gain η2 on sign(s2), >= 0
    phi2: Vec3  # [N·m, N·m, N] boundary layer of sign(s2): sat(s2/φ2); 0 = sign(), >= 0
    xd_cutoff_hz: float  # [Hz] low-pass cutoff of the ẋ3d backward difference; inf = raw difference
    cross_term: str = "corrected"  # Eq. 29 coupling: "corrected" (−J_a s1) or "printed" (−s1)
    # --- AFBSMC: disturbance observer (Sec. 3.3) and d̂ feed-forward
    alpha: float = 30.0  # [kg·m²/s] observer gain α (error rates: eigenvalues of α X M⁻¹), > 0
    d_hat_feedforward: float = 0.0  # [-] fraction of d̂ subtracted from τ_d, in [0, 1]
    # --- joint PID baseline (valve voltage from the joint error)
    kp: Vec3 = (30.0, 30.0, 20.0)  # [V/rad], >= 0
    ki: Vec3 = (10.0, 10.0, 5.0)  # [V/(rad·s)], >= 0
    kd: Vec3 = (0.0, 0.0, 0.0)  # [V·s/rad], >= 0

    def __post_init__(self) -> None:
        for name, (key, unit, lo, inclusive, vector) in _SPEC.items():
            value = getattr(self, name)
            clean = _vector(key, value) if vector else _scalar(key, value)
            for i, x in enumerate(clean if vector else (clean,)):
                where = f"gains.{key}" + (f"[{i}] (joint {i + 1})" if vector else "")
                ok = x >= lo if inclusive else x > lo
                if not ok or (not math.isfinite(x) and not (name == "xd_cutoff_hz" and x == math.inf)):
                    bound = f">= {lo:g}" if inclusive else f"> {lo:g}"
                    extra = "" if name != "xd_cutoff_hz" else " (inf for the raw difference)"
                    raise ParameterError(f"{where} must be finite and {bound} [{unit}]{extra}, got {x!r}")
            object.__setattr__(self, name, clean)
        if not self.d_hat_feedforward <= 1.0:
            raise ParameterError(f"gains.d_hat_feedforward must be in [0, 1], got {self.d_hat_feedforward!r}")
        if self.cross_term not in CROSS_TERMS:
            raise ParameterError(f"gains.cross_term must be one of {CROSS_TERMS}, got {self.cross_term!r}")

    # ---- construction -------------------------------------------------------------------------
    @classmethod
    def preset(cls, name: str = "paper-sim", overrides: Mapping[str, Any] | None = None) -> Gains:
        """The named preset (:data:`GAIN_PRESETS`) with ``overrides`` (dict keys :data:`GAIN_KEYS`)."""
        try:
            base = GAIN_PRESETS[name]
        except (KeyError, TypeError):
            raise ParameterError(f"unknown gain preset {name!r}; presets: {', '.join(GAIN_PRESETS)}") from None
        return base.override(overrides)

    def override(self, overrides: Mapping[str, Any] | None) -> Gains:
        """A validated copy with the gains named in ``overrides`` replaced."""
        if not overrides:
            return self
        if not isinstance(overrides, Mapping):
            raise ParameterError(f"gains must be a dict of gain name -> value, got {type(overrides).__name__}")
        unknown = sorted(str(k) for k in overrides if k not in _KEY_TO_FIELD)
        if unknown:
            raise ParameterError(f"unknown gain(s) {', '.join(map(repr, unknown))}; valid gains: "
                                 f"{', '.join(GAIN_KEYS)}")
        return dataclasses.replace(self, **{_KEY_TO_FIELD[k]: v for k, v in overrides.items()})

    def to_dict(self) -> dict[str, Any]:
        """The gains by dict key (lists for the per-joint gains), e.g. for a scenario file."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            key = _SPEC[f.name][0] if f.name in _SPEC else f.name
            v = getattr(self, f.name)
            out[key] = list(v) if isinstance(v, tuple) else v
        return out


def _scalar(key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"gains.{key} must be a number, got {value!r}")
    v = float(value)
    if math.isnan(v):
        raise ParameterError(f"gains.{key} must be a number, got {value!r}")
    return v


def _vector(key: str, value) -> Vec3:
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return (_scalar(key, value),) * 3
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError
        items = list(value)
    except TypeError:
        raise ParameterError(f"gains.{key} must be 3 numbers (joints 1, 2, 3) or one number, got {value!r}") from None
    if len(items) != 3:
        raise ParameterError(f"gains.{key} must be 3 numbers (joints 1, 2, 3) or one number, got {value!r}")
    out = []
    for i, x in enumerate(items):
        if isinstance(x, bool) or not isinstance(x, numbers.Real) or math.isnan(float(x)):
            raise ParameterError(f"gains.{key}[{i}] (joint {i + 1}) must be a number, got {x!r}")
        out.append(float(x))
    return tuple(out)  # type: ignore[return-value]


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
