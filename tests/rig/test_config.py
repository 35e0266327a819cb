"""Rig TOML: the shipped configs, field-naming errors, the AO mapping, loopback only."""

import math

import numpy as np
import pytest

from hydroarm.errors import ScenarioError
from hydroarm.rig import builtin_rig_configs, load_rig_config
from hydroarm.rig.config import RigConfig, ValveChannel


def test_shipped_configs_load_and_round_trip(tmp_path):
    names = builtin_rig_configs()
    assert {"bench", "virtual", "sim"} <= set(names)
    for name in names:
        cfg = load_rig_config(name)
        path = tmp_path / f"{name}.toml"
        path.write_text(cfg.to_toml())
        assert load_rig_config(path) == cfg, name


def test_bench_is_the_papers_rig():
    cfg = load_rig_config("bench")
    n = cfg.nidaq
    assert cfg.kind == "nidaq" and cfg.rate_hz == 1000.0
    assert [e.counts_per_rev for e in n.encoders] == [20000] * 3  # E40H6-5000, X4
    assert [e.limit_angle_deg for e in n.encoders] == [120.0, 120.0, 10.0]  # zeroed at the mechanical limits
    # the controller's ±15 V onto the 6363's ±10 V, explicitly
    assert [v.to_ao(15.0) for v in n.valves] == pytest.approx([10.0] * 3)
    assert [v.to_ao(-15.0) for v in n.valves] == pytest.approx([-10.0] * 3)


def test_ao_mapping_scales_offsets_and_clamps():
    v = ValveChannel("ao0", scale=-0.5, offset_v=0.25, ao_min_v=-5.0, ao_max_v=4.0)
    assert v.to_ao(2.0) == pytest.approx(-0.75)
    assert v.to_ao(-100.0) == 4.0 and v.to_ao(100.0) == -5.0


@pytest.mark.parametrize("override, message", [
    ({"nidaq.valves": [{"channel": "ao0", "scale": 0.0}] * 3}, r"nidaq.valves\[0\]: scale: must be != 0"),
    ({"nidaq.valves": [{"channel": "ao0"}] * 2}, r"nidaq.valves: expected 3 values"),
    ({"nidaq.valves": [{"channel": "ao0", "ao_max_v": 12.0}] * 3}, r"nidaq.valves\[0\].ao_max_v: must be <= 10"),
    ({"nidaq.encoders": [{"counter": "ctr0", "direction": 2}] * 3}, r"direction: must be 1 or -1, got 2"),
    ({"nidaq.encoders": [{"counter": "ctr0", "decoding": "X3"}] * 3}, r"nidaq.encoders\[0\].decoding: 'X3'"),
    ({"nidaq.pressures": [{"channel": "ai0"}] * 2}, r"expected 0 or 6 channels, got 2"),
    ({"udp.host": "10.0.0.5"}, r"udp.host: .*loopback only.*'10.0.0.5'"),
    ({"rate_hz": -1.0}, r"rate_hz: must be > 0"),
    ({"safety.soft_lower_deg": [0.0, 200.0, 0.0]}, r"joint 2 soft_lower_deg = 200"),
    ({"kind": "serial"}, r"kind: 'serial' is not one of"),
    ({"nidaq.devise": "Dev2"}, r"unknown field nidaq.devise"),
])
def test_errors_name_field_and_value(override, message):
    with pytest.raises(ScenarioError, match=message):
        load_rig_config("bench", override)


def test_duplicate_channels_are_refused():
    with pytest.raises(ScenarioError, match="channel 'ctr0' is used twice"):
        load_rig_config("bench", {"nidaq.encoders": [{"counter": "ctr0"}] * 3})


def test_unknown_name_lists_the_shipped_ones():
    with pytest.raises(ScenarioError, match="shipped configs: .*bench"):
        load_rig_config("no-such-rig")


def test_defaults_are_consistent():
    cfg = RigConfig()
    assert math.isclose(cfg.period, 1e-3)
    scale, offset, lo, hi = cfg.nidaq.ao_map()
    assert np.allclose(scale, 10 / 15) and np.all(offset == 0) and np.all(lo == -10) and np.all(hi == 10)
