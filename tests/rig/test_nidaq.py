"""NidaqRig against ``FakeNidaqmx``, a stand-in for the nidaqmx package at the library boundary
(no NI driver or hardware needed): channel setup calls as nidaqmx documents them, hardware- vs
software-timed, unit conversions, the safe command on close, and the one-line errors."""

import enum
import inspect
import math
import sys

import numpy as np
import pytest
from hydroarm.control import Reference

from hydroarm.errors import RigError
from hydroarm.rig import NidaqRig, load_rig_config, run_loop

from .fake_nidaqmx import MIRRORED, FakeNidaqmx
from .helpers import ConstantCommand


def _config(**over):
    return load_rig_config("bench", over)


@pytest.fixture
def fake(monkeypatch):
    f = FakeNidaqmx().install(monkeypatch)
    f.ticks = {"Dev1/ctr0": 0.0, "Dev1/ctr1": 0.0, "Dev1/ctr2": 0.0}
    return f


def test_fake_mirrors_the_documented_nidaqmx_signatures():
    import nidaqmx  # the real package: in the test extra, importable without NI's driver
    from nidaqmx.task import Timing
    from nidaqmx.task.collections import (
        AIChannelCollection,
        AOChannelCollection,
        CIChannelCollection,
    )

    real = {"Task.__init__": nidaqmx.Task.__init__, "Task.read": nidaqmx.Task.read, "Task.write": nidaqmx.Task.write,
            "AOChannelCollection.add_ao_voltage_chan": AOChannelCollection.add_ao_voltage_chan,
            "CIChannelCollection.add_ci_ang_encoder_chan": CIChannelCollection.add_ci_ang_encoder_chan,
            "AIChannelCollection.add_ai_voltage_chan": AIChannelCollection.add_ai_voltage_chan,
            "Timing.cfg_samp_clk_timing": Timing.cfg_samp_clk_timing}
    for name, fake_fn in MIRRORED.items():
        a, b = inspect.signature(real[name]).parameters, inspect.signature(fake_fn).parameters
        assert list(a) == list(b), name
        for p in a:
            ra, fb = a[p].default, b[p].default
            assert a[p].kind == b[p].kind, (name, p)
            if isinstance(ra, enum.Enum):
                assert (type(ra).__name__, ra.name, ra.value) == (type(fb).__name__, fb.name, fb.value), (name, p)
            elif ra is inspect.Parameter.empty or isinstance(ra, (int, float, str, bool, type(None))):
                assert ra == fb, (name, p)
    from nidaqmx import constants as C

    fake_constants = FakeNidaqmx().modules["nidaqmx.constants"]
    for enum_name, members in (("AngleUnits", ["TICKS"]), ("EncoderType", ["X_1", "X_2", "X_4"]),
                               ("AcquisitionType", ["HW_TIMED_SINGLE_POINT"]), ("VoltageUnits", ["VOLTS"]),
                               ("TerminalConfiguration", ["RSE", "NRSE", "DIFF", "PSEUDO_DIFF", "DEFAULT"])):
        for m in members:
            assert getattr(getattr(C, enum_name), m).value == getattr(getattr(fake_constants, enum_name), m).value


