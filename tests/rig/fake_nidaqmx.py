"""``FakeNidaqmx``: a stand-in for the ``nidaqmx`` package at the library boundary, for NidaqRig
tests on machines without NI hardware or driver.

It builds module objects named ``nidaqmx``, ``nidaqmx.constants``, ``nidaqmx.errors`` and
``nidaqmx.system`` for ``sys.modules``. The methods NidaqRig calls have nidaqmx 1.x's documented
signatures (parameter names and defaults copied from the package; a test compares them with the
real package when it is installed) and record each call with its arguments bound to that
signature. Counter ticks and AI voltages are set by the test; the device can refuse
hardware-timed single point, or the driver can be missing.
"""

from __future__ import annotations

import enum
import inspect
import sys
import types


class AcquisitionType(enum.Enum):
    FINITE = 10178
    CONTINUOUS = 10123
    HW_TIMED_SINGLE_POINT = 12522


class AngleUnits(enum.Enum):
    DEGREES = 10146
    RADIANS = 10273
    FROM_CUSTOM_SCALE = 10065
    TICKS = 10304


class EncoderType(enum.Enum):
    X_1 = 10090
    X_2 = 10091
    X_4 = 10092
    TWO_PULSE_COUNTING = 10313


class EncoderZIndexPhase(enum.Enum):
    AHIGH_BHIGH = 10040
    AHIGH_BLOW = 10041
    ALOW_BHIGH = 10042
    ALOW_BLOW = 10043


class TerminalConfiguration(enum.Enum):
    RSE = 10083
    NRSE = 10078
    DIFF = 10106
    PSEUDO_DIFF = 12529
    DEFAULT = -1


class VoltageUnits(enum.Enum):
    VOLTS = 10348
    FROM_CUSTOM_SCALE = 10065
    FROM_TEDS = 12516


class Edge(enum.Enum):
    RISING = 10280
    FALLING = 10171


NUM_SAMPLES_UNSET = -1
AUTO_START_UNSET = object()


class Error(Exception):
    pass


class DaqNotFoundError(Error):
    pass


class DaqNotSupportedError(Error):
    pass


class DaqError(Error):
    def __init__(self, message, error_code, task_name=""):
        super().__init__(message)
        self.error_code = error_code
        self.task_name = task_name


def _record(fake, task, name, fn, args, kwargs):
    bound = inspect.signature(fn).bind(None, *args, **kwargs)
    bound.apply_defaults()
    params = dict(bound.arguments)
    params.pop("self")
    fake.calls.append((task.name, name, params))
    return params


class _Channel:
    def __init__(self, physical):
        self.physical = physical
        self.ci_encoder_a_input_term = ""
        self.ci_encoder_b_input_term = ""


class _AOChannels:
    def __init__(self, task):
        self._task = task

    def add_ao_voltage_chan(self, physical_channel, name_to_assign_to_channel="", min_val=-10.0, max_val=10.0,
                            units=VoltageUnits.VOLTS, custom_scale_name=""):
        _record(self._task.fake, self._task, "add_ao_voltage_chan", _AOChannels.add_ao_voltage_chan,
                (physical_channel, name_to_assign_to_channel, min_val, max_val, units, custom_scale_name), {})
        self._task.channels.append(_Channel(physical_channel))
        return self._task.channels[-1]


class _CIChannels:
    def __init__(self, task):
        self._task = task

    def add_ci_ang_encoder_chan(self, counter, name_to_assign_to_channel="", decoding_type=EncoderType.X_4,
                                zidx_enable=False, zidx_val=0, zidx_phase=EncoderZIndexPhase.AHIGH_BHIGH,
                                units=AngleUnits.DEGREES, pulses_per_rev=24, initial_angle=0.0, custom_scale_name=""):
        _record(self._task.fake, self._task, "add_ci_ang_encoder_chan", _CIChannels.add_ci_ang_encoder_chan,
                (counter, name_to_assign_to_channel, decoding_type, zidx_enable, zidx_val, zidx_phase, units,
                 pulses_per_rev, initial_angle, custom_scale_name), {})
        if self._task.channels:
            raise DaqError("a task can contain only one counter input channel", -200147, self._task.name)
        self._task.channels.append(_Channel(counter))
        return self._task.channels[-1]


class _AIChannels:
    def __init__(self, task):
        self._task = task

    def add_ai_voltage_chan(self, physical_channel, name_to_assign_to_channel="",
                            terminal_config=TerminalConfiguration.DEFAULT, min_val=-5.0, max_val=5.0,
                            units=VoltageUnits.VOLTS, custom_scale_name=""):
        _record(self._task.fake, self._task, "add_ai_voltage_chan", _AIChannels.add_ai_voltage_chan,
                (physical_channel, name_to_assign_to_channel, terminal_config, min_val, max_val, units,
                 custom_scale_name), {})
        self._task.channels.append(_Channel(physical_channel))
        return self._task.channels[-1]


