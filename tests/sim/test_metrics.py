"""Metrics against hand-built series with known answers."""

from __future__ import annotations

import numpy as np

from hydroarm.sim.metrics import compute_metrics, metrics_table
from hydroarm.sim.result import SERIES, Result


def fake_result(e, u=None, payload=None, dt=1e-3):
    n = len(e)
    s = {k: np.zeros((n,) if c == 0 else (n, c)) for k, (c, _, _) in SERIES.items()}
    s["t"] = np.arange(n) * dt
    s["q"] = e.copy()
    if u is not None:
        s["u"] = u
    if payload is not None:
        s["payload_kg"] = payload
    return Result(s, "", "completed")


def test_rmse_max_and_chattering_closed_forms():
    n = 4000
    t = np.arange(n) * 1e-3
    e = np.column_stack([0.01 * np.sin(2 * np.pi * t), 0.02 * np.ones(n), np.zeros(n)])
    u = np.column_stack([np.where(np.arange(n) % 2, 1.0, -1.0), np.zeros(n), np.linspace(0, 4, n)])
    m = compute_metrics(fake_result(e, u))
    assert np.allclose(m["rmse_rad"], [0.01 / np.sqrt(2), 0.02, 0.0], rtol=1e-3)
    assert np.allclose(m["max_abs_error_rad"], [0.01, 0.02, 0.0], rtol=1e-4)
    # alternating ±1 V every sample: total variation 2 V per sample over 4 s
    assert np.isclose(m["chattering_V_per_s"][0], 2.0 * (n - 1) / 4.0)
    assert np.isclose(m["chattering_V_per_s"][2], 4.0 / 4.0, rtol=1e-3)
    assert np.allclose(m["rms_voltage_V"][0], 1.0)
    assert m["observer_error_rms_Nm"] is None  # no observer


def test_segments_follow_the_payload_schedule():
    n = 3000
    payload = np.where(np.arange(n) < 1000, 5.0, 20.0)
    e = np.full((n, 3), 1e-3)
    e[1000:1100, 1] = 0.05  # a bump right after the change
    m = compute_metrics(fake_result(e, payload=payload))
    assert [s["payload_kg"] for s in m["segments"]] == [5.0, 20.0]
    assert np.isclose(m["segments"][1]["peak_error_after_change_rad"][1], 0.05)
    assert np.isclose(m["segments"][1]["error_before_change_rms_rad"], np.sqrt(3) * 1e-3)
    # 2 s after the change (dt 1e-3, 2000 samples): 100 with ‖e‖² = 2e-6 + 0.05², 1900 with 3e-6
    expect = np.sqrt((100 * (2e-6 + 0.05**2) + 1900 * 3e-6) / 2000)
    assert np.isclose(m["segments"][1]["error_after_change_rms_rad"], expect)
    assert "recovery_time_s" not in m["segments"][1]


def test_window_rmse_and_max_against_closed_forms():
    """e = 0.01 sin(2π t) on joint 1 and a ramp 0.01 t on joint 2 over 4 s: inside [1, 3] s the
    sine's RMS is 0.01/√2 (whole periods) and the ramp's is 0.01 √((3³ − 1³)/3 / 2); max |e| is
    0.01 and 0.03; [2] runs to the end; a window past the run holds no samples."""
    n = 4000
    t = np.arange(n) * 1e-3
    e = np.column_stack([0.01 * np.sin(2 * np.pi * t), 0.01 * t, np.zeros(n)])
    m = compute_metrics(fake_result(e), window=(1.0, 3.0))
    w = m["window"]
    assert w["samples"] == 2001 and w["t0_s"] == 1.0 and w["t1_s"] == 3.0
    assert np.isclose(w["rmse_rad"][0], 0.01 / np.sqrt(2), rtol=1e-3)
    assert np.isclose(w["rmse_rad"][1], 0.01 * np.sqrt((27 - 1) / 3 / 2), rtol=1e-3)
    assert np.allclose(w["max_abs_error_rad"][:2], [0.01, 0.03], rtol=1e-4)
    assert np.isclose(w["rmse_overall_rad"], np.sqrt(np.mean(np.square(w["rmse_rad"]))))
    assert np.allclose(w["rmse_deg"], np.degrees(w["rmse_rad"]))
    assert not np.isclose(m["rmse_rad"][1], w["rmse_rad"][1])  # the whole run's figure is kept beside it
    open_end = compute_metrics(fake_result(e), window=(2.0,))["window"]
    assert open_end["samples"] == 2000 and open_end["t1_s"] == t[-1] and open_end["requested_s"] == [2.0]
    assert np.isclose(open_end["max_abs_error_rad"][1], 0.01 * t[-1])
    late = compute_metrics(fake_result(e), window=(5.0,))["window"]
    assert late["samples"] == 0 and np.isnan(late["rmse_overall_rad"])
    assert compute_metrics(fake_result(e), window=())["window"] is None


def test_window_comes_from_the_scenario():
    from hydroarm.sim.scenario import Scenario

    sc = Scenario(duration=4.0)
    e = np.zeros((4000, 3))
    res = fake_result(e)
    res.scenario_toml = sc.to_toml().replace("window = []", "window = [1.5, 2.5]")
    assert res.metrics()["window"]["samples"] == 1001
    res.scenario_toml = ""  # no window in the scenario: none reported
    assert res.metrics()["window"] is None


