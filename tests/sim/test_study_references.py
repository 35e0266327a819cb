"""Scenarios with the study references (chirp, multi-sine, table, user code), starts on the
reference, joint-limit errors, and the tracking metrics they report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydroarm.cli import main
from hydroarm.errors import ScenarioError
from hydroarm.sim import load_result, load_scenario, simulate

SHORT = {"duration": 1.5}


def _check_started_on_reference(r):
    """At rest on q_d(0), and no reaching phase: the error never grows past a degree (from the
    paper's q(0) it starts at tens of degrees), and no joint exceeds its URDF velocity limit."""
    assert r.completed
    assert np.array_equal(r.q[0], r.q_d[0]) and not r.qd[0].any()
    m = r.metrics()
    assert max(m["max_abs_error_deg"]) < 1.0, m["max_abs_error_deg"]
    assert m["speed_above_limit_fraction"] == [0.0, 0.0, 0.0]
    return m


def test_chirp_scenario():
    """chirp-demo: the logged q_d is scipy.signal.chirp's sweep, and the run tracks it from q_d(0)."""
    from scipy.signal import chirp

    sc = load_scenario("chirp-demo", overrides=SHORT)
    r = simulate(sc, progress=False)
    ref = sc.reference
    for j in range(3):
        want = np.radians(ref.offset_deg[j]) + np.radians(ref.amplitude_deg[j]) * chirp(
            r.t, ref.chirp_f0_hz[j], ref.chirp_time, ref.chirp_f1_hz[j], phi=np.degrees(ref.phase_rad[j] - np.pi / 2))
        assert np.abs(r.q_d[:, j] - want).max() < 1e-9
    _check_started_on_reference(r)


def test_multisine_scenario():
    """multisine-demo: the logged q_d is the sum of the components with Schroeder phases."""
    sc = load_scenario("multisine-demo", overrides=SHORT)
    r = simulate(sc, progress=False)
    ref = sc.reference
    for j in range(3):
        n = len(ref.multisine_hz[j])
        want = np.radians(ref.offset_deg[j]) + sum(
            np.radians(a) * np.sin(2 * np.pi * f * r.t - np.pi * k * (k - 1) / n)
            for k, (f, a) in enumerate(zip(ref.multisine_hz[j], ref.multisine_deg[j], strict=True), start=1))
        assert np.abs(r.q_d[:, j] - want).max() < 1e-12
    _check_started_on_reference(r)


def test_table_scenario():
    """table-demo: the logged q_d passes through the CSV's rows (here those at 0 and 1 s), and the
    saved scenario names the file read by its absolute path."""
    sc = load_scenario("table-demo", overrides=SHORT)
    r = simulate(sc, progress=False)
    rows = np.loadtxt(sc.reference.table_file, delimiter=",", skiprows=2)
    for t_row, *deg in rows[rows[:, 0] <= r.t[-1]]:
        k = int(round(t_row / sc.dt_control))
        assert np.allclose(r.q_d[k], np.radians(deg), atol=1e-12)
    assert r.scenario.reference.table_file == sc.reference.table_file and sc.reference.table_file.startswith("/")
    _check_started_on_reference(r)


def test_start_on_reference_removes_the_reaching_phase():
    """The paper's sine case from q_d(0) instead of q(0) = (0.1, 0.6, 0.8): no reaching phase, so
    no 60° error and no slewing past the URDF's velocity limits, which the run from q(0) shows."""
    on_ref = simulate(load_scenario("paper-sim-sine", overrides={"duration": 1.0, "initial.start": "reference"}),
                      progress=False)
    _check_started_on_reference(on_ref)
    assert np.allclose(np.degrees(on_ref.q[0]), [-60.0, 20.0, 30.0])
    reaching = simulate(load_scenario("paper-sim-sine", overrides={"duration": 1.0}), progress=False)
    m = reaching.metrics()
    assert max(m["max_abs_error_deg"]) > 60.0
    lim = np.asarray(m["velocity_limit_rad_s"])
    assert np.all(np.asarray(m["peak_speed_rad_s"]) > lim)
    assert np.allclose(m["speed_above_limit_fraction"], np.mean(np.abs(reaching.qd) > lim, axis=0))
    with pytest.raises(ScenarioError, match="initial.qd"):
        load_scenario("paper-sim-sine", overrides={"initial.start": "reference", "initial.qd": [0.0, 0.1, 0.0]})


def _user_reference(t):
    """A slow sine about the paper's mid pose [rad, rad/s, rad/s²]."""
    w = np.array([1.1, 0.7, 1.9])
    a = np.array([0.2, 0.1, 0.15])
    return [0.0, 1.0, 1.5] + a * np.sin(w * t), a * w * np.cos(w * t), -a * w**2 * np.sin(w * t)


def test_user_callable_reference_is_recorded(tmp_path, capsys):
    sc = load_scenario("paper-sim-sine", overrides={"duration": 0.5, "initial.start": "reference"})
    r = simulate(sc, progress=False, reference=_user_reference)
    want = np.array([_user_reference(t) for t in r.t])
    assert np.array_equal(r.q_d, want[:, 0]) and np.array_equal(r.qd_d, want[:, 1])
    assert np.array_equal(r.q[0], want[0, 0])
    saved = r.save(tmp_path / "run")
    ref = load_result(saved).scenario.reference
    assert ref.type == "user" and ref.source.endswith("test_study_references._user_reference")
    # the saved scenario cannot be re-run without the code: one line, exit 2
    assert main(["run", str(saved / "scenario.toml"), "--out", str(tmp_path / "again")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Python code" in err[0] and "_user_reference" in err[0]


def test_user_callable_outside_the_limits_is_refused():
    sc = load_scenario("paper-sim-sine", overrides={"duration": 0.5, "initial.start": "reference"})

    def too_far(t):  # joint 2 reaches 2.2 rad at t = 0.3 s, past the URDF's 120° (2.094 rad)
        return [0.0, 1.8 + t, 1.5], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]

    with pytest.raises(ScenarioError, match=r"reference \(.*too_far\): joint 2 .* from t = 0.295 \[s\].*"
                                            r"furthest out at t = 0.499 \[s\].*0.205 \[rad\]\) above the upper"):
        simulate(sc, progress=False, reference=too_far)


@pytest.mark.parametrize("args, message", [
    (["paper-sim-sine", "--set", "reference.offset_deg=[0,60,150]"],
     r"reference \(joint-sine\): joint 3 is outside its limits \[10, 160\] \[deg\] from t = 2.767 \[s\]; furthest "
     r"out at t = 5 \[s\], q3 = 210 \[deg\]: 50 \[deg\] \(0.873 \[rad\]\) above the upper limit 160 \[deg\]"),
    (["paper-sim-sine", "--set", "initial.q=[0.1,-0.7,0.8]"],
     r"initial.q: joint 2 at -0.7 \[rad\] .* below the lower limit -30 \[deg\]"),
    (["chirp-demo", "--set", "reference.amplitude_deg=[15,10,85]"],  # 5° below from t = 0, 15° above later
     r"reference \(joint-chirp\): joint 3 is outside its limits .* from t = 0 \[s\]; furthest out .*: 15 \[deg\] "
     r"\(0.262 \[rad\]\) above the upper limit 160"),
    (["multisine-demo", "--set", "reference.offset_deg=[110,60,90]"], r"reference \(joint-multisine\): joint 1 "),
    (["table-demo", "--set", "duration=20"],
     r"table-demo.csv' covers t = 0 \.\. 10 \[s\], the run needs 0 \.\. 19.999"),
    (["paper-sim-sine", "--window", "2:x"], r"--window '2:x': expected T0:T1"),
])
def test_out_of_limits_and_bad_windows_are_one_line_exit_2(capsys, args, message):
    import re

    assert main(["run", *args, "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert re.search(message, err[0]), err[0]


def test_out_of_limits_table_exits_2(tmp_path, capsys):
    """A joint table that passes 160° on joint 3 between 0.5 and 0.9 s, through the CLI."""
    f = tmp_path / "t.csv"
    f.write_text("t,q1_deg,q2_deg,q3_deg\n0,0,30,60\n0.5,0,30,150\n0.7,0,30,170\n0.9,0,30,150\n2,0,30,60\n")
    assert main(["run", "table-demo", "--set", f"reference.table_file={f}", "--set", "duration=1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "reference (table): joint 3 is outside its limits" in err[0], err
    import re

    first, worst, by = map(float, re.search(r"from t = ([\d.]+) \[s\]; furthest out at t = ([\d.]+) \[s\], "
                                             r"q3 = [\d.]+ \[deg\]: ([\d.]+) \[deg\]", err[0]).groups())
    assert 0.5 < first < 0.7 and 0.5 < worst < 0.9  # the spline passes 170° at 0.7 s
    assert by >= 10.0 - 1e-9


@pytest.mark.long
def test_run_and_compare_report_the_window(tmp_path, capsys):
    """--window in metrics.json (RMSE and max error recomputed here from result.npz) beside the
    whole run, in the printed line and in compare's Markdown table; meta.json has CPU time."""
    out = tmp_path / "run"
    assert main(["run", "chirp-demo", "--set", "duration=0.6", "--window", "0.2:0.5", "--out", str(out),
                 "--no-progress"]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert "(whole run); window 0.2–0.5 s:" in line and "CPU" in line
    m = json.loads((out / "metrics.json").read_text())
    with np.load(out / "result.npz") as f:
        t, e, qd = f["t"], f["q"] - f["q_d"], f["qd"]
    inside = (t >= 0.2 - 1e-9) & (t <= 0.5 + 1e-9)
    w = m["window"]
    assert w["samples"] == inside.sum() == 301 and w["requested_s"] == [0.2, 0.5]
    assert np.allclose(w["rmse_rad"], np.sqrt(np.mean(e[inside] ** 2, axis=0)), rtol=1e-12)
    assert np.allclose(w["max_abs_error_rad"], np.abs(e[inside]).max(axis=0), rtol=1e-12)
    assert np.allclose(m["rmse_rad"], np.sqrt(np.mean(e**2, axis=0)), rtol=1e-12)  # the whole run, beside it
    assert np.allclose(m["peak_speed_rad_s"], np.abs(qd).max(axis=0))
    assert m["velocity_limit_rad_s"] == [2.5, 2.5, 3.0]  # urdf/hydroarm.urdf
    meta = json.loads((out / "meta.json").read_text())
    assert meta["cpu_time_s"] > 0.0 and meta["wall_time_s"] > 0.0

    assert main(["report", str(out), "--window", "0.3:", "--out", str(tmp_path / "rep")]) == 0
    capsys.readouterr()
    rep = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert [m["window"]["requested_s"] for m in rep.values()] == [[0.3]]

    cmp_out = tmp_path / "cmp"
    assert main(["compare", "chirp-demo", "--set", "duration=0.4", "--window", "0.1:", "--controllers", "bsmc,afbsmc",
                 "--jobs", "1", "--out", str(cmp_out)]) == 0
    printed = capsys.readouterr().out
    md = (cmp_out / "metrics.md").read_text()
    for text in (printed, md):
        assert "RMSE all [deg] (run / win)" in text and "win: metrics.window, from 0.1 s, 300 samples" in text
        assert "above velocity limit q1, q2, q3 [%]" in text and "FLS 2 inputs clipped" in text
    rows = {}  # the first table's row of each controller
    for ln in md.splitlines():
        if ln.startswith("| bsmc") or ln.startswith("| afbsmc"):
            rows.setdefault(ln.split("|")[1].strip(), ln)
    allm = json.loads((cmp_out / "metrics.json").read_text())
    for name in ("bsmc", "afbsmc"):
        w = allm[name]["window"]
        cell = f"{np.degrees(allm[name]['rmse_overall_rad']):.3f} / {np.degrees(w['rmse_overall_rad']):.3f}"
        assert cell in rows[name], (cell, rows[name])
    assert allm["bsmc"]["fls2_input_clipped_fraction"] is None
    assert set(allm["afbsmc"]["fls2_input_clipped_fraction"]) == {"input1", "input2", "either"}
