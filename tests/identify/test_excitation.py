"""The shipped excitation scenario: its table is the generator's, and it respects the bench's envelope."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from hydroarm.identify import excitation
from hydroarm.sim.reference import evaluate_reference
from hydroarm.sim.scenario import SCENARIO_DIR, load_scenario

BENCH = Path(__file__).resolve().parents[2] / "hydroarm" / "rig" / "configs" / "bench.toml"


def test_shipped_table_is_the_generators(tmp_path):
    fresh = excitation.write_table(tmp_path / "excitation.csv")
    assert fresh.read_text() == (SCENARIO_DIR / "excitation.csv").read_text()


def test_excitation_stays_inside_the_bench_safety_envelope():
    """The reference the controller follows (the scenario's spline through the table, on the
    control grid) stays inside the bench's soft limits with margin and below 70 % of its velocity
    limits, starts and ends at rest, and holds still where the design says it holds."""
    with BENCH.open("rb") as f:
        safety = tomllib.load(f)["safety"]
    sc = load_scenario("excitation")
    t = sc.control_times
    q, qd, _ = evaluate_reference(sc.reference, t)
    lo = np.radians(safety["soft_lower_deg"]) + math.radians(10.0)
    hi = np.radians(safety["soft_upper_deg"]) - math.radians(10.0)
    assert (q >= lo).all() and (q <= hi).all()
    assert (np.abs(qd).max(axis=0) < 0.7 * np.asarray(safety["velocity_limit_rad_s"])).all()
    for a, b in ((0.0, 2.0), (8.0, 9.0), (16.0, 17.0)):  # holds
        inside = (t > a + 0.01) & (t < b - 0.01)
        assert np.abs(qd[inside]).max() < 1e-3
    # the slow and fast bursts move every joint, the fast one faster relative to its amplitude
    slow = (t > 3.0) & (t < 7.0)
    fast = (t > 10.0) & (t < 15.0)
    for j in range(3):
        assert np.ptp(q[slow, j]) > math.radians(20.0)
        ratio_fast = np.abs(qd[fast, j]).max() / np.ptp(q[fast, j])
        ratio_slow = np.abs(qd[slow, j]).max() / np.ptp(q[slow, j])
        assert ratio_fast > 4.0 * ratio_slow
