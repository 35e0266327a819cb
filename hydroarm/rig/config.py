"""Rig configuration: one TOML describes a bench (real, virtual or simulated), validated up front.

``load_rig_config(name_or_path, overrides=None)`` reads a shipped config
(``hydroarm/rig/configs/<name>.toml``: ``bench``, ``virtual``, ``sim``) or a TOML file, applies
dotted-key overrides and validates every field with :func:`hydroarm.schema.build`: errors
name the dotted path and the bad value (``nidaq.valves[1].scale: must be != 0``).

``kind`` picks the rig: ``"nidaq"`` (:class:`~hydroarm.rig.nidaq.NidaqRig`, the paper's PCIe-6363
bench), ``"udp"`` (:class:`~hydroarm.rig.udp.UdpRig`, a virtual rig in another process) or
``"sim"`` (:class:`~hydroarm.rig.sim_rig.SimRig`, the plant in this process). ``[safety]``,
``[pacing]`` (how the loop waits for its deadlines: :class:`~hydroarm.rig.timing.Pacing`) and
``[log]`` apply to every kind.

Channel tables (valves, encoders, pressures) raise :class:`~hydroarm.errors.ParameterError` on a
bad value; :func:`load_rig_config` reports it as a ScenarioError with the channel's path
(``nidaq.valves[0]: scale: …``).

Valve outputs: the controller commands ±15 [V] (Sec. 4); the 6363's analog outputs span ±10 [V].
Each AO channel maps a command ``u`` explicitly as ``ao = offset_v + scale · u`` and clamps it to
``[ao_min_v, ao_max_v]`` (default scale 10/15: the full controller range onto the full AO range).
"""

from __future__ import annotations

import dataclasses
import ipaddress
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hydroarm.errors import ParameterError, ScenarioError
from hydroarm.rig.timing import PACING_MODES, Pacing
from hydroarm.schema import apply_overrides, build, field

__all__ = ["CONFIG_DIR", "EncoderChannel", "LogSection", "NidaqSection", "PacingSection", "PressureChannel",
           "RigConfig", "SafetySection", "SimSection", "UdpSection", "ValveChannel", "builtin_rig_configs",
           "load_rig_config"]

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
RIG_KINDS = ("nidaq", "udp", "sim")
AO_RANGE_V = 10.0  # [V] PCIe-6363 analog outputs: ±10 V
DECODING = {"X1": 1, "X2": 2, "X4": 4}
TERMINALS = ("DEFAULT", "RSE", "NRSE", "DIFF", "PSEUDO_DIFF")


@dataclass(frozen=True)
class ValveChannel:
    """One servo-valve amplifier input (SVA-R-1) on an analog output of the DAQ."""

    channel: str = field("ao0", doc="AO physical channel on the device (ao0 … ao3)")
    scale: float = field(10.0 / 15.0, unit="V/V", doc="AO volts per controller volt (sign flips a valve)")
    offset_v: float = field(0.0, unit="V", doc="AO volts at a 0 V command (amplifier null)")
    ao_min_v: float = field(-10.0, ge=-AO_RANGE_V, le=AO_RANGE_V, unit="V", doc="clamp, bottom")
    ao_max_v: float = field(10.0, ge=-AO_RANGE_V, le=AO_RANGE_V, unit="V", doc="clamp, top")

    def __post_init__(self) -> None:
        if not self.channel:
            raise ParameterError("channel: must name an AO channel, got ''")
        if self.scale == 0.0:
            raise ParameterError(f"scale: must be != 0 [V/V], got {self.scale!r}")
        if not self.ao_min_v < self.ao_max_v:
            raise ParameterError(f"need ao_min_v < ao_max_v, got ao_min_v={self.ao_min_v:g} "
                                 f"ao_max_v={self.ao_max_v:g} [V]")
        if not self.ao_min_v <= self.offset_v <= self.ao_max_v:
            raise ParameterError(f"offset_v = {self.offset_v:g} [V] is outside [ao_min_v, ao_max_v] = "
                                f"[{self.ao_min_v:g}, {self.ao_max_v:g}] [V]")

    def to_ao(self, u: float) -> float:
        """AO volts for a controller command ``u`` [V], clamped to the channel's range."""
        return min(max(self.offset_v + self.scale * float(u), self.ao_min_v), self.ao_max_v)


