"""Fit a machine's parameters to logs by multiple shooting through the compiled plant.

Each log is cut into short segments of ``segment_s``. A segment starts from the measured state at
its first sample (angles, velocities and chamber pressures, optionally smoothed by a centred
quadratic Savitzky–Golay filter of ``smooth`` samples) and is replayed open loop through
:meth:`hydroarm.sim.plant.Plant.step` with the logged command ``u`` held over each control
period, exactly as the simulator applied it. The residual of a sample is (simulated − measured)
/ scale for each chosen signal (angles, velocities, pressures; the scales make one unit a
typical sensor error, :data:`DEFAULT_SCALES`); a segment is short enough that an open-loop replay
of an integrating hydraulic axis does not drift, so a wrong parameter shows as a consistent
error rather than as a lost trajectory.

:func:`identify` minimises the sum of squares with :func:`scipy.optimize.least_squares` (trust
region reflective, bounds, a finite-difference Jacobian) over z = p / p_ref
(:mod:`hydroarm.identify.params`), in two stages: first on segments five times shorter, one at the
start of each full segment, whose residual is nearly linear in the parameters (a short replay has
no time to turn a wrong value into a different trajectory), then on the full segments from there.
From the nominal machine a single stage on 0.25 s segments could settle in a wrong valley (a 7 kg
payload taken for a stiffer oil, β × 2.3); the short first stage finds the right one, on a fifth
of the samples. At the solution, with J the Jacobian of the scaled residual r
(m samples, n parameters), A = JᵀJ (inverted through J's SVD) and the correlation cov_ij /
√(cov_ii cov_jj) of A⁻¹: the residual of one segment is correlated in time (it all follows from
one noisy start state), the segments are independent of each other, so the interval is the
cluster-robust (sandwich) one, cov = A⁻¹ (Σ_segments J_sᵀ r_s r_sᵀ J_s) A⁻¹ · G/(G − 1), not
the white-noise s² A⁻¹ (which was several times too narrow on noisy logs); the 95 % half-width
of a parameter is 1.96 √cov_ii p_ref. A parameter is reported
poorly identifiable from the log when its relative half-width exceeds ``ci_threshold`` either at
the fit's own residual level or at one scale unit of residual (what the sensors alone would
give: this catches a parameter the log does not excite even when the model fits perfectly), or
when it ends on a bound.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from hydroarm.errors import ScenarioError
from hydroarm.identify.params import ParamSpec, apply_params

__all__ = ["DEFAULT_SCALES", "SIGNALS", "FitResult", "Replay", "SignalErrors", "identify", "prediction_errors",
           "validate"]

#: Signal name -> (state columns, unit, per-joint labels).
SIGNALS = {
    "q": (slice(0, 3), "rad", ("q1", "q2", "q3")),
    "qd": (slice(3, 6), "rad/s", ("qd1", "qd2", "qd3")),
    "p": (slice(6, 12), "Pa", ("P1_1", "P2_1", "P1_2", "P2_2", "P1_3", "P2_3")),
}
#: One residual unit per signal: an encoder count (X4, 5000 pulses/rev: 0.31 mrad) on angles, the
#: default velocity sensor noise on velocities, the default transducer noise on pressures.
DEFAULT_SCALES = {"q": 2 * math.pi / 20000, "qd": 1e-3, "p": 2e4}
#: The velocity unit of a log whose velocity is estimated from the angles (logs.angle_derivative):
#: about the estimate's noise from one encoder count over its window.
ESTIMATED_VELOCITY_SCALE = 1e-2
Z_95 = 1.959963984540054
#: The first stage's segments are this many times shorter than the final ones (module docstring).
WARM_FRACTION = 5.0
WARM_MIN_SAMPLES = 10  # a first stage with shorter segments than this is skipped
WARM_TOL = 1e-3  # relative cost and step tolerance of the first stage


def _smooth(x: np.ndarray, window: int) -> np.ndarray:
    if window <= 2 or len(x) < window:
        return x
    from scipy.signal import savgol_filter

    return savgol_filter(x, window, 2, axis=0, mode="interp")


class Replay:
    """The segments of some logs and their replay through a plant with given parameters.

    ``arm`` is a :class:`hydroarm.arm.Arm` (its payload is set per segment), ``hydraulics`` the
    nominal :class:`~hydroarm.actuators.hydraulics.Hydraulics`, ``specs`` the fitted parameters.
    ``dt_plant`` [s] is the replay's RK4 step (it must divide each log's control period);
    ``spacing_s`` [s] the time between segment starts (default: back to back).
    """

    def __init__(self, logs, arm, hydraulics, specs: list[ParamSpec], signals=("q", "qd", "p"),
                 scales: dict | None = None, segment_s: float = 0.25, dt_plant: float | None = None,
                 smooth: int = 9, joint_friction=(0.0, 0.0, 0.0), spacing_s: float | None = None) -> None:
        if not logs:
            raise ScenarioError("identify: give at least one log")
        unknown = [s for s in signals if s not in SIGNALS]
        if unknown or not signals:
            raise ScenarioError(f"--signals: expected names from {', '.join(SIGNALS)}, got {', '.join(signals)!r}")
        if not segment_s > 0.0:
            raise ScenarioError(f"--segment: must be > 0 [s], got {segment_s:g}")
        self.logs = list(logs)
        self.arm = arm
        self.hydraulics = hydraulics
        self.specs = list(specs)
        self.signals = tuple(signals)
        self.scales = dict(DEFAULT_SCALES, **(scales or {}))
        self.joint_friction = tuple(joint_friction)
        self.cols = np.concatenate([np.arange(12)[SIGNALS[s][0]] for s in self.signals])
        self.weights = []  # per log: 1 / scale of each compared column
        for lg in self.logs:
            sc = dict(self.scales)
            if lg.velocity_source != "sensor" and "qd" not in (scales or {}):
                sc["qd"] = ESTIMATED_VELOCITY_SCALE
            self.weights.append(np.concatenate([np.full(len(np.arange(12)[SIGNALS[s][0]]), 1.0 / sc[s])
                                                for s in self.signals]))
        self.segments = []  # (log index, k0, L)
        self.starts = []  # measured start states (12,)
        self.targets = []  # (L, 12) measured states at k0+1 .. k0+L
        self.substeps = []
        for i, lg in enumerate(self.logs):
            if not lg.pressures_measured:
                raise ScenarioError(f"log {lg.name}: the chamber pressures are constant (no transducers); "
                                    f"identification starts each segment from measured pressures")
            dt = lg.dt_control / 2.0 if dt_plant is None else float(dt_plant)
            ratio = lg.dt_control / dt
            if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
                raise ScenarioError(f"--dt-plant {dt:g} [s] does not divide log {lg.name}'s control period "
                                    f"{lg.dt_control:g} [s]")
            self.substeps.append((dt, int(round(ratio))))
            L = int(round(segment_s / lg.dt_control))
            if L < 2 or L >= len(lg):
                raise ScenarioError(f"--segment {segment_s:g} [s] gives {L} samples per segment; log {lg.name} "
                                    f"has {len(lg)} samples at {lg.dt_control:g} [s]")
            meas = np.hstack([_smooth(lg.q, smooth), _smooth(lg.qd, smooth), _smooth(lg.p, smooth)])
            raw = np.hstack([lg.q, lg.qd, lg.p])
            every = L if spacing_s is None else max(L, int(round(spacing_s / lg.dt_control)))
            for k0 in range(0, len(lg) - L, every):
                self.segments.append((i, k0, L))
                self.starts.append(meas[k0].copy())
                self.targets.append(raw[k0 + 1:k0 + L + 1])
        self.n_residuals = sum(L for _, _, L in self.segments) * len(self.cols)
        self.evaluations = 0
        self.replay_s = 0.0

    # ------------------------------------------------------------------ the model
    def plant_for(self, values):
        """The :class:`~hydroarm.sim.plant.Plant` for parameter values (physical units) and the
        fitted payload (None: the logs' own)."""
        from hydroarm.actuators.hydraulics import to_actuators
        from hydroarm.sim.plant import Plant

        h, payload = apply_params(self.hydraulics, self.specs, values)
        acts = to_actuators(h, "identify")
        return Plant(self.arm, acts, joint_friction=self.joint_friction), payload

    def simulate(self, values) -> list[np.ndarray]:
        """Per segment, the replayed states (L, 12) at samples k0+1 .. k0+L."""
        t0 = time.perf_counter()
        plant, payload = self.plant_for(values)
        out = []
        for (i, k0, L), x0 in zip(self.segments, self.starts, strict=True):
            lg = self.logs[i]
            dt, sub = self.substeps[i]
            x = np.zeros(plant.n)
            x[:12] = x0
            if plant.n > 12:  # spool states: at the previous command, at rest
                x[12:15] = lg.u[max(k0 - 1, 0)]
            kg = lg.payload_kg[k0] if payload is None else payload
            if plant.arm.payload_kg != kg:
                plant.set_payload(kg)
            states = np.empty((L, plant.n))
            u = lg.u[k0:k0 + L]
            step = plant.step
            pay = lg.payload_kg[k0:k0 + L]
            if payload is None and np.ptp(pay) > 0.0:  # a payload change inside the segment
                for j in range(L):
                    if pay[j] != kg:
                        kg = pay[j]
                        plant.set_payload(kg)
                    step(x, u[j], dt, sub)
                    states[j] = x
            else:
                for j in range(L):
                    step(x, u[j], dt, sub)
                    states[j] = x
            states = states[:, :12]
            bad = ~np.isfinite(states).all(axis=1)
            if bad.any():  # NaN propagates: every later sample is lost too
                states[np.argmax(bad):] = np.nan
            out.append(states)
        self.evaluations += 1
        self.replay_s += time.perf_counter() - t0
        return out

    #: Residual [scale units] given to a replayed sample after its segment left the finite states.
    LOST = 1e3

    def residuals(self, values) -> np.ndarray:
        """The scaled residual vector (module docstring) for values in physical units."""
        sims = self.simulate(values)
        parts = []
        for (i, _, _), sim, tgt in zip(self.segments, sims, self.targets, strict=True):
            r = (sim[:, self.cols] - tgt[:, self.cols]) * self.weights[i]
            parts.append(np.where(np.isfinite(r), r, self.LOST).ravel())
        return np.concatenate(parts)

    def signal_errors(self, values) -> SignalErrors:
        """RMS and per-column RMS errors per signal (physical units) of a replay."""
        sims = self.simulate(values)
        out = {}
        for name in self.signals:
            sl = SIGNALS[name][0]
            e = np.concatenate([(s[:, sl] - t[:, sl]) for s, t in zip(sims, self.targets, strict=True)])
            e = np.where(np.isfinite(e), e, np.nan)
            out[name] = np.sqrt(np.nanmean(e * e, axis=0))
        return SignalErrors(out)


@dataclass
class SignalErrors:
    """RMS prediction error per signal: name -> (columns,) in the signal's unit."""

    rms: dict

    def total(self, name: str) -> float:
        v = self.rms[name]
        return float(np.sqrt(np.mean(v * v)))

    def to_dict(self) -> dict:
        return {k: {"unit": SIGNALS[k][1], "rms": self.total(k),
                    "per_column": dict(zip(SIGNALS[k][2], map(float, v), strict=True))} for k, v in self.rms.items()}


@dataclass
class FitResult:
    """Fitted values, their statistics and the fit's bookkeeping (module docstring)."""

    specs: list[ParamSpec]
    values: np.ndarray  # fitted, physical units
    ci95: np.ndarray  # half-widths at the fit's residual level
    ci95_sensor: np.ndarray  # half-widths at one scale unit of residual
    correlation: np.ndarray  # (n, n)
    singular_values: np.ndarray  # of the scaled Jacobian (z units)
    at_bound: np.ndarray  # bool per parameter
    poorly_identifiable: list[str]
    nominal_errors: SignalErrors
    fitted_errors: SignalErrors
    cost: float
    nfev: int
    message: str
    wall_s: float
    residual_sigma: float
    n_residuals: int
    n_segments: int
    hydraulics: object = None  # the fitted Hydraulics (poorly identifiable values left nominal)
    payload_kg: float | None = None
    ci_threshold: float = 0.1
    extra: dict = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.specs]

    def value(self, name: str) -> float:
        return float(self.values[self.names.index(name)])

    def relative_ci(self) -> np.ndarray:
        return np.maximum(self.ci95, self.ci95_sensor) / np.maximum(np.abs(self.values),
                                                                     np.array([s.ref for s in self.specs]) * 1e-3)

    def to_dict(self) -> dict:
        rel = self.relative_ci()
        return {
            "parameters": [
                {"name": s.name, "unit": s.unit, "nominal": s.nominal, "fitted": float(v), "ratio": float(v / s.ref)
                 if s.nominal else None, "ci95": float(c), "ci95_sensor": float(cs), "relative_ci95": float(r),
                 "bounds": [s.lower, s.upper], "at_bound": bool(b),
                 "identifiable": s.name not in self.poorly_identifiable}
                for s, v, c, cs, r, b in zip(self.specs, self.values, self.ci95, self.ci95_sensor, rel, self.at_bound,
                                             strict=True)],
            "correlation": self.correlation.tolist(),
            "singular_values": self.singular_values.tolist(),
            "condition_number": float(self.singular_values[0] / self.singular_values[-1])
            if self.singular_values[-1] > 0 else math.inf,
            "poorly_identifiable": self.poorly_identifiable,
            "errors": {"nominal": self.nominal_errors.to_dict(), "fitted": self.fitted_errors.to_dict()},
            "cost": self.cost, "nfev": self.nfev, "message": self.message, "wall_s": self.wall_s,
            "residual_sigma": self.residual_sigma, "n_residuals": self.n_residuals, "n_segments": self.n_segments,
            "ci_threshold": self.ci_threshold, "payload_kg": self.payload_kg, **self.extra,
        }


