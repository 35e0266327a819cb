"""Scenario validation: each error names the field and the bad value."""

from __future__ import annotations

import pytest

from hydroarm.errors import ScenarioError
from hydroarm.sim import load_scenario
from hydroarm.sim.scenario import builtin_scenarios


def test_builtin_loads_and_round_trips(tmp_path):
    sc = load_scenario("paper-sim-sine")
    assert sc.payload.masses == (5.0, 20.0, 5.0, 0.0) and sc.n_control == 20000 and sc.substeps == 10
    f = tmp_path / "s.toml"
    f.write_text(sc.to_toml())
    assert load_scenario(f) == sc
    assert "paper-sim-sine" in builtin_scenarios()


@pytest.mark.parametrize("overrides, message", [
    ({"dt_control": 1.5e-4}, "not a multiple of dt_plant"),
    ({"payload.masses": [5.0, -20.0, 5.0, 0.0]}, r"payload.masses\[1\]: must be >= 0"),
    ({"payload.times": [0.0, 10.0, 5.0, 15.0]}, "payload.times out of order"),
    ({"payload.times": [0.0, 5.0]}, "same non-zero length"),
    ({"payload.times": [0.0, 5.00005, 10.0, 15.0]}, "not on the control grid"),
    ({"duration": -1.0}, "duration: must be > 0"),
    ({"initial.q": [0.1, 0.2]}, r"initial.q: expected 3 values"),
    ({"reference.type": "spiral"}, "'spiral' is not one of"),
    ({"sensors.velocity": "radar"}, "sensors.velocity"),
    ({"controller.gainz": 1}, "unknown field controller.gainz"),
    ({"dt_plant": "fast"}, "dt_plant: expected a number, got 'fast'"),
    ({"reference.type": "task-printed", "reference.center": [0.6, 0.0, 0.9]}, "unreachable"),
])
def test_validation_errors_name_field_and_value(overrides, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario("paper-sim-sine", overrides=overrides)


def test_unknown_scenario_lists_builtins():
    with pytest.raises(ScenarioError, match="built-in scenarios: .*paper-sim-sine"):
        load_scenario("no-such-scenario")


def test_bad_toml_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("duration = = 3")
    with pytest.raises(ScenarioError, match="invalid TOML"):
        load_scenario(f)
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.toml")