@dataclass(frozen=True)
class EncoderChannel:
    """One joint encoder (E40H6-5000-3-V-5) on a counter of the DAQ, as an angular encoder."""

    counter: str = field("ctr0", doc="counter physical channel (ctr0 … ctr3)")
    pulses_per_rev: int = field(5000, ge=1, doc="lines per revolution (E40H6-5000: 5000)")
    decoding: str = field("X4", choices=tuple(DECODING), doc="quadrature decoding")
    direction: int = field(1, doc="+1 or -1: joint-angle sign of a count (bring-up sign check)")
    limit_angle_deg: float = field(0.0, unit="deg", doc="joint angle at the mechanical limit where the "
                                                      "counter is zeroed (Sec. 5 initialisation)")
    a_input_terminal: str = field("", doc="A input terminal, e.g. PFI8 ('' = the counter's default)")
    b_input_terminal: str = field("", doc="B input terminal ('' = the counter's default)")

    def __post_init__(self) -> None:
        if not self.counter:
            raise ParameterError("counter: must name a counter channel, got ''")
        if self.direction not in (1, -1):
            raise ParameterError(f"direction: must be 1 or -1, got {self.direction!r}")

    @property
    def counts_per_rev(self) -> int:
        """Counts per revolution: pulses/rev × decoding (E40H6-5000, X4: 20000)."""
        return self.pulses_per_rev * DECODING[self.decoding]


@dataclass(frozen=True)
class PressureChannel:
    """One chamber pressure transducer on an analog input: p = offset_bar + bar_per_volt · v."""

    channel: str = field("ai0", doc="AI physical channel")
    terminal: str = field("DEFAULT", choices=TERMINALS, doc="input terminal configuration")
    min_v: float = field(0.0, unit="V", doc="input range, bottom")
    max_v: float = field(10.0, unit="V", doc="input range, top")
    bar_per_volt: float = field(25.0, unit="bar/V", doc="transducer gain (0–10 V for 0–250 bar: 25)")
    offset_bar: float = field(0.0, unit="bar", doc="pressure at 0 V")

    def __post_init__(self) -> None:
        if not self.min_v < self.max_v:
            raise ParameterError(f"need min_v < max_v, got min_v={self.min_v:g} max_v={self.max_v:g} [V]")
        if self.bar_per_volt == 0.0:
            raise ParameterError(f"bar_per_volt: must be != 0 [bar/V], got {self.bar_per_volt!r}")

    def to_pa(self, v: float) -> float:
        """Pressure [Pa] for an input voltage ``v`` [V]."""
        return (self.offset_bar + self.bar_per_volt * float(v)) * 1e5


