"""The measurement model: what a controller sees of the plant, for the simulator and the simulated rig.

One :class:`SensorModel` turns the true state ``x = [q, q̇, p, …]`` into the measured
``(q, q̇, p)`` of one sample, in this order:

- white noise (seeded; 12 standard normals a sample, ``[q (3), q̇ (3), p (6)]``, so the stream
  layout does not depend on which sensors are configured) of std ``angle_noise_rad``,
  ``velocity_noise_rad_s`` and ``pressure_noise_Pa``;
- incremental encoders (optional): the noisy angle in whole counts of an up/down counter zeroed
  at ``zero_rad``, ``count = ⌊direction · (q − zero) / res + 1e-9⌋`` and
  ``q = zero + direction · count · res`` with ``res = 2π / counts_per_rev`` (E40H6-5000 with X4
  decoding: 20,000 counts/rev, 0.314 [mrad]);
- a pressure ADC (optional): ``code = clip(rint((p − lo) / lsb), 0, 2**bits − 1)``,
  ``p = lo + code · lsb``;
- the velocity: measured (truth + noise), or estimated from the measured angles
  (``"filtered-difference"``, the bench has no velocity sensor) by a backward difference through
  a first-order low-pass with cutoff f_c, using the samples' own time stamps::

      v_raw = (q_k − q_{k−1}) / (t_k − t_{k−1}),   v_k = v_{k−1} + α (v_raw − v_{k−1}),
      α = 1 − exp(−2π f_c (t_k − t_{k−1}))

  The first sample after :meth:`SensorModel.reset` gives v = 0; a repeated time stamp leaves the
  estimate unchanged.

The simulator builds one from the scenario's ``[sensors]`` (:meth:`SensorModel.from_scenario`:
encoders zeroed at q = 0), the simulated rig from the bench's sensors
(:meth:`SensorModel.for_bench`: encoders zeroed at the mechanical limits, a 16-bit ADC) or from
the scenario's. Each formula above is written once, as a compiled scalar function used by the
per-sample kernel and by the rig's :class:`~hydroarm.rig.encoder.EncoderScale`,
:class:`~hydroarm.rig.adc.AdcModel` and :class:`VelocityEstimator`. Same seed → bit-identical
measurements.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydroarm.errors import ParameterError

__all__ = ["SensorModel", "VelocityEstimator", "adc_code", "encoder_count", "filter_gain"]

#: Noise rows drawn at a time (the same stream as one draw of 12 per sample).
NOISE_BLOCK = 1024

# layout of the configuration vector of the kernel (one row of 3 per joint-wise quantity)
_C_SIG_Q, _C_SIG_V, _C_ENC_RES, _C_ENC_ZERO, _C_ENC_SIGN = range(5)
_N_CFG_ROWS = 5
# scalars: pressure noise, ADC lo, ADC lsb, ADC top code (0: no ADC), encoder on, velocity estimated, 2π f_c
_S_SIG_P, _S_ADC_LO, _S_ADC_LSB, _S_ADC_TOP, _S_ENC, _S_EST, _S_W = range(7)
_N_SCAL = 7
# estimator state: [q_prev (3), v (3), t_prev, primed]
_E_Q, _E_V, _E_T, _E_PRIMED = 0, 3, 6, 7
_N_EST = 8


@njit(cache=True)
def encoder_count(q, zero, sign, res):
    """Counts an up/down counter zeroed at ``zero`` [rad] shows at angle ``q`` [rad] (a float;
    truncated toward −∞ in count space, with 1e-9 count of slack for an angle on an edge)."""
    return math.floor(sign * (q - zero) / res + 1e-9)


@njit(cache=True)
def adc_code(p, lo, lsb, top):
    """The ADC code (a float in [0, top]) of pressure ``p`` [Pa] over a span from ``lo`` in steps ``lsb``."""
    c = np.rint((p - lo) / lsb)
    if c < 0.0:
        return 0.0
    if c > top:
        return top
    return c


@njit(cache=True)
def filter_gain(w, dt):
    """α = 1 − exp(−ω_c Δt) of the first-order low-pass (ω_c = 2π f_c [rad/s], Δt [s])."""
    return -math.expm1(-w * dt)


@njit(cache=True)
def velocity_update(t, q, est, w, out):
    """One sample (t [s], q [rad] shape (3,)) of the filtered backward difference; the estimate
    [rad/s] goes to ``out``. ``est`` = [q_prev (3), v (3), t_prev, primed]."""
    if est[_E_PRIMED] == 0.0:
        for i in range(3):
            est[_E_Q + i] = q[i]
        est[_E_T] = t
        est[_E_PRIMED] = 1.0
    else:
        dt = t - est[_E_T]
        if dt > 0.0:
            a = filter_gain(w, dt)
            for i in range(3):
                v = est[_E_V + i]
                est[_E_V + i] = v + a * ((q[i] - est[_E_Q + i]) / dt - v)
                est[_E_Q + i] = q[i]
            est[_E_T] = t
    for i in range(3):
        out[i] = est[_E_V + i]


@njit(cache=True)
def _measure(t, x, noise, cfg, scal, est, out):
    """Measured [q (3), q̇ (3), p (6)] of state ``x`` into ``out`` (module docstring)."""
    enc = scal[_S_ENC] != 0.0
    for i in range(3):
        q = x[i] + cfg[_C_SIG_Q, i] * noise[i]
        if enc:
            res, zero, sign = cfg[_C_ENC_RES, i], cfg[_C_ENC_ZERO, i], cfg[_C_ENC_SIGN, i]
            q = zero + sign * encoder_count(q, zero, sign, res) * res
        out[i] = q
    if scal[_S_EST] != 0.0:
        velocity_update(t, out[0:3], est, scal[_S_W], out[3:6])
    else:
        for i in range(3):
            out[3 + i] = x[3 + i] + cfg[_C_SIG_V, i] * noise[3 + i]
    top = scal[_S_ADC_TOP]
    lo, lsb, sp = scal[_S_ADC_LO], scal[_S_ADC_LSB], scal[_S_SIG_P]
    for i in range(6):
        p = x[6 + i] + sp * noise[6 + i]
        if top > 0.0:
            p = lo + adc_code(p, lo, lsb, top) * lsb
        out[6 + i] = p


class SensorModel:
    """The true plant state → measured (q [rad], q̇ [rad/s], p [Pa]) at each sample.

    ``encoder``: an :class:`~hydroarm.rig.encoder.EncoderScale` (None: angles are not
    quantised); ``adc``: an :class:`~hydroarm.rig.adc.AdcModel` for the six pressures (None: no
    conversion); ``velocity``: ``"measured"`` or ``"filtered-difference"``.
    """

    def __init__(self, *, angle_noise_rad: float = 0.0, velocity_noise_rad_s: float = 0.0,
                 pressure_noise_Pa: float = 0.0, encoder=None, adc=None, velocity: str = "measured",
                 velocity_cutoff_hz: float = 40.0, seed: int = 0) -> None:
        if velocity not in ("measured", "filtered-difference"):
            raise ParameterError(f"sensor velocity must be 'measured' or 'filtered-difference', got {velocity!r}")
        for name, v in (("angle_noise_rad", angle_noise_rad), ("velocity_noise_rad_s", velocity_noise_rad_s),
                        ("pressure_noise_Pa", pressure_noise_Pa)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(f"sensor {name} must be finite and >= 0, got {v!r}")
        fc = float(velocity_cutoff_hz)
        if not (math.isfinite(fc) and fc > 0.0):
            raise ParameterError(f"velocity cutoff must be > 0 [Hz], got {velocity_cutoff_hz!r}")
        self.angle_noise_rad = float(angle_noise_rad)
        self.velocity_noise_rad_s = float(velocity_noise_rad_s)
        self.pressure_noise_Pa = float(pressure_noise_Pa)
        self.encoder = encoder
        self.adc = adc
        self.velocity = velocity
        self.velocity_cutoff_hz = fc
        self.measures_velocity = velocity == "measured"
        self.seed = int(seed)
        cfg = np.zeros((_N_CFG_ROWS, 3))
        cfg[_C_SIG_Q] = angle_noise_rad
        cfg[_C_SIG_V] = velocity_noise_rad_s
        cfg[_C_ENC_RES] = 1.0
        cfg[_C_ENC_SIGN] = 1.0
        scal = np.zeros(_N_SCAL)
        scal[_S_SIG_P] = pressure_noise_Pa
        if encoder is not None:
            cfg[_C_ENC_RES] = encoder.resolution_rad
            cfg[_C_ENC_ZERO] = encoder.zero_rad
            cfg[_C_ENC_SIGN] = encoder.direction
            scal[_S_ENC] = 1.0
        if adc is not None:
            scal[_S_ADC_LO] = adc.lo_Pa
            scal[_S_ADC_LSB] = adc.lsb_Pa
            scal[_S_ADC_TOP] = float(2 ** int(adc.bits) - 1)
            if adc.noise_Pa:
                raise ParameterError("SensorModel: give the pressure noise as pressure_noise_Pa, not in the AdcModel")
        scal[_S_EST] = 0.0 if self.measures_velocity else 1.0
        scal[_S_W] = 2.0 * math.pi * fc
        self._cfg, self._scal = cfg, scal
        self._est = np.zeros(_N_EST)
        self.reset()

    @classmethod
    def from_scenario(cls, scenario, seed: int | None = None) -> SensorModel:
        """The scenario's ``[sensors]`` and seed (or ``seed``); encoders, when ``encoder_ppr`` > 0,
        zeroed at q = 0."""
        s = scenario.sensors
        encoder = None
        if s.encoder_ppr:
            from hydroarm.rig.encoder import EncoderScale

            encoder = EncoderScale((s.encoder_ppr * s.encoder_decoding,) * 3)
        return cls(angle_noise_rad=s.angle_noise_rad, velocity_noise_rad_s=s.velocity_noise_rad_s,
                   pressure_noise_Pa=s.pressure_noise_Pa, encoder=encoder, velocity=s.velocity,
                   velocity_cutoff_hz=s.velocity_cutoff_hz, seed=scenario.seed if seed is None else seed)

    @classmethod
    def for_bench(cls, sim, arm, seed: int) -> SensorModel:
        """The simulated bench's sensors (a :class:`~hydroarm.rig.config.SimSection` ``sim``):
        encoders zeroed at the mechanical limits of ``arm``, the pressure ADC with its input
        noise, velocity estimated from the encoder angles."""
        from hydroarm.rig.adc import AdcModel
        from hydroarm.rig.encoder import EncoderScale
        from hydroarm.rig.sim_rig import limit_zero_angles

        cpr = sim.encoder_ppr * sim.encoder_decoding
        lo, hi = sim.pressure_range_bar
        return cls(pressure_noise_Pa=sim.pressure_noise_bar * 1e5,
                   encoder=EncoderScale((cpr,) * 3, (1, 1, 1), limit_zero_angles(arm)),
                   adc=AdcModel(sim.adc_bits, lo * 1e5, hi * 1e5), velocity="filtered-difference",
                   velocity_cutoff_hz=sim.velocity_cutoff_hz, seed=seed)

    def reset(self) -> None:
        """Restart the noise stream at the seed and forget the velocity estimate."""
        self.rng = np.random.default_rng(self.seed)
        self._noise = np.empty((0, 12))
        self._i = 0
        self._est[:] = 0.0

    def _next_noise(self) -> np.ndarray:
        if self._i == len(self._noise):
            self._noise = self.rng.standard_normal((NOISE_BLOCK, 12))
            self._i = 0
        row = self._noise[self._i]
        self._i += 1
        return row

    def noise_rows(self, n: int) -> np.ndarray:
        """The next ``n`` samples' noise (shape (n, 12), the stream advanced past them), for a
        loop that calls :attr:`kernel` itself (the simulator): sample i is measured by
        ``kernel(t, x, rows[i], *kernel_args, out)``."""
        rest = self._noise[self._i:]
        self._i = len(self._noise)
        if len(rest) >= n:
            self._i -= len(rest) - n
            return rest[:n]
        return np.concatenate([rest, self.rng.standard_normal((n - len(rest), 12))])

    @property
    def kernel(self):
        """The compiled measurement ``kernel(t, x, noise_row, *kernel_args, out)`` (see :meth:`measure_into`)."""
        return _measure

    @property
    def kernel_args(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The configuration and the velocity estimator's state the kernel works on."""
        return self._cfg, self._scal, self._est

    def measure_into(self, t: float, x, out: np.ndarray) -> None:
        """The measurement of sample time ``t`` [s] from state ``x`` into ``out`` (12 floats:
        q [rad], q̇ [rad/s], p [Pa]); ``x`` float64 with at least 12 entries."""
        _measure(t, x, self._next_noise(), self._cfg, self._scal, self._est, out)

    def measure(self, t: float, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measured angles [rad], velocities [rad/s] and pressures [Pa] at time ``t`` [s] from the
        true state ``x`` (q, q̇, p first); new arrays each call."""
        out = np.empty(12)
        self.measure_into(float(t), np.ascontiguousarray(x, dtype=np.float64), out)
        return out[0:3], out[3:6], out[6:12]


class VelocityEstimator:
    """Filtered backward difference of joint angles (module docstring); cutoff ``cutoff_hz`` [Hz].

    For rigs that read encoder angles themselves (the UDP client, the NI bench)."""

    def __init__(self, cutoff_hz: float = 40.0) -> None:
        cutoff_hz = float(cutoff_hz)
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
            raise ParameterError(f"velocity cutoff must be > 0 [Hz], got {cutoff_hz!r}")
        self.cutoff_hz = cutoff_hz
        self._w = 2 * math.pi * cutoff_hz
        self._est = np.zeros(_N_EST)
        self.reset()

    def reset(self) -> None:
        self._est[:] = 0.0

    def update(self, t: float, q) -> np.ndarray:
        """The velocity estimate [rad/s] after the sample (t [s], q [rad])."""
        out = np.empty(3)
        velocity_update(float(t), np.ascontiguousarray(q, dtype=np.float64), self._est, self._w, out)
        return out