def test_hardware_timed_channel_setup(fake):
    rig = NidaqRig(_config())
    rig.open()
    try:
        assert rig.timing_mode == "hw-single-point" and rig.clock == "rig"
        ao = fake.calls_named("add_ao_voltage_chan")
        assert [(t, p["physical_channel"], p["name_to_assign_to_channel"], p["min_val"], p["max_val"], p["units"].name)
                for t, p in ao] == [("hydroarm-valves", f"Dev1/ao{j}", f"valve{j + 1}", -10.0, 10.0, "VOLTS")
                                    for j in range(3)]
        ci = fake.calls_named("add_ci_ang_encoder_chan")
        assert [t for t, _ in ci] == ["hydroarm-encoder1", "hydroarm-encoder2", "hydroarm-encoder3"]  # a task each
        for j, (_, p) in enumerate(ci):
            assert p["counter"] == f"Dev1/ctr{j}" and p["decoding_type"].name == "X_4" and p["zidx_enable"] is False
            assert p["units"].name == "TICKS" and p["pulses_per_rev"] == 5000 and p["initial_angle"] == 0.0
        timing = dict((t, p) for t, p in fake.calls_named("cfg_samp_clk_timing"))
        assert timing["hydroarm-valves"]["rate"] == 1000.0 and timing["hydroarm-valves"]["source"] == ""
        for j in (1, 2, 3):
            p = timing[f"hydroarm-encoder{j}"]
            assert p["source"] == "/Dev1/ao/SampleClock" and p["sample_mode"].name == "HW_TIMED_SINGLE_POINT"
        assert timing["hydroarm-valves"]["sample_mode"].name == "HW_TIMED_SINGLE_POINT"
        order = fake.order()
        starts = [t for t, name in order if name == "start"]
        assert starts == ["hydroarm-encoder1", "hydroarm-encoder2", "hydroarm-encoder3", "hydroarm-valves"]
        # the AO task holds the safe value before its clock starts
        first_write = next(i for i, c in enumerate(order) if c == ("hydroarm-valves", "write"))
        assert first_write < order.index(("hydroarm-valves", "start"))
        assert fake.calls_named("write")[0][1]["auto_start"] is False and fake.ao_writes[0][1] == [0.0, 0.0, 0.0]
        assert not fake.calls_named("add_ai_voltage_chan")  # the paper's bench has no pressure sensors
    finally:
        rig.close()


def test_software_timing_when_the_device_refuses_hardware_timing(monkeypatch):
    fake = FakeNidaqmx(supports_hwtsp=False).install(monkeypatch)
    fake.ticks = dict.fromkeys(("Dev1/ctr0", "Dev1/ctr1", "Dev1/ctr2"), 0.0)
    rig = NidaqRig(_config())
    with rig:
        assert rig.timing_mode == "software" and rig.clock == "wall"
        assert "hardware timing refused (-200077)" in rig.stats()["timing_fallback"]
        live = [t for t in fake.tasks if not t.closed]
        assert not any(t.hw_timed for t in live) and all(t.running for t in live)  # on-demand tasks
    with pytest.raises(RigError, match="hardware-timed single point refused by Dev1"):
        NidaqRig(_config(**{"nidaq.timing": "hw-single-point"})).open()


def test_counts_to_radians_and_pressures(fake):
    pressures = [{"channel": f"ai{i}", "terminal": "RSE", "bar_per_volt": 25.0, "offset_bar": -1.0} for i in range(6)]
    cfg = _config(**{"nidaq.pressures": pressures,
                     "nidaq.encoders": [{"counter": "ctr0", "limit_angle_deg": 120.0},
                                        {"counter": "ctr1", "limit_angle_deg": 120.0, "direction": -1},
                                        {"counter": "ctr2", "limit_angle_deg": 10.0, "pulses_per_rev": 2500}]})
    fake.volts = {f"Dev1/ai{i}": 2.0 + i for i in range(6)}
    rig = NidaqRig(cfg)
    with rig:
        ai = fake.calls_named("add_ai_voltage_chan")
        assert [(p["physical_channel"], p["terminal_config"].name, p["min_val"], p["max_val"]) for _, p in ai] == \
            [(f"Dev1/ai{i}", "RSE", 0.0, 10.0) for i in range(6)]
        # zeroed at the mechanical limits: a quarter turn back from each limit
        fake.ticks = {"Dev1/ctr0": -5000.0, "Dev1/ctr1": 5000.0, "Dev1/ctr2": 2500.0}
        m = rig.read()
        assert np.allclose(np.degrees(m.q), [30.0, 30.0, 100.0])
        assert np.allclose(m.p, [(25.0 * (2.0 + i) - 1.0) * 1e5 for i in range(6)])
        assert m.t == 0.0 and not m.qd_measured and rig.fresh
        fake.ticks["Dev1/ctr0"] = -5000.0 + 20000.0 / 360.0  # one more degree (to the count)
        m = rig.read()
        assert m.t == pytest.approx(1e-3)  # the sample clock's time
        assert math.degrees(m.q[0]) == pytest.approx(31.0, abs=0.02)