@dataclass(frozen=True)
class NidaqSection:
    """The paper's bench: NI PCIe-6363 (Sec. 5) through the ``nidaqmx`` package."""

    device: str = field("Dev1", doc="NI-DAQmx device name (NI MAX)")
    timing: str = field("auto", choices=("auto", "hw-single-point", "software"),
                        doc="hardware-timed single point, software-timed, or try the first then the second")
    read_timeout_s: float = field(0.1, gt=0.0, unit="s", doc="longest wait for a sample")
    unsensed_pressure_bar: float = field(50.0, ge=0.0, unit="bar",
                                         doc="pressure reported for every chamber when no sensors are configured")
    velocity_cutoff_hz: float = field(40.0, gt=0.0, unit="Hz", doc="velocity estimate low-pass")
    valves: tuple[ValveChannel, ...] = field(
        (ValveChannel("ao0"), ValveChannel("ao1"), ValveChannel("ao2")), length=3, doc="joints 1, 2, 3")
    encoders: tuple[EncoderChannel, ...] = field(
        (EncoderChannel("ctr0"), EncoderChannel("ctr1"), EncoderChannel("ctr2")), length=3, doc="joints 1, 2, 3")
    pressures: tuple[PressureChannel, ...] = field((), doc="none, or six: P1_1, P2_1, P1_2, P2_2, P1_3, P2_3")

    def __post_init__(self) -> None:
        if len(self.pressures) not in (0, 6):
            raise ScenarioError(f"nidaq.pressures: expected 0 or 6 channels, got {len(self.pressures)}")
        for what, chans in (("valves", [v.channel for v in self.valves]),
                            ("encoders", [e.counter for e in self.encoders]),
                            ("pressures", [p.channel for p in self.pressures])):
            dup = sorted({c for c in chans if chans.count(c) > 1})
            if dup:
                raise ScenarioError(f"nidaq.{what}: channel {dup[0]!r} is used twice")

    def ao_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(scale, offset, lo, hi) arrays of the three valve channels, for vectorised conversion."""
        return (np.array([v.scale for v in self.valves]), np.array([v.offset_v for v in self.valves]),
                np.array([v.ao_min_v for v in self.valves]), np.array([v.ao_max_v for v in self.valves]))


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class UdpSection:
    """A virtual rig served by ``hydroarm rig virtual`` (loopback only)."""

    host: str = field("127.0.0.1", doc="the virtual rig's address: loopback only")
    port: int = field(15700, ge=1, le=65535)
    connect_timeout_s: float = field(5.0, gt=0.0, le=60.0, unit="s", doc="wait for the rig's INFO reply")
    read_wait_ms: float = field(0.3, ge=0.0, le=5.0, unit="ms",
                                doc="longest wait for a new state in a read outside the paced loop")
    read_margin_ms: float = field(0.3, ge=0.0, le=100.0, unit="ms",
                                  doc="in the loop a read polls for this period's state until this long before "
                                      "the next deadline (the controller and the write get the rest)")
    align_deadlines: bool = field(True, doc="set the loop's deadlines just after the rig's states arrive (as a "
                                            "DAQ's sample clock paces it) instead of at an arbitrary phase")
    align_after_ms: float = field(0.2, ge=0.0, le=5.0, unit="ms",
                                  doc="the loop's deadlines this long after the states' median arrival")
    velocity_cutoff_hz: float = field(40.0, gt=0.0, unit="Hz", doc="velocity estimate low-pass")

    def __post_init__(self) -> None:
        if not _is_loopback(self.host):
            raise ScenarioError(f"udp.host: the virtual rig is served on loopback only (127.0.0.0/8, ::1, "
                                f"localhost), got {self.host!r}")


@dataclass(frozen=True)
class SimSection:
    """The simulated bench's sensors and I/O (SimRig and the virtual rig)."""

    encoder_ppr: int = field(5000, ge=1, doc="encoder lines per revolution")
    encoder_decoding: int = field(4, ge=1, le=4, doc="quadrature decoding factor")
    adc_bits: int = field(16, ge=1, le=32, doc="pressure ADC resolution")
    pressure_range_bar: tuple[float, ...] = field((0.0, 250.0), length=2, unit="bar", doc="sensor span")
    pressure_noise_bar: float = field(0.2, ge=0.0, unit="bar", doc="white noise std before the ADC")
    latency_samples: int = field(1, ge=0, le=10,
                                 doc="command delay in periods (DAQ: written now, out at the next clock)")
    velocity_cutoff_hz: float = field(40.0, gt=0.0, unit="Hz", doc="velocity estimate low-pass")
    start_at_limits: bool = field(False, doc="start at rest at the mechanical limits, like the bench "
                                             "(else at the scenario's initial state)")
    sensors: str = field("bench", choices=("bench", "scenario"),
                         doc="SimRig's sensor model: the bench's (encoders zeroed at the limits, ADC, estimated "
                             "velocity: the fields above) or the scenario's [sensors], as the simulator measures")

    def __post_init__(self) -> None:
        lo, hi = self.pressure_range_bar
        if not lo < hi:
            raise ScenarioError(f"pressure_range_bar: need bottom < top, got {list(self.pressure_range_bar)!r}")


@dataclass(frozen=True)
class SafetySection:
    """Limits the loop enforces; any breach stops it safely with the reason (docs/rig.md)."""

    soft_lower_deg: tuple[float, ...] = field((-115.0, -25.0, 15.0), length=3, unit="deg",
                                              doc="soft joint limits inside the end stops (URDF −120, −30, 10)")
    soft_upper_deg: tuple[float, ...] = field((115.0, 115.0, 155.0), length=3, unit="deg",
                                              doc="(URDF 120, 120, 160)")
    velocity_limit_rad_s: tuple[float, ...] = field((2.0, 2.0, 2.5), length=3, gt=0.0, unit="rad/s")
    pressure_limit_bar: float = field(115.0, gt=0.0, unit="bar", doc="any chamber above this stops (supply 100)")
    tracking_error_limit_deg: tuple[float, ...] = field((15.0, 15.0, 15.0), length=3, gt=0.0, unit="deg")
    voltage_limit_v: float = field(15.0, gt=0.0, unit="V", doc="commands are clamped to ±this")
    slew_limit_v_per_s: float = field(5000.0, gt=0.0, unit="V/s", doc="commands are rate-limited to this")
    watchdog_periods: int = field(50, ge=1, doc="stop after this many periods without a fresh measurement")
    late_periods: int = field(20, ge=1, doc="stop after this many consecutive late computes")
    watchdog_grace_s: float = field(0.5, ge=0.0, le=60.0, unit="s",
                                    doc="the watchdog counts but does not stop the run during its first seconds "
                                        "(a VM stall at start-up); the safety limits apply from the start")
    max_missed_deadlines_pct: float = field(5.0, ge=0.0, le=100.0, unit="%",
                                            doc="a run missing more of its deadlines ends 'degraded' (exit 1)")

    def __post_init__(self) -> None:
        for i, (lo, hi) in enumerate(zip(self.soft_lower_deg, self.soft_upper_deg, strict=True)):
            if not lo < hi:
                raise ScenarioError(f"safety: joint {i + 1} soft_lower_deg = {lo:g} is not below "
                                    f"soft_upper_deg = {hi:g} [deg]")