def test_speed_above_the_velocity_limit_and_peak_speed():
    """q̇ = 3 sin(2π t) on joint 1 against a 2.5 rad/s limit: |q̇| > 2.5 a share
    1 − (2/π) asin(2.5/3) of the time; joint 2 never reaches its limit; joint 3 always is past it."""
    n = 10000
    t = np.arange(n) * 1e-3
    res = fake_result(np.zeros((n, 3)))
    res.series["qd"] = np.column_stack([3.0 * np.sin(2 * np.pi * t), np.full(n, -1.0), np.full(n, -3.5)])
    res.meta = {"joint_limits": {"velocity_rad_s": [2.5, 1.5, 3.0]}}
    m = compute_metrics(res)
    # sampled at 1000 per period: each of the 4 crossings per period moves the share by ≤ 1/1000
    assert np.isclose(m["speed_above_limit_fraction"][0], 1 - 2 / np.pi * np.arcsin(2.5 / 3.0), atol=4e-3)
    assert m["speed_above_limit_fraction"][1:] == [0.0, 1.0]
    assert np.allclose(m["peak_speed_rad_s"], [3.0, 1.0, 3.5], rtol=1e-6)
    res.meta = {}  # limits unknown: the share is not reported
    assert compute_metrics(res)["speed_above_limit_fraction"] is None


def test_fls2_input_clipping_share():
    """d̂ ramps through ±20 N·m on joint 1 and ±200 on joint 2; with pairing (2, 3, 2) / (1, 2, 3)
    and universes ±150 (input1 of joints 1 and 3), ±40 (input1 of joint 2), ±10, ±150, ±40 (input2):
    the share outside each is that of a uniform ramp beyond the bound."""
    n = 4001
    d = np.column_stack([np.linspace(-20, 20, n), np.linspace(-200, 200, n), np.linspace(-30, 30, n)])
    res = fake_result(np.zeros((n, 3)))
    res.series["d_hat"] = d
    res.meta = {"fls2_inputs": {"input1_joint": [1, 2, 1], "input2_joint": [0, 1, 2],
                                "input1_universe": [[-150, 150], [-40, 40], [-150, 150]],
                                "input2_universe": [[-10, 10], [-150, 150], [-40, 40]]}}
    clip = compute_metrics(res)["fls2_input_clipped_fraction"]
    assert np.allclose(clip["input1"], [0.25, 0.0, 0.25], atol=1e-3)  # d̂_2 beyond ±150 of ±200; d̂_3 inside ±40
    assert np.allclose(clip["input2"], [0.5, 0.25, 0.0], atol=1e-3)
    assert np.allclose(clip["either"], [0.5, 0.25, 0.25], atol=1e-3)
    res.meta = {}
    assert compute_metrics(res)["fls2_input_clipped_fraction"] is None


def test_run_facts_carry_the_controllers_fls2_universes():
    """The universes recorded for the metrics are those of the shipped FLS 2 file, read here
    straight from its TOML (per-joint overrides over the shared universe)."""
    import tomllib

    from hydroarm.control.fuzzy import FLS2_PATH

    from hydroarm.sim import load_scenario
    from hydroarm.sim.metrics import run_facts
    from hydroarm.sim.simulate import build_controller, build_plant

    sc = load_scenario("paper-sim-sine")
    arm = build_plant(sc).arm
    facts = run_facts(arm, build_controller(sc, "afbsmc"))
    doc = tomllib.loads(FLS2_PATH.read_text())
    for key in ("input1", "input2"):
        want = [doc["joints"].get(str(j), {}).get(key, {}).get("universe", doc[key]["universe"]) for j in (1, 2, 3)]
        assert facts["fls2_inputs"][f"{key}_universe"] == want
        assert facts["fls2_inputs"][f"{key}_joint"] == [j - 1 for j in doc["pairing"][key]]
    assert facts["joint_limits"]["velocity_rad_s"] == arm.velocity_limits.tolist()
    assert "fls2_inputs" not in run_facts(arm, build_controller(sc, "bsmc"))


def test_table_marks_whole_run_and_window():
    n = 3000
    t = np.arange(n) * 1e-3
    e = np.column_stack([0.02 * (t < 1.0), 0.01 * np.ones(n), np.zeros(n)])
    res = fake_result(e)
    res.meta = {"joint_limits": {"velocity_rad_s": [2.5, 2.5, 3.0]}}
    m = compute_metrics(res, window=(1.0,))
    table = metrics_table({"x": m})
    head, _, row = table.splitlines()[:3]
    assert "RMSE q1 [deg] (run / win)" in head and "max abs e [deg] (run / win)" in head
    assert f"| {m['rmse_deg'][0]:.3f} / 0.000 |" in row
    assert f"| {np.degrees(0.02):.3f} / {np.degrees(0.01):.3f} |" in row
    assert "win: metrics.window, from 1 s, 2000 samples" in table
    assert "(URDF limits 2.5, 2.5, 3 rad/s)" in table and "| x | 0.00, 0.00, 0.00 | 0.0, 0.0, 0.0 | — |" in table
    plain = metrics_table({"x": compute_metrics(res, window=())})
    assert "(run / win)" not in plain and "/ " not in plain.splitlines()[2]
