"""Study report: Wilson intervals against scipy, paired wins against a brute-force count, and a
worst case's rerun command reproducing the row's metrics."""

from __future__ import annotations

import json
import shlex

import numpy as np
import pytest

from hydroarm.cli import main
from hydroarm.study import load_table
from hydroarm.study.report import paired_wins, rerun_command, wilson

STUDY = """
name = "report"
scenarios = ["paper-sim-sine", "paper-sim-sawtooth"]
controllers = ["pid", "bsmc", "afbsmc"]
seed = 5
keep = "all"
[set]
duration = 0.3
"payload.times" = [0.0, 0.1]
"payload.masses" = [0.0, 10.0]
[success]
metric = "rmse_overall_deg"
threshold = 15.0
[report]
heatmaps = [["plant.flow_gain_scale", "payload.masses_2"]]
worst = 2
[[design]]
grid = { "plant.flow_gain_scale" = [0.7, 1.3], "payload.masses" = [[0.0, 10.0], [0.0, 35.0]] }
[[design]]
name = "unstable"
grid = { "integrator.method" = ["rk4"], dt_plant = [5e-3], dt_control = [5e-3] }
"""  # the second design diverges at once (RK4 far past the oil column's stability limit)


def test_wilson_matches_scipy(rng):
    from scipy.stats import binomtest

    for _ in range(50):
        n = int(rng.integers(1, 400))
        k = int(rng.integers(0, n + 1))
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert wilson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_paired_wins_brute_force(rng):
    ctrls = ["a", "b", "c"]
    rows = []
    for case in range(60):
        for c in ctrls:
            if rng.random() < 0.1:
                continue  # a run missing (not done yet)
            status = "diverged" if rng.random() < 0.2 else "completed"
            rows.append({"case_id": f"k{case}", "controller": c, "status": status,
                         "m": float(rng.integers(0, 5))})  # ties happen
    for a in ctrls:
        for b in ctrls:
            if a == b:
                continue
            wa = wb = t = 0
            for case in range(60):
                ra = [r for r in rows if r["case_id"] == f"k{case}" and r["controller"] == a]
                rb = [r for r in rows if r["case_id"] == f"k{case}" and r["controller"] == b]
                if not ra or not rb:
                    continue
                va = ra[0]["m"] if ra[0]["status"] == "completed" else np.inf
                vb = rb[0]["m"] if rb[0]["status"] == "completed" else np.inf
                wa, wb, t = wa + (va < vb), wb + (vb < va), t + (va == vb)
            assert paired_wins(rows, a, b, "m") == (wa, wb, t)


@pytest.mark.long
def test_report_and_rerun_command(tmp_path, monkeypatch):
    p = tmp_path / "s.toml"
    p.write_text(STUDY)
    out = tmp_path / "out"
    assert main(["study", "run", str(p), "--out", str(out), "--jobs", "2", "--no-progress", "--report"]) == 0
    rows = load_table(out)
    assert len(rows) == 2 * 5 * 3  # 2 scenarios × (4 grid cases + 1 unstable) × 3 controllers
    text = (out / "report.md").read_text()
    for section in ("## Success per controller", "## Paired win rates", "## Metric distributions",
                    "## Success against each parameter", "## Heat maps", "## Worst cases"):
        assert section in text
    for fig in ("win_rates.png", "distributions.png", "heatmap_1.png"):
        assert (out / "figures" / fig).stat().st_size > 5000
    # the diverged cases are each controller's worst
    assert text.count("diverged: t = ") >= 3
    # a worst-case command reruns the run exactly: same metrics as its row
    row = next(r for r in rows if r["status"] == "completed" and r["scenario"] == "paper-sim-sawtooth"
               and r["controller"] == "bsmc" and r["plant.flow_gain_scale"] == 1.3)
    cmd = rerun_command(row)
    assert cmd in text or row["run_id"] not in text  # listed ones appear verbatim
    argv = shlex.split(cmd)
    assert argv[:2] == ["hydroarm", "run"]
    monkeypatch.chdir(tmp_path)
    assert main(argv[1:] + ["--out", str(tmp_path / "rerun"), "--no-progress"]) == 0
    m = json.loads((tmp_path / "rerun" / "metrics.json").read_text())
    for j in range(3):
        assert m["rmse_deg"][j] == row[f"rmse_deg_{j + 1}"]
        assert m["rms_voltage_V"][j] == row[f"rms_voltage_V_{j + 1}"]
    # keep = "all": every run's folder, holding the same metrics
    kept = json.loads((out / "runs" / row["run_id"] / "metrics.json").read_text())
    assert kept["rmse_deg"] == m["rmse_deg"]
    assert main(["study", "report", str(tmp_path / "nothing")]) == 2
