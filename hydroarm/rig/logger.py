"""The run log: written to disk as the loop runs, readable with ``hydroarm.load_result`` at any time.

:class:`RunLog` makes a result folder (``scenario.toml``, ``result.npz``, ``meta.json``; see
:mod:`hydroarm.sim.result`) and keeps it current while the loop runs, without delaying it:

- the loop writes one float64 row per period into a memory-mapped file ``raw/rows.f64`` (plain
  memory stores, no system call; the pages are touched in advance) and bumps ``raw/count.i64``;
  rows that reach the map survive a crash or a kill of the loop process (they are in the page
  cache, shared with the file);
- a separate writer **process** (:mod:`hydroarm.rig._log_writer`, numpy only) wakes every
  ``chunk_s`` (1 [s]), flushes the map to disk and rewrites ``result.npz`` and ``meta.json``
  atomically (status ``"running"``), so a crash, Ctrl-C or power loss loses at most the last
  chunk; if the loop process dies it writes a last snapshot with status ``"killed"``. A process,
  not a thread, so its work never holds the loop's GIL;
- :meth:`RunLog.close` writes the final folder (compressed, with ``metrics.json`` and the
  status and reason of the stop) and removes ``raw/``.

:func:`recover_log` (``hydroarm rig recover DIR``) rebuilds the folder from ``raw/`` if both
processes were killed.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from hydroarm.errors import RigError
from hydroarm.rig import _log_writer as _w

__all__ = ["RunLog", "recover_log"]

_WRITER_SPAWN = ("import importlib.util as u, sys; s = u.spec_from_file_location('hydroarm_rig_log_writer', "
                 "sys.argv[1]); m = u.module_from_spec(s); s.loader.exec_module(m); sys.exit(m.main(sys.argv[2:]))")


class RunLog:
    """A run folder kept loadable while rows are appended.

    ``columns``: series name → width (0 for a 1-D series), in row order; ``capacity``: most rows
    the run can write. The loop writes row ``k`` with :meth:`row` and publishes it with
    :meth:`commit`.
    """

    def __init__(self, directory: str | Path, columns: dict[str, int], capacity: int, *, chunk_s: float = 1.0,
                 scenario_toml: str = "", meta: dict | None = None, files: dict[str, str] | None = None,
                 writer: bool = True) -> None:
        d = Path(directory)
        if (d / "result.npz").exists():
            raise RigError(f"log folder {str(d)!r} already holds a run; choose another --out")
        layout_cols, col = [], 0
        for name, width in columns.items():
            layout_cols.append([name, int(width), col])
            col += max(1, int(width))
        self.directory = d
        self.columns = {name: (c, w) for name, w, c in layout_cols}
        self.capacity = int(capacity)
        self.scenario_toml = scenario_toml
        self.meta = dict(meta or {})
        self.layout = {"columns": layout_cols, "ncols": col, "capacity": self.capacity, "chunk_s": float(chunk_s),
                       "meta": self.meta}
        try:
            (d / _w.RAW).mkdir(parents=True, exist_ok=True)
            (d / "scenario.toml").write_text(scenario_toml)
            for name, text in (files or {}).items():
                (d / name).write_text(text)
            (d / _w.RAW / _w.LAYOUT).write_text(json.dumps(self.layout, indent=1))
            self.rows = np.memmap(d / _w.RAW / _w.ROWS, dtype=np.float64, mode="w+", shape=(self.capacity, col))
            self.rows[:] = 0.0  # touch every page now, not during the loop
            self.count = np.memmap(d / _w.RAW / _w.COUNT, dtype=np.int64, mode="w+", shape=(1,))
            self.count[0] = 0
            _w.write_snapshot(d, "running", "", self.layout)
        except OSError as exc:
            raise RigError(f"cannot create the run log in {str(d)!r}: {exc.strerror or exc}") from None
        self.n = 0
        self.closed = False
        self._writer = None
        if writer:
            self._writer = subprocess.Popen([sys.executable, "-c", _WRITER_SPAWN, _w.__file__, str(d)],
                                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, close_fds=True)
            self._wait_ready(timeout=30.0)

    def _wait_ready(self, timeout: float) -> None:
        """Wait for the writer's "ready" line, so its start-up does not compete with the loop."""
        import select

        out = self._writer.stdout
        r, _, _ = select.select([out], [], [], timeout)
        line = out.readline() if r else b""
        out.close()
        if not line.startswith(b"ready"):
            self.abandon()
            raise RigError(f"the log writer process did not start within {timeout:g} [s]")

    def row(self, k: int) -> np.ndarray:
        """Row ``k`` of the map, to fill in place."""
        return self.rows[k]

    def commit(self, n: int) -> None:
        """Rows [0, n) are complete."""
        self.n = n
        self.count[0] = n

    def series(self) -> dict[str, np.ndarray]:
        """The committed rows as named series (copies)."""
        return _w.series_from_rows(self.rows, self.n, self.layout)

    def _stop_writer(self) -> None:
        w, self._writer = self._writer, None
        if w is None:
            return
        try:
            w.stdin.write(b"close\n")
            w.stdin.flush()
            w.stdin.close()
        except OSError:
            pass
        try:
            w.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            w.kill()
            w.wait(timeout=5.0)

    def close(self, status: str, message: str, meta: dict | None = None, series: dict | None = None,
              keep_raw: bool = False) -> Path:
        """Write the final folder with ``status`` and ``message``; ``series`` replaces or adds
        series (e.g. end-effector positions computed after the run). Returns the folder."""
        from hydroarm.sim.result import Result

        if self.closed:
            return self.directory
        self.closed = True
        self._stop_writer()
        data = self.series()
        data.update(series or {})
        self.meta.update(meta or {})
        final = self.directory / ".final"
        shutil.rmtree(final, ignore_errors=True)
        Result(data, self.scenario_toml, status, message, dict(self.meta, samples=self.n)).save(final)
        for p in final.iterdir():
            os.replace(p, self.directory / p.name)
        final.rmdir()
        del self.rows, self.count
        if not keep_raw:
            shutil.rmtree(self.directory / _w.RAW, ignore_errors=True)
        return self.directory

    def abandon(self) -> None:
        """Stop the writer without a final save (tests of the kill path)."""
        w, self._writer = self._writer, None
        if w is not None:
            w.kill()
            w.wait(timeout=5.0)