def _statistics(J: np.ndarray, r: np.ndarray, refs: np.ndarray, blocks=None):
    """(ci_fit, ci_sensor, correlation, singular values, residual σ) of a least-squares solution.

    ``blocks``: sizes of consecutive residual groups that are correlated inside and independent
    of each other (the segments). Then ci_fit is the cluster-robust (sandwich) interval
    A⁻¹ (Σ_g J_gᵀ r_g r_gᵀ J_g) A⁻¹ · G/(G − 1) with A = JᵀJ; without, the classical s² A⁻¹."""
    m, n = J.shape
    dof = max(m - n, 1)
    s2 = float(r @ r) / dof
    _, S, Vt = np.linalg.svd(J, full_matrices=False)
    tiny = S <= S[0] * 1e-12 if S[0] > 0 else np.ones_like(S, bool)
    inv = np.where(tiny, 0.0, 1.0 / np.where(tiny, 1.0, S) ** 2)
    cov_unit = (Vt.T * inv) @ Vt  # (JᵀJ)⁻¹ on the resolved directions
    # a parameter with a component along a direction J does not resolve has no finite interval
    unresolved = (np.abs(Vt[tiny]) > 1e-9).any(axis=0) if tiny.any() else np.zeros(n, bool)
    if blocks is None:
        cov_fit = s2 * cov_unit
    else:
        edges = np.concatenate([[0], np.cumsum(blocks)])
        g = np.array([J[a:b].T @ r[a:b] for a, b in itertools.pairwise(edges)])  # (G, n) scores
        G = len(g)
        cov_fit = cov_unit @ (g.T @ g) @ cov_unit * (G / max(G - 1, 1))
    var_fit = np.where(unresolved, np.inf, np.diag(cov_fit))
    var_unit = np.where(unresolved, np.inf, np.diag(cov_unit))
    d = np.sqrt(np.diag(cov_unit))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov_unit / np.outer(d, d)
    corr[unresolved, :] = np.nan
    corr[:, unresolved] = np.nan
    corr = np.where(np.isfinite(corr), corr, np.nan)
    np.fill_diagonal(corr, 1.0)
    ci_fit = Z_95 * np.sqrt(var_fit) * refs
    ci_sensor = Z_95 * np.sqrt(var_unit) * refs
    return ci_fit, ci_sensor, corr, S, math.sqrt(s2)


