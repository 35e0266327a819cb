"""What a log says was measured: the valve commands and the measured angles, velocities, pressures.

A log is a result folder (:func:`hydroarm.load_result`); rig logs and simulated results share
one schema (:data:`hydroarm.sim.result.SERIES`): ``q_meas``, ``qd_meas`` and ``p_meas`` are what
the controller was given (``q``, ``qd``, ``p`` the true state where it is known: a simulation, the
simulated rig; on a real bench the same readings). A rig log also has the loop's series
(``t_meas``, ``cycle_s``, ...). A simulated result written before the measured series were
logged is refused: run it again.

Where the velocity was not measured by a sensor but estimated from the encoder angles (every rig
log: the bench has no velocity sensor; a simulated run with ``sensors.velocity =
"filtered-difference"``), the logged estimate lags the motion by its low-pass filter. Such a log's
velocity is taken instead as the derivative of a centred quadratic Savitzky–Golay fit of the
measured angles over :data:`VELOCITY_WINDOW` samples: no lag, and the encoder's counts averaged.

``u`` is the command that was applied, held over each control period (zero-order hold).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydroarm.errors import ScenarioError

__all__ = ["VELOCITY_WINDOW", "MeasuredLog", "angle_derivative", "read_log"]

VELOCITY_WINDOW = 15  # [samples] centred window of the velocity estimated from the angles


@dataclass
class MeasuredLog:
    """One log's measured signals on the control grid (arrays of N samples)."""

    name: str
    t: np.ndarray  # (N,) [s]
    u: np.ndarray  # (N, 3) [V] applied command, held over [t_k, t_k+1)
    q: np.ndarray  # (N, 3) [rad] measured
    qd: np.ndarray  # (N, 3) [rad/s] measured
    p: np.ndarray  # (N, 6) [Pa] measured
    payload_kg: np.ndarray  # (N,) [kg] the logged (declared) payload
    dt_control: float  # [s]
    dt_plant: float  # [s] the log's scenario's plant step
    scenario: object  # the log's Scenario
    source: str  # "rig" or "simulation"
    path: str = ""  # the result folder
    velocity_source: str = "sensor"  # "sensor", or "angles" (estimated here from q)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def pressures_measured(self) -> bool:
        """False when every chamber reads one constant (a bench without pressure transducers)."""
        return bool(np.ptp(self.p, axis=0).max() > 0.0)


def angle_derivative(q: np.ndarray, dt: float, window: int = VELOCITY_WINDOW) -> np.ndarray:
    """dq/dt [rad/s] from sampled angles: centred quadratic Savitzky–Golay derivative."""
    from scipy.signal import savgol_filter

    return savgol_filter(q, window, 2, deriv=1, delta=dt, axis=0, mode="interp")


def read_log(directory: str | Path) -> MeasuredLog:
    """The :class:`MeasuredLog` of a result folder (module docstring)."""
    from hydroarm.sim.result import load_result

    d = Path(directory)
    r = load_result(d)
    s = r.series
    for key in ("t", "u", "q_meas"):
        if key not in s:
            raise ScenarioError(f"{str(d)!r}: the log has no {key!r} series")
    n = len(s["t"])
    if n < 3:
        raise ScenarioError(f"{str(d)!r}: the log has {n} samples; identification needs a recorded run")
    sc = r.scenario
    t = np.asarray(s["t"], float)
    if "p_meas" not in s or "qd_meas" not in s:
        raise ScenarioError(f"{str(d)!r}: the log has no measured velocities and pressures (qd_meas, p_meas): "
                            f"it was written by an older hydroarm; run it again")
    source = "rig" if "t_meas" in s else "simulation"
    q = np.asarray(s["q_meas"], float)
    qd = np.asarray(s["qd_meas"], float)
    p = np.asarray(s["p_meas"], float)
    steps = np.diff(t)
    dt = float(np.median(steps))
    if not np.allclose(steps, dt, rtol=1e-6, atol=1e-9):
        raise ScenarioError(f"{str(d)!r}: samples are not evenly spaced (median {dt:g} [s]); identification "
                            f"replays a fixed control period")
    pay = np.asarray(s.get("payload_kg", np.zeros(n)), float)
    velocity = "angles" if source == "rig" or sc.sensors.velocity != "measured" else "sensor"
    if velocity == "angles":
        if n < VELOCITY_WINDOW:
            raise ScenarioError(f"{str(d)!r}: {n} samples; the velocity estimate needs {VELOCITY_WINDOW}")
        qd = angle_derivative(q, dt)
    return MeasuredLog(d.name or str(d), t, np.asarray(s["u"], float), q, qd, p, pay, dt, sc.dt_plant, sc, source,
                       str(d), velocity)
