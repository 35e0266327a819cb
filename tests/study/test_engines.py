"""Study engines: the local pool at 1 and 2 workers and a real local Ray cluster give the same
table; an interrupted study resumes without rerunning finished rows; a changed case reruns alone;
a diverging run is a row."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hydroarm.cli import main
from hydroarm.study import load_study, load_table, run_study

ROOT = Path(__file__).resolve().parents[2]

STUDY = """
name = "engines"
scenarios = ["paper-sim-sine"]
controllers = ["bsmc", "afbsmc"]
seed = 11
[set]
duration = 0.3
"payload.times" = [0.0, 0.15]
"payload.masses" = [0.0, 5.0]
[[design]]
name = "grid"
grid = {{ "plant.flow_gain_scale" = [0.8, 1.05, 1.3], "payload.masses" = [[0.0, 5.0], [5.0, 25.0], [0.0, 40.0]] }}
[[design]]
name = "lhs"
samples = {samples}
sampling = "latin-hypercube"
random."plant.bulk_modulus_scale" = {{ dist = "log-uniform", low = 0.5, high = 1.5 }}
random."payload.masses" = {{ dist = "uniform", low = 0.0, high = 40.0, size = 2 }}
random."sensors.angle_noise_rad" = {{ dist = "normal", mean = 1e-4, std = 4e-5, low = 0.0 }}
random.seed = {{ dist = "integers", low = 0, high = 999 }}
{extra}
"""

DIVERGING = """
[[design]]
name = "absurd"
grid = { "integrator.method" = ["rk4"], dt_plant = [5e-3], dt_control = [5e-3] }
"""  # RK4 at 5 ms is far past the oil column's stability limit: every controller diverges at once

TIMING = ("wall_s", "cpu_s", "worker_pid")


def write_study(tmp_path: Path, samples: int = 20, extra: str = "", name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text(STUDY.format(samples=samples, extra=extra))
    return p


def metric_table(rows):
    """The rows without the columns that depend on the machine (times, worker)."""
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def assert_same_tables(t1, t2):
    assert len(t1) == len(t2)
    for r1, r2 in zip(t1, t2, strict=True):
        assert r1.keys() == r2.keys()
        for k in r1:
            assert same(r1[k], r2[k]), (r1["run_id"], k, r1[k], r2[k])


@pytest.fixture(scope="module")
def ray_cluster():
    ray = pytest.importorskip("ray", reason="Ray is in the test extra; this test needs it installed")
    ray.init(address="local", num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1",
             object_store_memory=80 * 1024 * 1024, log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


@pytest.mark.long
def test_ray_gives_each_run_to_a_free_worker(ray_cluster):
    """One long run and many short ones on two workers: the worker busy with the long run must
    not be handed a share of the short ones meanwhile (a round-robin dispatch would give it half)."""
    from hydroarm.study.engine import ray_rows

    def task(i, duration):
        return {"run_id": f"r{i}", "scenario": "paper-sim-sine", "keep": "none", "keep_dir": None,
                "overrides": {"controller.name": "bsmc", "duration": duration, "integrator.method": "rk4"}}

    # the long run lasts about 3 s; the 16 short ones about 0.02 s each plus Ray's dispatch (tens of
    # milliseconds each on a loaded machine), so they all end well before it
    tasks = [task(0, 36.0)] + [task(i, 0.02) for i in range(1, 17)]
    warm = [("paper-sim-sine", {"controller.name": "bsmc"})]
    rows = dict(ray_rows(tasks, 2, warm))
    assert sorted(rows) == list(range(17)) and all(r["status"] == "completed" for r in rows.values())
    long_pid = rows[0]["worker_pid"]
    shorts_there = sum(rows[i]["worker_pid"] == long_pid for i in range(1, 17))
    # at most the short run queued before the long one began and one after it ended
    assert shorts_there <= 2, [(i, r["worker_pid"], round(r["wall_s"], 2)) for i, r in sorted(rows.items())]
    assert rows[0]["wall_s"] > sum(rows[i]["wall_s"] for i in range(1, 17))  # the premise: it is long


def test_grid_and_random_cases_are_paired_and_stable(tmp_path):
    p = write_study(tmp_path)
    study = load_study(p)
    assert len(study.cases) == 9 + 20
    assert len(list(study.runs())) == 2 * 29  # every controller on every case
    again = load_study(p)
    assert [c.case_id for c in again.cases] == [c.case_id for c in study.cases]
    assert [c.params for c in again.cases] == [c.params for c in study.cases]
    lhs = [c.params for c in study.cases if c.design == "lhs"]
    # Latin hypercube: each of 20 equal strata of each dimension holds exactly one draw
    import numpy as np

    u = np.log(np.array([c["plant.bulk_modulus_scale"] for c in lhs]) / 0.5) / np.log(1.5 / 0.5)
    assert sorted(np.floor(u * 20).astype(int).tolist()) == list(range(20))
    m2 = np.array([c["payload.masses"][1] for c in lhs]) / 40.0
    assert sorted(np.floor(m2 * 20).astype(int).tolist()) == list(range(20))
    assert all(c["sensors.angle_noise_rad"] >= 0.0 for c in lhs)
    assert all(isinstance(c["seed"], int) and 0 <= c["seed"] <= 999 for c in lhs)
    assert {c.seed for c in study.cases if c.design == "lhs"} == {c["seed"] for c in lhs}


@pytest.mark.long
def test_jobs_1_jobs_2_and_ray_give_identical_tables(tmp_path, ray_cluster):
    p = write_study(tmp_path)
    outs = {}
    for label, extra in (("j1", ["--jobs", "1"]), ("j2", ["--jobs", "2"]), ("ray", ["--engine", "ray"])):
        out = tmp_path / label
        assert main(["study", "run", str(p), "--out", str(out), "--no-progress", *extra]) == 0
        outs[label] = load_table(out)
    rows = outs["j1"]
    assert len(rows) == 58
    assert all(r["status"] == "completed" for r in rows), [r["message"] for r in rows if r["status"] != "completed"]
    for col in ("rmse_deg_1", "rmse_deg_3", "rmse_overall_deg", "max_abs_error_deg_2", "rms_voltage_V_1",
                "plant.flow_gain_scale", "payload.masses_2", "seed", "case_id", "controller"):
        assert col in rows[0], col
    assert_same_tables(metric_table(outs["j1"]), metric_table(outs["j2"]))
    assert_same_tables(metric_table(outs["j1"]), metric_table(outs["ray"]))
    # the runs really were spread over two worker processes
    assert len({r["worker_pid"] for r in outs["j2"]}) == 2
    assert len({r["worker_pid"] for r in outs["ray"]}) >= 2
    # the CSV says the same as the Parquet file
    import csv

    with (tmp_path / "j2" / "results.csv").open() as f:
        csv_rows = list(csv.DictReader(f))
    assert [r["run_id"] for r in csv_rows] == [r["run_id"] for r in rows]
    for rc, rp in zip(csv_rows, outs["j2"], strict=True):
        assert float(rc["rmse_overall_deg"]) == rp["rmse_overall_deg"]


def test_metrics_rows_match_a_direct_run(tmp_path):
    """A row's metrics are those of `hydroarm.simulate` on the case's scenario (independent path)."""
    import hydroarm

    p = write_study(tmp_path, samples=2)
    study = load_study(p)
    out = tmp_path / "out"
    outcome = run_study(study, out, jobs=1, progress=False)
    case = study.cases[4]
    row = next(r for r in outcome.rows if r["case_id"] == case.case_id and r["controller"] == "afbsmc")
    sc = hydroarm.load_scenario("paper-sim-sine", overrides={**case.overrides, "controller.name": "afbsmc"})
    m = hydroarm.simulate(sc, progress=False).metrics()
    for j in range(3):
        assert row[f"rmse_deg_{j + 1}"] == m["rmse_deg"][j]
        assert row[f"observer_error_rms_Nm_{j + 1}"] == m["observer_error_rms_Nm"][j]
    assert row["rmse_overall_deg"] == pytest.approx(math.degrees(m["rmse_overall_rad"]), rel=1e-12)
    assert row["payload.masses_2"] == case.params["payload.masses"][1]


def test_diverging_case_is_a_row_and_the_study_finishes(tmp_path, capsys):
    p = write_study(tmp_path, samples=1, extra=DIVERGING)
    p.write_text(p.read_text().replace('seed = 11\n', 'seed = 11\nkeep = "failed"\n', 1))
    out = tmp_path / "out"
    assert main(["study", "run", str(p), "--out", str(out), "--jobs", "2", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert err.count("diverged: paper-sim-sine [") == 2  # one line per failed run
    rows = load_table(out)
    absurd = [r for r in rows if r["design"] == "absurd"]
    assert len(absurd) == 2 and all(r["status"] == "diverged" for r in absurd)
    assert all("past the bound" in r["message"] for r in absurd)
    assert all(r["duration_s"] < 0.3 for r in absurd)  # metrics up to where it stopped
    others = [r for r in rows if r["design"] != "absurd"]
    assert len(others) == 2 * 10 and all(r["status"] == "completed" for r in others)
    # keep = "failed": the diverged runs' result folders, and only theirs
    kept = sorted(x.name for x in (out / "runs").iterdir())
    assert kept == sorted(r["run_id"] for r in absurd)
    assert (out / "runs" / kept[0] / "metrics.json").is_file()


def _rows_log(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "rows.jsonl").read_text().splitlines() if line.strip()]


SINGLE = """
[[design]]
name = "single"
grid = { "plant.bulk_modulus_scale" = [0.7] }
"""


@pytest.mark.long
def test_resume_after_sigint_and_a_changed_case_reruns_alone(tmp_path):
    p = write_study(tmp_path, samples=20, extra=SINGLE)
    n = 2 * 30
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "hydroarm.cli", "study", "run", str(p), "--out", str(out), "--jobs", "2"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:  # wait for some finished rows, then Ctrl-C
        if (out / "rows.jsonl").is_file() and len(_rows_log(out)) >= 8:
            break
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    assert re.search(r"engines:.* 0/60 ", err), err  # the bar, as plain lines off a terminal
    first = _rows_log(out)
    assert 8 <= len(first) < n
    partial = load_table(out)  # the table was written with every finished row
    assert {r["run_id"] for r in partial} == {r["run_id"] for r in first}

    # resume: only the missing runs are run, each exactly once
    outcome = run_study(load_study(p), out, jobs=2, progress=False)
    assert not outcome.interrupted
    assert outcome.skipped == len(first) and outcome.ran == n - len(first)
    log = _rows_log(out)
    assert len(log) == n and len({r["run_id"] for r in log}) == n
    assert log[:len(first)] == first  # finished rows untouched

    # change one case: its two runs run anew, nothing else
    before = load_study(p)
    p.write_text(p.read_text().replace("[0.7]", "[0.75]"))
    changed = load_study(p)
    gone = {c.case_id for c in before.cases} - {c.case_id for c in changed.cases}
    added = {c.case_id for c in changed.cases} - {c.case_id for c in before.cases}
    assert len(gone) == 1 and len(added) == 1
    outcome = run_study(changed, out, jobs=1, progress=False)
    assert outcome.ran == 2
    new = _rows_log(out)[n:]
    assert {r["run_id"].rsplit("-", 1)[0] for r in new} == added
    table = load_table(out)
    assert len(table) == n and not gone & {r["case_id"] for r in table}


def test_a_run_that_raises_is_an_error_row(tmp_path):
    """A gain only the controller rejects (K2 must be > 0) in one case: that case's row says so."""
    p = tmp_path / "s.toml"
    p.write_text("""
name = "raises"
scenarios = ["paper-sim-sine"]
controllers = ["bsmc"]
[set]
duration = 0.05
[[design]]
grid = { "controller.gains.K2" = [[40.0, 40.0, 40.0], [-5.0, 40.0, 40.0], [30.0, 20.0, 10.0]] }
""")
    outcome = run_study(load_study(p), tmp_path / "out", jobs=1, progress=False)
    assert [r["status"] for r in outcome.rows] == ["completed", "error", "completed"]
    assert "K2[0]" in outcome.rows[1]["message"] and "ParameterError" in outcome.rows[1]["message"]
    # an error is a finished row: not run again
    assert run_study(load_study(p), tmp_path / "out", jobs=1, progress=False).ran == 0


def test_a_ctrl_c_while_a_row_is_written_leaves_the_row_in_the_table(tmp_path, monkeypatch):
    """Ctrl-C right after a row reached rows.jsonl (during its fsync, say): the table still holds it."""
    from hydroarm.study import table

    p = tmp_path / "s.toml"
    p.write_text("""
name = "cut"
scenarios = ["paper-sim-sine"]
controllers = ["pid"]
[set]
duration = 0.05
[[design]]
grid = { seed = [1, 2, 3, 4, 5] }
""")
    real = table._Appender.append
    written = []

    def append_then_interrupt(self, row):
        real(self, row)
        written.append(row["run_id"])
        if len(written) == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(table._Appender, "append", append_then_interrupt)
    out = tmp_path / "out"
    outcome = run_study(load_study(p), out, jobs=1, progress=False)
    assert outcome.interrupted and outcome.ran == 3
    assert [r["run_id"] for r in _rows_log(out)] == written
    assert {r["run_id"] for r in load_table(out)} == set(written)
