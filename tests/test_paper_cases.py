"""Every built-in scenario runs with every controller; compare writes figures and metrics;
AFBSMC beats BSMC on the payload cases."""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from hydroarm.control import CONTROLLERS

from hydroarm.cli import main
from hydroarm.sim import load_scenario, simulate
from hydroarm.sim.scenario import builtin_scenarios

SCENARIOS = sorted(builtin_scenarios())


def _run(scenario: str, controller: str, duration: float):
    sc = load_scenario(scenario, overrides={"controller.name": controller, "duration": duration})
    res = simulate(sc, progress=False)
    return scenario, controller, res.status, bool(np.isfinite(res.q).all() and np.isfinite(res.u).all()), \
        float(np.abs(res.u).max()), sc.controller.voltage_limit, res.metrics()["rmse_overall_rad"]


@pytest.fixture(scope="module")
def all_runs():
    """Each scenario × controller for 6 s (through the first payload change at 5 s), on 2 cores."""
    jobs = [(s, c, 6.0) for s in SCENARIOS for c in CONTROLLERS]
    with ProcessPoolExecutor(max_workers=2) as pool:
        return list(pool.map(_run, *zip(*jobs, strict=True)))


def test_every_scenario_runs_with_every_controller(all_runs):
    assert len(all_runs) == len(SCENARIOS) * len(CONTROLLERS) >= 7 * 4
    for scenario, controller, status, finite, umax, limit, rmse in all_runs:
        assert status == "completed", (scenario, controller)
        assert finite, (scenario, controller)
        assert umax <= limit + 1e-12, (scenario, controller, umax)
        assert rmse < np.radians(20), (scenario, controller, np.degrees(rmse))


@pytest.mark.parametrize("scenario", ["paper-sim-sine", "paper-sim-sawtooth"])
def test_afbsmc_beats_bsmc_with_the_payload_schedule(scenario):
    """AFBSMC tracks better than BSMC over the full 20 s with the 5 → 20 → 5 → 0 kg schedule."""
    with ProcessPoolExecutor(max_workers=2) as pool:
        runs = {c: r for _, c, _, _, _, _, r in pool.map(_run, [scenario] * 2, ["bsmc", "afbsmc"], [20.0] * 2)}
    assert runs["afbsmc"] < runs["bsmc"], {k: np.degrees(v) for k, v in runs.items()}


@pytest.mark.long
def test_compare_writes_figures_and_metrics(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", "paper-sim-sine", "--set", "duration=6", "--out", str(out)]) == 0
    figs = out / "figures"
    for name in ("joint_tracking", "load_torques", "valve_voltages", "cartesian_tracking", "path_3d",
                 "fuzzy_gains", "payload_schedule"):
        for ext in ("png", "svg"):
            f = figs / f"{name}.{ext}"
            assert f.is_file() and f.stat().st_size > 10_000, f
    from PIL import Image

    with Image.open(figs / "joint_tracking.png") as im:
        px = np.asarray(im.convert("L"))
        assert px.shape[0] > 400 and px.std() > 10  # curves, not a blank canvas
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == set(CONTROLLERS)
    for m in metrics.values():
        assert len(m["rmse_rad"]) == 3 and len(m["max_abs_error_rad"]) == 3
        assert len(m["segments"]) == 2  # 5 kg, then 20 kg from 5 s
    table = (out / "metrics.md").read_text()
    for name in CONTROLLERS:
        assert f"| {name} |" in table
    # report redraws from the saved results without rerunning
    assert main(["report", *(str(out / c) for c in CONTROLLERS), "--out", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "joint_tracking.png").stat().st_size > 10_000