def recover_log(directory: str | Path) -> int:
    """Rebuild a run folder from its ``raw/`` rows (after both the loop and the writer were
    killed): ``result.npz`` and ``meta.json`` with status ``"killed"``, and, when the folder holds
    the run's scenario, the end-effector series (computed from ``q`` and ``q_d`` on the
    scenario's arm, as a closed log has them) and ``metrics.json``. ``raw/`` is kept. Returns the
    number of samples recovered."""
    d = Path(directory)
    if not (d / _w.RAW / _w.LAYOUT).is_file():
        why = ("it is a closed run: nothing to recover" if (d / "result.npz").is_file() and (d / "meta.json").is_file()
               else f"raw/{_w.LAYOUT} missing")
        raise RigError(f"{str(d)!r} has no raw rows to recover ({why})")
    try:
        layout = _w.read_layout(d)
        n = _w.write_snapshot(d, "killed", "", layout)
    except (OSError, ValueError, KeyError) as exc:
        raise RigError(f"cannot recover {str(d)!r} from its raw rows: {exc}") from None
    message = (f"the loop and its log writer were killed; {n} samples recovered from the raw rows "
               f"by hydroarm rig recover at {time.strftime('%Y-%m-%d %H:%M:%S')}")
    if (d / "scenario.toml").is_file() and (d / "scenario.toml").read_text().strip():
        _finish_recovered(d, message)
    else:
        _w.write_snapshot(d, "killed", message, layout)
    return n


def _finish_recovered(d: Path, message: str) -> None:
    """The recovered folder as :meth:`RunLog.close` would have left it: end-effector series,
    compressed ``result.npz``, ``metrics.json``."""
    from hydroarm.arm import load_arm
    from hydroarm.sim.result import Result, load_result
    from hydroarm.sim.simulate import resolve_urdf
    from hydroarm.sim.step import ee_positions

    r = load_result(d)
    data = dict(r.series)
    if len(r) and "ee" in data and "q" in data:
        sc = r.scenario
        arm = load_arm(resolve_urdf(sc.plant.urdf or sc.arm.urdf))
        data["ee"] = ee_positions(arm, data["q"])
        if "ee_d" in data and "q_d" in data:
            data["ee_d"] = ee_positions(arm, data["q_d"])
    meta = dict(r.meta, recovered_from="raw rows")
    Result(data, r.scenario_toml, "killed", message, meta).save(d)