class _Timing:
    def __init__(self, task):
        self._task = task

    def cfg_samp_clk_timing(self, rate, source="", active_edge=Edge.RISING, sample_mode=AcquisitionType.FINITE,
                            samps_per_chan=1000):
        params = _record(self._task.fake, self._task, "cfg_samp_clk_timing", _Timing.cfg_samp_clk_timing,
                         (rate, source, active_edge, sample_mode, samps_per_chan), {})
        if params["sample_mode"] is AcquisitionType.HW_TIMED_SINGLE_POINT and not self._task.fake.supports_hwtsp:
            raise DaqError("Requested value is not a supported value for this property.", -200077, self._task.name)
        self._task.hw_timed = params["sample_mode"] is AcquisitionType.HW_TIMED_SINGLE_POINT


class Task:
    """nidaqmx.Task with the parts NidaqRig uses."""

    def __init__(self, new_task_name="", *, grpc_options=None):
        self.fake = FakeNidaqmx.current
        self.name = new_task_name
        self.channels = []
        self.hw_timed = False
        self.running = False
        self.closed = False
        self.ao_channels = _AOChannels(self)
        self.ci_channels = _CIChannels(self)
        self.ai_channels = _AIChannels(self)
        self.timing = _Timing(self)
        self.fake.tasks.append(self)

    def start(self):
        self.fake.calls.append((self.name, "start", {}))
        self.running = True

    def stop(self):
        self.fake.calls.append((self.name, "stop", {}))
        self.running = False

    def close(self):
        self.fake.calls.append((self.name, "close", {}))
        self.closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def read(self, number_of_samples_per_channel=NUM_SAMPLES_UNSET, timeout=10.0):
        _record(self.fake, self, "read", Task.read, (number_of_samples_per_channel, timeout), {})
        fake = self.fake
        if fake.read_error is not None:
            code, fake.read_error = fake.read_error, None
            raise DaqError("read failed", code, self.name)
        if self.channels and self.channels[0].physical.split("/")[-1].startswith("ctr"):
            return float(fake.ticks[self.channels[0].physical])
        return [fake.volts[c.physical] for c in self.channels]

    def write(self, data, auto_start=AUTO_START_UNSET, timeout=10.0):
        params = _record(self.fake, self, "write", Task.write, (data, auto_start, timeout), {})
        self.fake.ao_writes.append((self.name, list(params["data"]), self.running))
        return len(self.channels)


class FakeNidaqmx:
    """Installs itself as ``nidaqmx`` in ``sys.modules`` (use :meth:`install` with monkeypatch)."""

    current: FakeNidaqmx | None = None

    def __init__(self, devices=("Dev1",), supports_hwtsp=True, driver=True):
        self.devices = list(devices)
        self.supports_hwtsp = supports_hwtsp
        self.driver = driver
        self.calls: list[tuple[str, str, dict]] = []
        self.tasks: list[Task] = []
        self.ao_writes: list[tuple[str, list, bool]] = []
        self.ticks: dict[str, float] = {}
        self.volts: dict[str, float] = {}
        self.read_error: int | None = None
        self.modules = self._build()

    def _build(self) -> dict[str, types.ModuleType]:
        fake = self
        root = types.ModuleType("nidaqmx")
        constants = types.ModuleType("nidaqmx.constants")
        for e in (AcquisitionType, AngleUnits, EncoderType, EncoderZIndexPhase, TerminalConfiguration, VoltageUnits,
                  Edge):
            setattr(constants, e.__name__, e)
        errors = types.ModuleType("nidaqmx.errors")
        for e in (Error, DaqNotFoundError, DaqNotSupportedError, DaqError):
            setattr(errors, e.__name__, e)
        system = types.ModuleType("nidaqmx.system")

        class _Devices:
            @property
            def device_names(self):
                return list(fake.devices)

        class System:
            @staticmethod
            def local():
                return System()

            @property
            def driver_version(self):
                if not fake.driver:
                    raise DaqNotFoundError("Could not find an installation of NI-DAQmx.")
                return (2025, 3, 0)

            @property
            def devices(self):
                return _Devices()

        system.System = System
        root.Task = Task
        root.constants, root.errors, root.system = constants, errors, system
        return {"nidaqmx": root, "nidaqmx.constants": constants, "nidaqmx.errors": errors, "nidaqmx.system": system}

    def install(self, monkeypatch) -> FakeNidaqmx:
        FakeNidaqmx.current = self
        for name, mod in self.modules.items():
            monkeypatch.setitem(sys.modules, name, mod)
        return self

    # ---- what the tests look at -----------------------------------------------------------------
    def calls_named(self, method: str) -> list[tuple[str, dict]]:
        return [(task, params) for task, name, params in self.calls if name == method]

    def order(self) -> list[tuple[str, str]]:
        return [(task, name) for task, name, _ in self.calls]


#: the methods whose signatures mirror nidaqmx's (checked against the real package when installed)
MIRRORED = {
    "Task.__init__": Task.__init__,
    "Task.read": Task.read,
    "Task.write": Task.write,
    "AOChannelCollection.add_ao_voltage_chan": _AOChannels.add_ao_voltage_chan,
    "CIChannelCollection.add_ci_ang_encoder_chan": _CIChannels.add_ci_ang_encoder_chan,
    "AIChannelCollection.add_ai_voltage_chan": _AIChannels.add_ai_voltage_chan,
    "Timing.cfg_samp_clk_timing": _Timing.cfg_samp_clk_timing,
}