def identify(logs, arm, hydraulics, specs: list[ParamSpec], *, signals=("q", "qd", "p"), scales=None,
             segment_s: float = 0.25, dt_plant: float | None = None, smooth: int = 9, ci_threshold: float = 0.1,
             max_nfev: int | None = None, joint_friction=(0.0, 0.0, 0.0), verbose: int = 0,
             x_scale=1.0, warm_segment_s: float | None = -1.0, keep_poor: bool = False) -> FitResult:
    """Fit ``specs`` to ``logs`` (a list of :class:`~hydroarm.identify.logs.MeasuredLog`) starting
    from ``hydraulics`` (the nominal machine) on ``arm``; see the module docstring.

    ``warm_segment_s``: the length of the first stage's segments (default ``segment_s`` / 5; None:
    one stage). ``fit.hydraulics`` (and ``fit.payload_kg``) hold the fitted values, except that a
    poorly identifiable parameter keeps its nominal value there unless ``keep_poor``; ``fit.values``
    are always the least-squares solution."""
    from scipy.optimize import least_squares

    if warm_segment_s is not None and warm_segment_s < 0.0:
        warm_segment_s = segment_s / WARM_FRACTION
    t0 = time.perf_counter()
    refs = np.array([s.ref for s in specs])
    lo = np.array([s.z_bounds()[0] for s in specs])
    hi = np.array([s.z_bounds()[1] for s in specs])
    z = np.clip(np.array([s.nominal for s in specs]) / refs, lo, hi)
    rp = Replay(logs, arm, hydraulics, specs, signals, scales, segment_s, dt_plant, smooth, joint_friction)
    nominal_errors = rp.signal_errors(z * refs)
    nfev = evaluations = 0
    stage_nfev = []
    replay_s = 0.0
    stages = [segment_s]
    shortest = min(lg.dt_control for lg in logs)
    if warm_segment_s is not None and WARM_MIN_SAMPLES * shortest <= warm_segment_s < segment_s:
        stages.insert(0, warm_segment_s)
    for seg in stages:
        stage = rp if seg == segment_s else Replay(logs, arm, hydraulics, specs, signals, scales, seg, dt_plant,
                                                   smooth, joint_friction, spacing_s=segment_s)
        tol = WARM_TOL if stage is not rp else 1e-6  # the first stage only has to reach the right valley
        sol = least_squares(lambda zz, st=stage: st.residuals(zz * refs), z, bounds=(lo, hi), method="trf",
                            jac="2-point", diff_step=1e-4, x_scale=x_scale, xtol=tol, ftol=tol, gtol=1e-8,
                            max_nfev=max_nfev or 60 * (len(specs) + 1), verbose=verbose)
        z = sol.x
        nfev += int(sol.nfev)
        stage_nfev.append(int(sol.nfev))
        if stage is not rp:
            evaluations += stage.evaluations
            replay_s += stage.replay_s
    values = z * refs
    blocks = [L * len(rp.cols) for _, _, L in rp.segments]
    ci_fit, ci_sensor, corr, S, sigma = _statistics(np.asarray(sol.jac), sol.fun, refs, blocks)
    span = hi - lo
    at_bound = (sol.x - lo <= 1e-6 * span) | (hi - sol.x <= 1e-6 * span)
    fitted_errors = rp.signal_errors(values)
    h, payload = apply_params(hydraulics, specs, values)
    res = FitResult(list(specs), values, ci_fit, ci_sensor, corr, S, at_bound, [], nominal_errors, fitted_errors,
                    float(sol.cost), nfev, str(sol.message), time.perf_counter() - t0, sigma,
                    rp.n_residuals, len(rp.segments), h, payload, ci_threshold,
                    {"replay_s": replay_s + rp.replay_s, "evaluations": evaluations + rp.evaluations,
                     "segment_s": segment_s, "warm_segment_s": stages[0] if len(stages) > 1 else None,
                     "stage_nfev": stage_nfev,
                     "signals": list(signals), "scales": {k: rp.scales[k] for k in signals},
                     "dt_plant": [d for d, _ in rp.substeps], "smooth": smooth,
                     "logs": [lg.name for lg in logs]})
    rel = res.relative_ci()
    poor = [not (r <= ci_threshold) or b for r, b in zip(rel, at_bound, strict=True)]
    res.poorly_identifiable = [s.name for s, bad in zip(specs, poor, strict=True) if bad]
    if not keep_poor:  # the machine written keeps the nominal value where the logs cannot tell
        written = np.where(poor, [s.nominal for s in specs], values)
        res.hydraulics, res.payload_kg = apply_params(hydraulics, specs, written)
    res.replay = rp
    return res


