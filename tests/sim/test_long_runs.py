"""Long runs: a run that cannot fit in memory is refused with its size; memory grows by a
measured, bounded cost per simulated second (a 1-hour run at 1 kHz fits); progress is visible
when stderr is not a terminal."""

from __future__ import annotations

import subprocess
import sys
import tracemalloc

import numpy as np

from hydroarm.sim import load_scenario, simulate
from hydroarm.sim.result import SERIES, _available_memory, log_bytes

from .helpers import JointPD


def test_a_run_too_long_for_memory_is_one_line_with_its_size():
    proc = subprocess.run([sys.executable, "-m", "hydroarm.cli", "run", "paper-sim-sine", "--set", "duration=1e9"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    need = log_bytes(int(1e12))
    assert "needs about" in lines[0] and "available" in lines[0]
    assert f"{need / 1e15:.3g} PB" in lines[0], lines[0]  # 1.65 kB per sample: 1.65 PB


def test_log_bytes_counts_every_logged_series():
    """The estimate covers every column a run logs (counted on a real run's arrays)."""
    sc = load_scenario("paper-sim-sine", overrides={"duration": 0.05})
    res = simulate(sc, progress=False, controller=JointPD(sc.dt_control))
    logged = sum(1 if v.ndim == 1 else v.shape[1] for v in res.series.values())
    assert logged == sum(max(c, 1) for c, _, _ in SERIES.values())
    assert log_bytes(1000) >= 1000 * logged * 8


def _peak_bytes(duration: float) -> int:
    sc = load_scenario("paper-sim-sine", overrides={"duration": duration})
    ctrl = JointPD(sc.dt_control)
    tracemalloc.start()
    try:
        res = simulate(sc, progress=False, controller=ctrl)
        res.metrics()
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return peak


def test_memory_per_simulated_second_is_bounded_and_an_hour_fits():
    """Peak traced memory of a 1 s and a 3 s run (plus their metrics): the difference per second
    is the run's cost per simulated second. It stays within the estimate the refusal uses, is
    not far below it (the estimate is not vacuous), and an hour of it fits in this machine."""
    _peak_bytes(0.2)  # warm up: compiled kernels, caches
    p1, p3 = _peak_bytes(1.0), _peak_bytes(3.0)
    per_second = (p3 - p1) / 2.0
    estimate = log_bytes(1000)  # 1 kHz
    assert 0.5 * estimate < per_second <= estimate, (per_second, estimate)
    hour = 3600 * per_second
    assert hour < 6.5e9  # about 5.5 GB for an hour at 1 kHz (rows and the series copied out of them)
    avail = _available_memory()
    assert avail is None or hour < 0.8 * avail


def test_progress_lines_when_stderr_is_not_a_terminal(capsys, monkeypatch):
    simulate_module = sys.modules["hydroarm.sim.simulate"]  # (the package exports the function under that name)
    monkeypatch.setattr(simulate_module, "PROGRESS_INTERVAL", 0.0)
    sc = load_scenario("paper-sim-sine", overrides={"duration": 5.5})
    simulate(sc, progress=True, controller=JointPD(sc.dt_control))
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].endswith("simulating 5.5 [s] (5500 control samples) ...")
    steps = [ln for ln in err[1:] if "[s] simulated" in ln]
    assert len(steps) == 5  # a line per 1000 samples once the interval has passed
    assert np.all(np.diff([float(ln.split(": ")[1].split(" of")[0]) for ln in steps]) > 0)
