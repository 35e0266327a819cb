"""Results of a run: time series at the control rate, saved as NPZ + scenario TOML + metrics JSON.

``Result.save(dir)`` writes ``result.npz`` (compressed arrays), ``scenario.toml`` (the exact
scenario that produced it), ``metrics.json`` and ``meta.json`` (status, wall and CPU time
[s], version, the plant's joint limits and FLS 2's universes the metrics use), and with
``csv=True`` / ``mat=True`` also ``result.csv`` / ``result.mat``; ``load_result(dir)`` reads them
back. ``to_csv`` and ``to_mat`` (scipy.io) export the series for users who compare with Simulink.

A save never leaves an older result looking current: the files are written into a hidden
folder inside ``dir`` first, then every file of :data:`RESULT_FILES` already in ``dir`` is
removed (``result.npz`` first, so a half-replaced folder is not a result) and the new files are
moved in (``result.npz`` last). A folder interrupted in between holds no ``result.npz`` and
``load_result`` refuses it.

``load_result`` turns a damaged folder (missing, empty, truncated or CRC-corrupted
``result.npz``, series of unequal lengths, a ``meta.json`` or ``scenario.toml`` that is missing
or does not parse) into one :class:`~hydroarm.errors.ScenarioError` naming the file.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydroarm.errors import HydroarmError, ScenarioError

__all__ = ["LOOP_SERIES", "RESULT_FILES", "SERIES", "STATUSES", "Result", "check_memory", "clear_result", "load_result",
           "log_bytes"]

#: The files a result folder may hold; a save removes all of them before moving the new ones in.
RESULT_FILES = ("result.npz", "scenario.toml", "metrics.json", "meta.json", "result.csv", "result.mat")

#: What ``Result.status`` may read: a run that reached its end, left the physical envelope, was
#: stopped by SIGINT / SIGTERM, or (rig logs) is still being written, lost its loop process, was
#: stopped by a safety limit, hit a fault or an error, or missed too many of its deadlines.
STATUSES = ("completed", "diverged", "interrupted", "running", "killed", "stopped", "fault", "error", "degraded")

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
    status: str = "completed"  # one of STATUSES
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

    def save(self, directory: str | Path, csv: bool = False, mat: bool = False) -> Path:
        """Write the result folder (and ``result.csv`` / ``result.mat`` if asked); returns its path.

        Files of an older result in the folder are replaced or removed (see the module doc)."""
        d = Path(directory)
        try:
            d.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=".saving-", dir=d))
            try:
                np.savez_compressed(tmp / "result.npz", **self.series)
                (tmp / "scenario.toml").write_text(self.scenario_toml)
                (tmp / "metrics.json").write_text(json.dumps(self.metrics(), indent=2))
                meta = dict(self.meta, status=self.status, message=self.message)
                (tmp / "meta.json").write_text(json.dumps(meta, indent=2))
                if csv:
                    self.to_csv(tmp / "result.csv")
                if mat:
                    self.to_mat(tmp / "result.mat")
                clear_result(d)  # result.npz first: from here on the folder is no result
                for name in sorted(RESULT_FILES, key=lambda n: n == "result.npz"):  # result.npz last
                    if (tmp / name).exists():
                        os.replace(tmp / name, d / name)
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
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


#: float64 values held per control sample, beyond the log's rows and the series copied out of
#: them at the end: the sensor noise drawn for the run (12), the post-run τ, x3, load-torque
#: terms (9), the reference samples and their read-only copies (t, q_d, q̇_d, q̈_d: 1 + 2 × 9), the
#: end-effector positions (ee, ee_d) and the metrics' temporaries (e, |e| and a few 3-column
#: reductions).
_EXTRA_FLOATS = 12 + 9 + 19 + 6 + 12


def log_bytes(n_samples: int) -> int:
    """Bytes a run of ``n_samples`` control samples holds in memory at its peak: the log's rows
    (:data:`hydroarm.sim.step.SIM_COLUMNS`) and the series copied out of them, plus the extras."""
    from hydroarm.sim.step import SIM_COLUMNS, Layout

    per = 2 * Layout(SIM_COLUMNS).width + _EXTRA_FLOATS
    return int(n_samples) * per * 8


def _available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux MemAvailable), None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n:.3g} PB"


def check_memory(sc) -> None:
    """ScenarioError when the log of scenario ``sc`` cannot fit in the memory available (80 % of
    it), naming the size; called by ``load_scenario`` and ``simulate`` before any allocation."""
    need = log_bytes(sc.n_control)
    avail = _available_memory()
    if avail is not None and need > 0.8 * avail:
        raise ScenarioError(
            f"duration = {sc.duration:g} [s] at dt_control = {sc.dt_control:g} [s] ({sc.n_control:.4g} samples) "
            f"needs about {_size(need)} of memory for the log ({_size(log_bytes(1))} per sample), more than the "
            f"{_size(avail)} available: shorten the run or split it into several")


def clear_result(directory: str | Path) -> None:
    """Remove the files of :data:`RESULT_FILES` from ``directory`` (``result.npz`` first), so
    a run that starts there leaves no older result behind, even if it is stopped before its
    first save."""
    d = Path(directory)
    try:
        for name in RESULT_FILES:
            (d / name).unlink(missing_ok=True)
    except OSError as exc:
        raise HydroarmError(f"cannot remove the earlier result in {str(d)!r}: {exc.strerror or exc}") from None


def load_result(directory: str | Path) -> Result:
    """Read a folder written by :meth:`Result.save` (ScenarioError, naming the file, when it is
    not one or is damaged)."""
    d = Path(directory)
    npz = d / "result.npz"
    if not d.is_dir():
        raise ScenarioError(f"{str(d)!r} is not a hydroarm result folder (it does not exist)")
    if not npz.is_file():
        raise ScenarioError(f"{str(d)!r} is not a hydroarm result folder (no result.npz)")
    try:
        with np.load(npz, allow_pickle=False) as f:
            series = {k: np.asarray(f[k]) for k in f.files}
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise ScenarioError(f"{str(npz)!r} is damaged or truncated ({_why(exc)}); run the scenario again") from None
    missing = [k for k in ("t", "q", "q_d") if k not in series]
    if missing:
        raise ScenarioError(f"{str(npz)!r} holds no series {', '.join(missing)} (not a hydroarm result, or damaged)")
    n = len(series["t"]) if series["t"].ndim == 1 else -1
    bad = [k for k, v in series.items() if v.ndim == 0 or len(v) != n]
    if n < 0 or bad:
        raise ScenarioError(f"{str(npz)!r} is damaged: series {', '.join(bad) or 't'} do not have one row "
                            f"per time sample ({max(n, 0)})")
    meta = _read_json(d / "meta.json", required=False)
    status = meta.pop("status", "completed")
    message = meta.pop("message", "")
    if status not in STATUSES:
        raise ScenarioError(f"{str(d / 'meta.json')!r}: status {status!r} is not one of {', '.join(STATUSES)}")
    toml_path = d / "scenario.toml"
    if not toml_path.is_file():
        raise ScenarioError(f"{str(d)!r} has no scenario.toml (the scenario of the run); the folder is incomplete")
    try:
        scenario_toml = toml_path.read_text(encoding="utf-8")
        _toml_loads(scenario_toml)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ScenarioError(f"{str(toml_path)!r} does not parse ({_why(exc)})") from None
    return Result(series, scenario_toml, str(status), str(message), meta)


def _toml_loads(text: str) -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:
        import tomli as tomllib
    return tomllib.loads(text)


def _why(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _read_json(path: Path, required: bool) -> dict:
    if not path.is_file():
        if required:
            raise ScenarioError(f"{str(path)!r} is missing")
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ScenarioError(f"{str(path)!r} is damaged ({_why(exc)})") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{str(path)!r} is damaged (expected a JSON object, got {type(data).__name__})")
    return data