@dataclass(frozen=True)
class PacingSection:
    """How the loop waits for its deadlines (:class:`hydroarm.rig.timing.Pacing`, docs/rig.md)."""

    mode: str = field("hybrid", choices=PACING_MODES,
                      doc="sleep (shares the CPU), hybrid (sleep, then spin the last spin_ms), spin (a dedicated "
                          "core: affinity, SCHED_FIFO, locked memory where the OS allows)")
    spin_ms: float = field(0.2, ge=0.0, le=100.0, unit="ms", doc="hybrid: spin this long before each deadline")
    yield_us: float = field(100.0, ge=0.0, le=500.0, unit="us",
                            doc="spin: CPU time given back each period (ordinary tasks on the core run then "
                                "instead of in one ~50 ms block a second); at least twice the 5 % real-time "
                                "throttling keeps, or the loop still stops for milliseconds once a second")
    cpu: int = field(-1, ge=-1, le=4095, doc="spin: the CPU the loop is pinned to (-1: the last one it may use)")
    rt_priority: int = field(50, ge=0, le=99, doc="spin: SCHED_FIFO priority where allowed (0: normal scheduler)")
    lock_memory: bool = field(True, doc="spin: lock the process's memory (mlockall) where allowed")
    rehearse_us: float = field(0.0, ge=0.0, le=5000.0, unit="us",
                               doc="spin, hybrid: rehearse the compiled control step this long before each deadline, "
                                   "on a copy of its state, so the step finds its caches warm (0: off)")

    def to_pacing(self) -> Pacing:
        return Pacing(self.mode, spin_s=self.spin_ms * 1e-3, yield_s=self.yield_us * 1e-6, cpu=self.cpu,
                      rt_priority=self.rt_priority, lock_memory=self.lock_memory,
                      rehearse_s=self.rehearse_us * 1e-6)


@dataclass(frozen=True)
class LogSection:
    chunk_s: float = field(1.0, gt=0.0, le=60.0, unit="s", doc="log flushed to disk this often")
    directory: str = field("out/rig", doc="parent folder of the run folders")


@dataclass(frozen=True)
class RigConfig:
    """One rig, fully described."""

    name: str = field("rig")
    description: str = field("")
    kind: str = field("sim", choices=RIG_KINDS)
    rate_hz: float = field(1000.0, gt=0.0, le=10000.0, unit="Hz", doc="control loop rate")
    safety: SafetySection = field(default_factory=SafetySection)
    pacing: PacingSection = field(default_factory=PacingSection)
    log: LogSection = field(default_factory=LogSection)
    nidaq: NidaqSection = field(default_factory=NidaqSection)
    udp: UdpSection = field(default_factory=UdpSection)
    sim: SimSection = field(default_factory=SimSection)

    @property
    def period(self) -> float:
        """Control period [s]."""
        return 1.0 / self.rate_hz

    def to_dict(self) -> dict:
        return _plain(self)

    def to_toml(self) -> str:
        """The config as TOML text that :func:`load_rig_config` reads back to an equal config."""
        from hydroarm.sim.scenario import _dump_toml

        return _dump_toml(self.to_dict())


def _plain(obj):
    """Dataclasses (also inside tuples) as dicts and lists, ready for TOML (channels become
    arrays of inline tables)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [_plain(x) for x in obj]
    return obj


def builtin_rig_configs() -> dict[str, str]:
    """Shipped rig config names and their one-line descriptions."""
    out = {}
    for p in sorted(CONFIG_DIR.glob("*.toml")):
        with p.open("rb") as f:
            out[p.stem] = tomllib.load(f).get("description", "")
    return out


def load_rig_config(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> RigConfig:
    """A validated :class:`RigConfig` from a shipped name or a TOML path, with dotted overrides."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"rig config {str(p)!r} does not exist")
    else:
        p = CONFIG_DIR / f"{name_or_path}.toml"
        if not p.is_file():
            raise ScenarioError(f"unknown rig config {str(name_or_path)!r}; shipped configs: "
                                f"{', '.join(builtin_rig_configs())}")
    try:
        with p.open("rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: invalid TOML: {exc}") from None
    return build(RigConfig, apply_overrides(data, overrides))
