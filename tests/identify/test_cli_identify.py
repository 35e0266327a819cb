"""``hydroarm identify``: one line and exit 2 on bad input; a run writes the fitted machine and report."""

from __future__ import annotations

import json

import pytest
from hydroarm.actuators.hydraulics import load_hydraulics
from hydroarm.urdf import hydraulics_path

from hydroarm.cli import main
from hydroarm.sim.scenario import load_scenario
from hydroarm.sim.simulate import simulate


@pytest.fixture(scope="module")
def short_log(tmp_path_factory):
    sc = load_scenario("multisine-demo", {"duration": 0.6, "controller.name": "pid",
                                          "plant.joint3": {"flow_gain_scale": 1.2}})
    d = tmp_path_factory.mktemp("log")
    simulate(sc, progress=False).save(d)
    return d


@pytest.mark.parametrize("argv, needle", [
    (["--params", "joint4.flow_gain"], "unknown parameter 'joint4.flow_gain'"),
    (["--params", "flow_gain", "--bounds", "joint3.flow_gain=2"], "expected LO:HI"),
    (["--params", "flow_gain", "--bounds", "joint3.flow_gain=3:1"], "LOWER < UPPER"),
    (["--params", "flow_gain", "--bounds", "joint3.leakage=0:1"], "not fitted"),
    (["--params", "flow_gain", "--scale", "x=1"], "unknown signal"),
    (["--params", "flow_gain", "--signals", "q,tau"], "--signals"),
    (["--params", "flow_gain", "--segment", "5"], "--segment 5"),
    (["--params", "flow_gain", "--smooth", "4"], "--smooth"),
    (["--params", "flow_gain", "--dt-plant", "3e-4"], "does not divide"),
])
def test_bad_input_is_one_line_and_exit_2(short_log, argv, needle, capsys):
    assert main(["identify", str(short_log), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_missing_log_is_one_line(tmp_path, capsys):
    assert main(["identify", str(tmp_path / "nope"), "--params", "flow_gain"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a hydroarm result folder" in err[0]


def test_run_writes_the_fitted_machine(short_log, tmp_path, capsys):
    out = tmp_path / "fit"
    assert main(["identify", str(short_log), "--params", "joint3.flow_gain", "--segment", "0.1",
                 "--validate", str(short_log), "--out", str(out)]) == 0
    h = load_hydraulics(out / "fitted.hydraulics.toml")
    assert h.joint2 == load_hydraulics(hydraulics_path()).joint2  # what was not fitted is the nominal's
    assert h.joint3.flow_gain == pytest.approx(1.2 * 3.5e-8, rel=0.01)
    for name in ("identify.md", "identify.json", "validation.png"):
        assert (out / name).is_file()
    assert "plant.hydraulics=" in capsys.readouterr().out


@pytest.mark.long
def test_identifies_from_a_rig_log(tmp_path, capsys):
    """A log in the rig's format (the in-process SimRig: encoder counts, 16-bit pressure ADC, one
    sample of latency, velocity by filtered difference) on a plant with joint 3's valve × 1.2."""
    log = tmp_path / "rig"
    assert main(["rig", "run", "sim", "--scenario", "excitation", "--controller", "pid", "--duration", "2.5",
                 "--approach", "0.5", "--out", str(log), "--set", "plant.joint3.flow_gain_scale=1.2"]) == 0
    out = tmp_path / "fit"
    assert main(["identify", str(log), "--params", "joint3.flow_gain,joint1.flow_gain", "--out", str(out)]) == 0
    report = json.loads((out / "identify.json").read_text())
    ratio = {p["name"]: p["fitted"] / p["nominal"] for p in report["parameters"]}
    assert ratio["joint3.flow_gain"] == pytest.approx(1.2, rel=0.05)
    assert ratio["joint1.flow_gain"] == pytest.approx(1.0, rel=0.05)