def prediction_errors(logs, arm, hydraulics, payload_kg=None, *, signals=("q", "qd", "p"), segment_s: float = 0.25,
                      dt_plant: float | None = None, smooth: int = 9, joint_friction=(0.0, 0.0, 0.0)) -> SignalErrors:
    """RMS error per signal of a machine's replay of ``logs`` (multiple shooting as in the fit):
    the measure by which a fitted machine is compared with the nominal one on held-out logs.
    ``payload_kg`` None: the logs' payload schedule."""
    specs = [] if payload_kg is None else [ParamSpec("payload_kg", "kg", payload_kg, 1.0, 0.0, math.inf)]
    rp = Replay(logs, arm, hydraulics, specs, signals, None, segment_s, dt_plant, smooth, joint_friction)
    return rp.signal_errors([] if payload_kg is None else [payload_kg])


def validate(fit: FitResult, logs, arm, nominal_hydraulics, *, signals=None, segment_s: float | None = None,
             dt_plant: float | None = None, smooth: int | None = None, joint_friction=(0.0, 0.0, 0.0)) -> dict:
    """Held-out check: the RMS prediction error per signal on ``logs`` (not used in the fit) of
    the nominal machine and of the fitted one, as
    ``{"logs", "nominal", "fitted"}`` of :meth:`SignalErrors.to_dict`. Where the payload was
    fitted, the nominal machine carries the fit's starting payload and the fitted one the fitted
    payload (both in place of the logs' declared schedule), as in the fit's own report. Segments,
    signals and smoothing default to the fit's."""
    ex = fit.extra
    kw = dict(signals=tuple(signals or ex["signals"]), segment_s=segment_s or ex["segment_s"], dt_plant=dt_plant,
              smooth=ex["smooth"] if smooth is None else smooth, joint_friction=joint_friction)
    names = [sp.name for sp in fit.specs]
    start_kg = fit.specs[names.index("payload_kg")].nominal if "payload_kg" in names else None
    nominal = prediction_errors(logs, arm, nominal_hydraulics, start_kg, **kw)
    fitted = prediction_errors(logs, arm, fit.hydraulics, fit.payload_kg, **kw)
    return {"logs": [lg.name for lg in logs], "nominal": nominal.to_dict(), "fitted": fitted.to_dict()}
