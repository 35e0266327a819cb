"""``NidaqRig``: the paper's bench (Sec. 5) — NI PCIe-6363, three SVA-R-1 servo-valve amplifiers,
three E40H6-5000 encoders, optional pressure transducers — through the ``nidaqmx`` package.

``nidaqmx`` is an optional extra (``pip install 'hydroarm[nidaq]'``), imported in :meth:`open`
only; a missing package or a missing NI-DAQmx driver is one :class:`~hydroarm.errors.RigError`
line saying what to install. The channels come from a rig TOML's ``[nidaq]`` section
(:class:`~hydroarm.rig.config.NidaqSection`):

- one AO task ``hydroarm-valves`` with ``ao_channels.add_ao_voltage_chan(f"{dev}/aoN",
  min_val=ao_min_v, max_val=ao_max_v, units=VoltageUnits.VOLTS)`` per valve; a command ``u`` [V]
  is written as ``clip(offset_v + scale · u, ao_min_v, ao_max_v)`` (the ±15 V controller range on
  the ±10 V outputs);
- one CI task per encoder (a task holds one counter-input channel) with
  ``ci_channels.add_ci_ang_encoder_chan(f"{dev}/ctrN", decoding_type=EncoderType.X_4,
  zidx_enable=False, units=AngleUnits.TICKS, pulses_per_rev=5000, initial_angle=0.0)``; the
  counts are turned into angles here (:class:`~hydroarm.rig.encoder.EncoderScale`: counter zeroed
  at the mechanical limit, ``limit_angle_deg``, ``direction``);
- with six pressure channels, one AI task with ``ai_channels.add_ai_voltage_chan(f"{dev}/aiN",
  terminal_config=…, min_val, max_val, units=VoltageUnits.VOLTS)``; without, every chamber reads
  ``unsensed_pressure_bar``.

**Timing.** ``timing = "hw-single-point"``: the AO task runs on the device's sample clock at the
loop rate with ``timing.cfg_samp_clk_timing(rate, sample_mode=AcquisitionType.HW_TIMED_SINGLE_POINT)``
and the input tasks on the same clock (``source=f"/{dev}/ao/SampleClock"``); inputs are started
first, the AO task last (after writing the safe value). Each ``read()`` then blocks until the
next clock edge (the nidaqmx package has no ``wait_for_next_sample_clock``; in this mode the read
itself waits), so the rig paces the loop (``clock = "rig"``) and a command written in period k is
output at the edge that starts period k+1; late reads and writes (DAQmx errors −209802, −209801)
are counted, not fatal. ``"software"``: on-demand tasks (no timing call), the loop paces itself
on the wall clock (``clock = "wall"``). ``"auto"`` (default) tries hardware timing and falls back
to software timing if the device or driver refuses it; :meth:`stats` says which is used and why.

:meth:`close` writes the safe AO values, lets one more clock edge pass in hardware-timed mode so
they are output, stops and clears the tasks, and writes the safe values once more from an
on-demand task (the outputs then hold them).
"""

from __future__ import annotations

import math
import time

import numpy as np

from hydroarm.control.interface import Measurement
from hydroarm.errors import RigError
from hydroarm.rig.base import Rig
from hydroarm.rig.encoder import EncoderScale
from hydroarm.rig.velocity import VelocityEstimator

__all__ = ["NidaqRig", "import_nidaqmx"]

LATE_READ = -209802  # WAIT_FOR_NEXT_SAMP_CLK_DETECTED_MISSED_SAMP_CLK
LATE_WRITE = -209801  # WRITE_NOT_COMPLETE_BEFORE_SAMP_CLK
_LATE = (LATE_READ, LATE_WRITE)


def import_nidaqmx():
    """The ``nidaqmx`` module, with the NI-DAQmx driver present; else one RigError line."""
    try:
        import nidaqmx
        import nidaqmx.constants
        import nidaqmx.errors
        import nidaqmx.system
    except ImportError as exc:
        raise RigError(f"NidaqRig needs the nidaqmx package ({exc.name or exc}): "
                       "pip install 'hydroarm[nidaq]'") from None
    errors = nidaqmx.errors
    try:
        _ = nidaqmx.system.System.local().driver_version  # raises if the driver is missing
    except errors.DaqNotFoundError:
        raise RigError("the NI-DAQmx driver is not installed (the nidaqmx package is): install NI-DAQmx "
                       "(e.g. `python -m nidaqmx installdriver`)") from None
    except errors.DaqNotSupportedError:
        raise RigError("NI-DAQmx is not supported on this platform") from None
    return nidaqmx


