"""Preset files (what a tune writes) in Gains, make_controller, scenarios and the CLI; tune-file
validation errors naming the field; ``hydroarm tune --help`` and its one-line errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hydroarm.control import Gains

from hydroarm.cli import main
from hydroarm.errors import ParameterError, ScenarioError

PRESET = """
base = "hydroarm"
controller = "bsmc"
source = "a note"
[gains]
K2 = [420.0, 380.0, 510.0]
eta2 = [2.0e4, 1.5e4, 3.0e5]
alpha = 12.5
"""


def test_preset_file_is_its_base_with_the_gains_over_it(tmp_path):
    p = tmp_path / "p.toml"
    p.write_text(PRESET)
    g = Gains.preset(str(p))
    want = Gains.preset("hydroarm", {"K2": [420.0, 380.0, 510.0], "eta2": [2.0e4, 1.5e4, 3.0e5], "alpha": 12.5})
    assert g == want
    assert Gains.preset(str(p), {"alpha": 3.0}) == dataclasses.replace(want, alpha=3.0)
    (tmp_path / "bad.toml").write_text('base = "hydroarm"\n[gains]\nK2 = -1.0\n')
    with pytest.raises(ParameterError, match="bad.toml.*K2"):
        Gains.preset(str(tmp_path / "bad.toml"))
    (tmp_path / "base.toml").write_text('base = "nope"\n')
    with pytest.raises(ParameterError, match="base = 'nope'"):
        Gains.preset(str(tmp_path / "base.toml"))
    with pytest.raises(ParameterError, match="does not exist"):
        Gains.preset(str(tmp_path / "missing.toml"))


def test_scenario_names_a_preset_file_next_to_it_and_runs_as_with_the_gains(tmp_path, monkeypatch):
    from hydroarm.sim import load_scenario, simulate

    (tmp_path / "mine.toml").write_text(PRESET)
    sc_text = (Path(__file__).resolve().parents[2] / "hydroarm/scenarios/paper-sim-sine.toml").read_text()
    sc_text = sc_text.replace('preset = "hydroarm"', 'preset = "mine.toml"')
    (tmp_path / "scen.toml").write_text(sc_text)
    monkeypatch.chdir(Path(__file__).parent)  # not the scenario's folder: found next to the scenario
    short = {"duration": 0.05, "controller.name": "bsmc", "initial.start": "reference"}
    sc = load_scenario(tmp_path / "scen.toml", overrides=short)
    assert sc.controller.preset == str((tmp_path / "mine.toml").resolve())
    by_file = simulate(sc, progress=False)
    by_gains = simulate(load_scenario("paper-sim-sine", overrides={
        **short, "controller.gains.K2": [420.0, 380.0, 510.0], "controller.gains.eta2": [2.0e4, 1.5e4, 3.0e5],
        "controller.gains.alpha": 12.5}), progress=False)
    np.testing.assert_array_equal(by_file.u, by_gains.u)
    hydroarm_preset = simulate(load_scenario("paper-sim-sine", overrides=short), progress=False)
    assert not np.array_equal(by_file.u, hydroarm_preset.u)  # the file's gains were used
    with pytest.raises(ScenarioError, match="controller.preset: 'nowhere.toml' is not a file"):
        load_scenario("paper-sim-sine", overrides={"controller.preset": "nowhere.toml"})


def test_cli_run_with_a_missing_preset_file_is_one_line(capsys):
    assert main(["run", "paper-sim-sine", "--set", "controller.preset=nowhere.toml"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controller.preset" in err[0]


def test_tune_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["tune", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for word in ("[objective]", "[gains.K2]", "optuna.db", "best.toml", "--engine", "--trials", "[verify]"):
        assert word in out


STUDY = """
name = "s"
scenarios = ["paper-sim-sine"]
controllers = ["afbsmc"]
[set]
duration = 0.2
"""


@pytest.mark.parametrize("gains, message", [
    ('[gains.K9]\nlow = 1.0\nhigh = 2.0', "gains.K9: unknown gain 'K9'"),
    ('[gains.K2]\nlow = 5.0\nhigh = 2.0', "gains.K2: high must be > low"),
    ('[gains.K2]\nlow = 0.0\nhigh = 2.0\nlog = true', "gains.K2.low: log = true needs low > 0"),
    ('[gains.lambda]\nlow = 20.0\nhigh = 80.0', "gains.lambda: lambda of preset 'hydroarm' is [60.0, 60.0, 50.0]"),
    ('[gains.alpha]\nlow = 1.0\nhigh = 9.0\nper_joint = true', "gains.alpha: alpha is one number"),
    ('[gains.K2]\nlow = 1.0\nhigh = 9.0\njoints = [0, 4]', "gains.K2.joints"),
    ('[gains.K2]\nlow = -5.0\nhigh = 9.0', "gains.K2: bound -5 gives an invalid gain"),
    ('[gains.cross_term]\nchoices = ["corrected", "sideways"]', "gains.cross_term.choices"),
    ('', "gains: name at least one gain"),
])
def test_bad_tune_file_is_one_line_naming_the_field(tmp_path, capsys, gains, message):
    pytest.importorskip("optuna", reason="hydroarm tune needs Optuna (the tune/test extras)")
    (tmp_path / "s.toml").write_text(STUDY)
    p = tmp_path / "t.toml"
    p.write_text(f'name = "t"\ncontroller = "afbsmc"\nstudy = "s.toml"\n{gains}\n')
    assert main(["tune", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_unstable_inner_loop_is_pruned_without_a_run(tmp_path, capsys):
    pytest.importorskip("optuna", reason="hydroarm tune needs Optuna (the tune/test extras)")
    from hydroarm.control import inner_loop_spectral_radius

    # K2 dt >= 2 at dt = 1 ms: every draw is unstable sampled (Jury), so no case is simulated
    assert inner_loop_spectral_radius(2100.0, 2e4, 1e-3, 1e4, 40.0) > 1.0
    (tmp_path / "s.toml").write_text(STUDY)
    p = tmp_path / "t.toml"
    p.write_text('name = "t"\ncontroller = "afbsmc"\nstudy = "s.toml"\ntrials = 3\nenqueue_base = false\n'
                 '[gains.K2]\nlow = 2100.0\nhigh = 5000.0\n')
    assert main(["tune", str(p), "--out", str(tmp_path / "o"), "--jobs", "1"]) == 1
    captured = capsys.readouterr()
    assert captured.out.count("inner loop unstable sampled") == 3
    assert "no trial completed" in captured.err
    hist = (tmp_path / "o" / "history.csv").read_text().splitlines()
    assert len(hist) == 4 and all(",pruned," in line for line in hist[1:])