def test_controller_volts_to_ao_volts_with_clamping(fake):
    valves = [{"channel": "ao0"}, {"channel": "ao1", "scale": -0.5, "offset_v": 0.1},
              {"channel": "ao2", "ao_min_v": -5.0, "ao_max_v": 5.0}]
    rig = NidaqRig(_config(**{"nidaq.valves": valves}))
    with rig:
        rig.write([15.0, 4.0, 9.0])
        rig.write([-30.0, -40.0, -9.0])
        writes = [w for _, w, _ in fake.ao_writes]
        assert np.allclose(writes[-2], [10.0, 0.1 - 2.0, 5.0])  # 15 V → 10 V; scale/offset; clamp at 5 V
        assert np.allclose(writes[-1], [-10.0, 10.0, -5.0])  # clamped to each channel's range
        assert np.allclose(rig.safe_ao, [0.0, 0.1, 0.0])
        ao_chans = {p["physical_channel"]: (p["min_val"], p["max_val"])
                    for _, p in fake.calls_named("add_ao_voltage_chan")}
        assert ao_chans["Dev1/ao2"] == (-5.0, 5.0)


def test_close_writes_the_safe_command(fake):
    rig = NidaqRig(_config(**{"nidaq.valves": [{"channel": "ao0", "offset_v": 0.05}, {"channel": "ao1"},
                                               {"channel": "ao2"}]}))
    rig.open()
    rig.write([3.0, -2.0, 1.0])
    n_before = len(fake.calls)
    rig.close()
    after = fake.calls[n_before:]
    writes = [(t, p["data"]) for t, name, p in after if name == "write"]
    assert writes[0] == ("hydroarm-valves", [0.05, 0.0, 0.0])  # the running AO task gets the safe value ...
    assert writes[-1] == ("hydroarm-safe", [0.05, 0.0, 0.0])  # ... and an on-demand task writes it last
    names = [(t, n) for t, n, _ in after]
    # in hardware timing one more clock edge passes (a read) before the tasks stop, so it is output
    assert names.index(("hydroarm-encoder1", "read")) < names.index(("hydroarm-valves", "stop"))
    assert all(t.closed for t in fake.tasks) and rig.safe and not rig.is_open


def test_missing_package_is_one_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "nidaqmx", None)  # import nidaqmx raises ImportError
    with pytest.raises(RigError, match=r"NidaqRig needs the nidaqmx package .*pip install 'hydroarm\[nidaq\]'"):
        NidaqRig(_config()).open()


def test_missing_driver_is_one_clear_error(monkeypatch):
    FakeNidaqmx(driver=False).install(monkeypatch)
    with pytest.raises(RigError, match=r"the NI-DAQmx driver is not installed \(the nidaqmx package is\)"):
        NidaqRig(_config()).open()


def test_unknown_device_lists_the_devices(monkeypatch):
    FakeNidaqmx(devices=("PXI1Slot2", "Dev3")).install(monkeypatch)
    with pytest.raises(RigError, match=r"device 'Dev1' not found; devices: PXI1Slot2, Dev3"):
        NidaqRig(_config()).open()


def test_late_reads_are_counted_other_errors_raise(fake):
    rig = NidaqRig(_config())
    with rig:
        m0 = rig.read()
        fake.read_error = -209802  # missed a sample clock
        assert rig.read() is m0 and not rig.fresh and rig.stats()["late_reads"] == 1
        fake.read_error = -200279
        with pytest.raises(RigError, match="NI-DAQmx read failed"):
            rig.read()


def test_the_loop_runs_on_the_rig_clock(fake):
    rig = NidaqRig(_config())
    rep = run_loop(rig, ConstantCommand(1e-3, [1.5, 0.0, -1.5]), Reference.hold(np.radians([120.0, 120.0, 10.0])),
                   samples=50)
    assert rep.completed and rep.clock == "rig" and rep.samples == 50
    sent = [w for t, w, _ in fake.ao_writes if t == "hydroarm-valves"]
    assert sent[0] == [0.0, 0.0, 0.0]  # the safe value, before the AO clock starts
    assert all(np.allclose(w, [1.0, 0.0, -1.0]) for w in sent[1:51])  # ±1.5 V × 10/15, each period
    assert sent[51:] == [[0.0, 0.0, 0.0]] * 2 and len(sent) == 53  # then 0 V: at the stop, and on close
