"""Results of a run: time series at the control rate, saved as NPZ + scenario TOML + metrics JSON.

``Result.save(dir)`` writes ``result.npz`` (compressed arrays), ``scenario.toml`` (the exact
scenario that produced it), ``metrics.json`` and ``meta.json`` (status, wall and CPU time
[s], version, the plant's joint limits and FLS 2's universes the metrics use);
``load_result(dir)`` reads them back. ``to_csv`` and ``to_mat`` (scipy.io) export the series for
users who compare with Simulink.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydroarm.errors import HydroarmError, ScenarioError

__all__ = ["LOOP_SERIES", "SERIES", "Result", "load_result"]

#: name -> (columns, unit, description); columns 0 means a 1-D series. The one log schema: the
#: simulator writes every series, the rig loop every series plus :data:`LOOP_SERIES`
#: (``hydroarm.sim.step.LOG_COLUMNS`` derives the row layout of both).
SERIES = {
    "t": (0, "s", "time"),
    "q": (3, "rad", "joint angles (true)"),
    "qd": (3, "rad/s", "joint velocities (true)"),
    "q_meas": (3, "rad", "joint angles as measured"),
    "qd_meas": (3, "rad/s", "joint velocities as measured or estimated (sensors.velocity)"),
    "p_meas": (6, "Pa", "chamber pressures as measured"),
    "q_d": (3, "rad", "reference angles"),
    "qd_d": (3, "rad/s", "reference velocities"),
    "qdd_d": (3, "rad/s^2", "reference accelerations"),
    "u": (3, "V", "valve commands"),
    "p": (6, "Pa", "chamber pressures P1_1, P2_1, P1_2, P2_2, P1_3, P2_3"),
    "x3": (3, "N or N*m", "actuator force/torque (rotary N*m, cylinder N)"),
    "x3d": (3, "N or N*m", "desired actuator force/torque (controller)"),
    "tau": (3, "N*m", "actuator joint torques"),
    "d_hat": (3, "N*m", "estimated load torque (observer)"),
    "tau_load": (3, "N*m", "true load torque d (Eq. 2): nominal-model torque minus hydraulic torque J_a x3"),
    "K1": (3, "N*m*s/rad", "outer-loop gain K1 (fuzzy or fixed), Eq. 21: multiplies s1 in a joint torque"),
    "Km": (3, "N*m*s/rad", "adaptive gain boost Km (FLS 2), added to K1 (Eq. 35)"),
    "s1": (3, "rad/s", "outer sliding variable"),
    "s2": (3, "N or N*m", "inner sliding variable"),
    "saturated": (3, "-", "valve command saturated (0/1)"),
    "payload_kg": (0, "kg", "payload mass"),
    "ee": (3, "m", "end-effector position (true)"),
    "ee_d": (3, "m", "end-effector reference position"),
}

#: Series only a rig run logs (:func:`hydroarm.rig.loop.run_loop`): the command before the safety
#: monitor and the loop's timing. Same form as :data:`SERIES`.
LOOP_SERIES = {
    "u_controller": (3, "V", "valve commands as the controller computed them (u: after the safety monitor)"),
    "t_meas": (0, "s", "time stamp of the measurement"),
    "fresh": (0, "-", "the measurement was new this period (0/1)"),
    "wake_late_s": (0, "s", "wake-up past the period's deadline"),
    "compute_s": (0, "s", "controller and safety monitor time"),
    "cycle_s": (0, "s", "read-to-write time"),
}


@dataclass
class Result:
    """A run's time series (arrays named as in :data:`SERIES`), its scenario and its status."""

    series: dict[str, np.ndarray]
    scenario_toml: str
    status: str = "completed"  # "completed" or "diverged"
    message: str = ""
    meta: dict = field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        series = self.__dict__.get("series", {})
        if name in series:
            return series[name]
        raise AttributeError(name)

    def __len__(self) -> int:
        return len(self.series["t"])

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    @property
    def scenario(self):
        """The :class:`~hydroarm.sim.scenario.Scenario` this result came from."""
        import tomllib

        from hydroarm.schema import build
        from hydroarm.sim.scenario import Scenario

        return build(Scenario, tomllib.loads(self.scenario_toml))

    def metrics(self, window=None) -> dict:
        """:func:`~hydroarm.sim.metrics.compute_metrics`; ``window`` overrides ``metrics.window``."""
        from hydroarm.sim.metrics import compute_metrics

        return compute_metrics(self, window=window)

    def save(self, directory: str | Path) -> Path:
        """Write the result folder; returns its path."""
        d = Path(directory)
        try:
            d.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(d / "result.npz", **self.series)
            (d / "scenario.toml").write_text(self.scenario_toml)
            (d / "metrics.json").write_text(json.dumps(self.metrics(), indent=2))
            meta = dict(self.meta, status=self.status, message=self.message)
            (d / "meta.json").write_text(json.dumps(meta, indent=2))
        except OSError as exc:
            raise HydroarmError(f"cannot write results to {str(d)!r}: {exc.strerror or exc}") from None
        return d

    def to_csv(self, path: str | Path) -> Path:
        """One CSV, a column per series component (``q_1``, ``q_2``, ...), a row per sample."""
        cols, names = [], []
        for name, arr in self.series.items():
            arr = np.asarray(arr, float)
            if arr.ndim == 1:
                cols.append(arr)
                names.append(name)
            else:
                for j in range(arr.shape[1]):
                    cols.append(arr[:, j])
                    names.append(f"{name}_{j + 1}")
        path = Path(path)
        np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(names), comments="")
        return path

    def to_mat(self, path: str | Path) -> Path:
        """A MATLAB .mat file with one variable per series (scipy.io.savemat)."""
        from scipy.io import savemat

        path = Path(path)
        savemat(path, {k: np.asarray(v, float) for k, v in self.series.items()}, do_compression=True)
        return path


def load_result(directory: str | Path) -> Result:
    """Read a folder written by :meth:`Result.save`."""
    d = Path(directory)
    npz = d / "result.npz"
    if not npz.is_file():
        raise ScenarioError(f"{str(d)!r} is not a hydroarm result folder (no result.npz)")
    with np.load(npz) as f:
        series = {k: f[k] for k in f.files}
    meta_path = d / "meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {}
    status = meta.pop("status", "completed")
    message = meta.pop("message", "")
    return Result(series, (d / "scenario.toml").read_text(), status, message, meta)