class NidaqRig(Rig):
    """The bench of a rig TOML with ``kind = "nidaq"`` (see the module docstring)."""

    name = "nidaq"
    clock = "wall"

    def __init__(self, config) -> None:
        super().__init__()
        self.config = config
        self.section = config.nidaq
        self.rate_hz = config.rate_hz
        n = self.section
        self.encoders = EncoderScale(tuple(e.counts_per_rev for e in n.encoders),
                                     tuple(e.direction for e in n.encoders),
                                     tuple(math.radians(e.limit_angle_deg) for e in n.encoders))
        self._ao_scale, self._ao_offset, self._ao_lo, self._ao_hi = n.ao_map()
        self.safe_ao = self.ao_volts(np.zeros(3))
        self.timing_mode = None
        self.fallback_reason = None
        self._tasks = []
        self.ao = None
        self.ci = []
        self.ai = None
        self.late_reads = 0
        self.late_writes = 0

    # ---- conversions (pure, tested without hardware) ------------------------------------------
    def ao_volts(self, u) -> np.ndarray:
        """AO volts for controller commands ``u`` [V]: offset + scale · u, clamped per channel."""
        return np.clip(self._ao_offset + self._ao_scale * np.asarray(u, dtype=np.float64), self._ao_lo, self._ao_hi)

    def angles(self, counts) -> np.ndarray:
        """Joint angles [rad] for counter values (ticks)."""
        return self.encoders.angle(np.rint(np.asarray(counts, dtype=np.float64)))

    def pressures(self, volts) -> np.ndarray:
        """Chamber pressures [Pa] for the six AI voltages."""
        return np.array([pc.to_pa(v) for pc, v in zip(self.section.pressures, volts, strict=True)])

    # ---- tasks --------------------------------------------------------------------------------
    def open(self) -> None:
        nidaqmx = import_nidaqmx()
        self._nidaqmx = nidaqmx
        n = self.section
        try:
            devices = list(nidaqmx.system.System.local().devices.device_names)
        except nidaqmx.errors.DaqError as exc:
            raise RigError(f"NI-DAQmx cannot list devices: {exc}") from None
        if n.device not in devices:
            raise RigError(f"NI-DAQmx device {n.device!r} not found; devices: {', '.join(devices) or 'none'} "
                           f"(set nidaq.device in the rig TOML to the name NI MAX shows)")
        wanted = n.timing
        if wanted in ("auto", "hw-single-point"):
            try:
                self._setup(hardware=True)
                self.timing_mode = "hw-single-point"
            except nidaqmx.errors.DaqError as exc:
                self._clear_tasks()
                if wanted == "hw-single-point":
                    raise RigError(f"hardware-timed single point refused by {n.device}: {exc}") from None
                self.fallback_reason = f"hardware timing refused ({getattr(exc, 'error_code', '?')}): {exc}"
        if self.timing_mode is None:
            try:
                self._setup(hardware=False)
            except nidaqmx.errors.DaqError as exc:
                self._clear_tasks()
                raise RigError(f"cannot set up the NI-DAQmx tasks on {n.device}: {exc}") from None
            self.timing_mode = "software"
        self.clock = "rig" if self.timing_mode == "hw-single-point" else "wall"
        self._vel = VelocityEstimator(self.section.velocity_cutoff_hz)
        self._k = 0
        self._t0 = time.perf_counter()
        self._m = None
        self.is_open = True
        self.safe = True

    def _setup(self, hardware: bool) -> None:
        nidaqmx = self._nidaqmx
        C = nidaqmx.constants
        n, dev, rate = self.section, self.section.device, self.rate_hz
        decoding = {"X1": C.EncoderType.X_1, "X2": C.EncoderType.X_2, "X4": C.EncoderType.X_4}
        self.ao = nidaqmx.Task("hydroarm-valves")
        self._tasks.append(self.ao)
        for j, v in enumerate(n.valves, start=1):
            self.ao.ao_channels.add_ao_voltage_chan(f"{dev}/{v.channel}", name_to_assign_to_channel=f"valve{j}",
                                                    min_val=v.ao_min_v, max_val=v.ao_max_v, units=C.VoltageUnits.VOLTS)
        self.ci = []
        for j, e in enumerate(n.encoders, start=1):
            task = nidaqmx.Task(f"hydroarm-encoder{j}")
            self._tasks.append(task)
            chan = task.ci_channels.add_ci_ang_encoder_chan(
                f"{dev}/{e.counter}", name_to_assign_to_channel=f"encoder{j}", decoding_type=decoding[e.decoding],
                zidx_enable=False, units=C.AngleUnits.TICKS, pulses_per_rev=e.pulses_per_rev, initial_angle=0.0)
            if e.a_input_terminal:
                chan.ci_encoder_a_input_term = f"/{dev}/{e.a_input_terminal}"
            if e.b_input_terminal:
                chan.ci_encoder_b_input_term = f"/{dev}/{e.b_input_terminal}"
            self.ci.append(task)
        self.ai = None
        if n.pressures:
            self.ai = nidaqmx.Task("hydroarm-pressures")
            self._tasks.append(self.ai)
            for i, pc in enumerate(n.pressures):
                self.ai.ai_channels.add_ai_voltage_chan(
                    f"{dev}/{pc.channel}", name_to_assign_to_channel=f"pressure{i + 1}",
                    terminal_config=getattr(C.TerminalConfiguration, pc.terminal), min_val=pc.min_v, max_val=pc.max_v,
                    units=C.VoltageUnits.VOLTS)
        inputs = self.ci + ([self.ai] if self.ai is not None else [])
        if hardware:
            hwtsp = C.AcquisitionType.HW_TIMED_SINGLE_POINT
            self.ao.timing.cfg_samp_clk_timing(rate, sample_mode=hwtsp)
            for task in inputs:
                task.timing.cfg_samp_clk_timing(rate, source=f"/{dev}/ao/SampleClock", sample_mode=hwtsp)
            for task in inputs:  # armed first: they sample on the AO clock, which starts last
                task.start()
            self.ao.write(self.safe_ao.tolist(), auto_start=False)
            self.ao.start()
        else:
            for task in inputs:
                task.start()
            self.ao.start()
            self.ao.write(self.safe_ao.tolist())

    def _clear_tasks(self) -> None:
        for task in self._tasks:
            try:
                task.close()
            except Exception:  # noqa: BLE001 - releasing after a failure
                pass
        self._tasks = []
        self.ao, self.ci, self.ai = None, [], None

    # ---- the Rig interface --------------------------------------------------------------------
    def read(self) -> Measurement:
        if not self.is_open:
            raise RigError("nidaq rig: read() before open()")
        errors = self._nidaqmx.errors
        timeout = self.section.read_timeout_s
        try:
            counts = [task.read(timeout=timeout) for task in self.ci]
            volts = self.ai.read(timeout=timeout) if self.ai is not None else None
        except errors.DaqError as exc:
            if getattr(exc, "error_code", None) == LATE_READ and self._m is not None:
                self.late_reads += 1
                self.fresh = False
                return self._m
            raise RigError(f"NI-DAQmx read failed: {exc}") from None
        if self.timing_mode == "hw-single-point":
            t = self._k / self.rate_hz  # the sample clock's time
        else:
            t = time.perf_counter() - self._t0
        self._k += 1
        q = self.angles(counts)
        p = self.pressures(volts) if volts is not None else np.full(6, self.section.unsensed_pressure_bar * 1e5)
        self._m = Measurement(t, q, self._vel.update(t, q), p, qd_measured=False)
        self.fresh = True
        return self._m

    def _write(self, u: np.ndarray) -> None:
        if self.ao is None:
            raise RigError("nidaq rig: write() before open()")
        try:
            self.ao.write(self.ao_volts(u).tolist())
        except self._nidaqmx.errors.DaqError as exc:
            if getattr(exc, "error_code", None) == LATE_WRITE:
                self.late_writes += 1
                return
            raise RigError(f"NI-DAQmx write failed: {exc}") from None

    def _close(self) -> None:
        nidaqmx = self._nidaqmx
        if self.timing_mode == "hw-single-point" and self.ci:
            try:  # let the clock edge that outputs the safe value pass
                self.ci[0].read(timeout=self.section.read_timeout_s)
            except Exception:  # noqa: BLE001
                pass
        for task in self._tasks:
            try:
                task.stop()
            except Exception:  # noqa: BLE001
                pass
        self._clear_tasks()
        n = self.section
        try:  # belt and braces: an on-demand write leaves the outputs at the safe values
            with nidaqmx.Task("hydroarm-safe") as task:
                for j, v in enumerate(n.valves, start=1):
                    task.ao_channels.add_ao_voltage_chan(f"{n.device}/{v.channel}",
                                                         name_to_assign_to_channel=f"valve{j}",
                                                         min_val=v.ao_min_v, max_val=v.ao_max_v,
                                                         units=nidaqmx.constants.VoltageUnits.VOLTS)
                task.write(self.safe_ao.tolist())
        except Exception as exc:  # noqa: BLE001 - report, the tasks are closed anyway
            self.safe_stop_error = f"final safe write failed: {type(exc).__name__}: {exc}"
            self.safe = False

    def stats(self) -> dict:
        out = {"timing_mode": self.timing_mode, "late_reads": self.late_reads, "late_writes": self.late_writes}
        if self.fallback_reason:
            out["timing_fallback"] = self.fallback_reason
        return out
