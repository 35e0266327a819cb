"""The simulator behind the rig interface: the plant of a scenario with the bench's sensors.

:class:`BenchModel` is the simulated bench itself — the scenario's plant
(:func:`hydroarm.sim.build_plant`, RK4 with the command held), its payload schedule, three
incremental encoders zeroed at the mechanical limits as in the paper's initialisation (joints 1
and 2 at their upper limit, the elbow cylinder fully extended = joint 3 at its lower limit) and
six pressure transducers read by a 16-bit ADC with input noise. It starts at the scenario's initial
state, or at rest at the mechanical limits like the bench (``[sim] start_at_limits``), and
advances one control period at a time. :class:`SimRig` (here, simulated time) and the virtual rig
(:mod:`hydroarm.rig.virtual`, wall-clock time, over UDP) both use it.

:class:`SimRig` adds what the controller sees, through the simulator's sensor model
(:class:`hydroarm.sensors.SensorModel`): by default the bench's (``[sim] sensors = "bench"``:
joint angles from encoder counts, velocities estimated from them, no velocity sensor,
ADC-quantised pressures), or the scenario's ``[sensors]`` (``"scenario"``, exactly as
:func:`hydroarm.sim.simulate` measures), and ``latency_samples`` periods of command delay (default 1:
with hardware-timed single-point I/O a command written in period k leaves the DAQ at the clock
edge that starts period k+1, where the simulator's zero-order hold applies it at once). With the
scenario's sensors, no latency and a safety monitor that never intervenes, :func:`run_loop` on
a SimRig logs the same samples as :func:`hydroarm.sim.simulate` (tests/rig/test_same_samples.py).
One ``read()`` + ``write()`` cycle advances the plant by one period; ``clock = "simulated"`` lets
the loop run faster than real time (or paced, with ``realtime=True``).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from hydroarm.control.interface import Measurement
from hydroarm.errors import RigError
from hydroarm.rig.adc import AdcModel
from hydroarm.rig.base import Rig
from hydroarm.rig.encoder import EncoderScale
from hydroarm.sensors import SensorModel

__all__ = ["BenchModel", "SimRig", "limit_zero_angles"]


def limit_zero_angles(arm) -> tuple[float, float, float]:
    """Joint angles [rad] at the mechanical limits where the paper's bench is zeroed (Sec. 5):
    rotaries at their maximum angle, the cylinder fully extended (joint 3 at its minimum: the
    cylinder's length falls as q3 grows, see hydroarm.actuators.linkage)."""
    return (float(arm.upper_limits[0]), float(arm.upper_limits[1]), float(arm.lower_limits[2]))


class BenchModel:
    """Plant + encoders + pressure ADCs of a scenario, stepped one period at a time."""

    def __init__(self, scenario, sim=None, rate_hz: float | None = None, seed: int | None = None) -> None:
        from hydroarm.rig.config import SimSection
        from hydroarm.sim.simulate import build_plant

        self.scenario = scenario
        self.sim = sim or SimSection()
        rate_hz = float(rate_hz) if rate_hz is not None else 1.0 / scenario.dt_control
        self.period = 1.0 / rate_hz
        self.substeps = max(1, int(round(self.period / scenario.dt_plant)))
        self.dt_plant = self.period / self.substeps
        self.plant = build_plant(scenario)
        cpr = self.sim.encoder_ppr * self.sim.encoder_decoding
        self.encoders = EncoderScale((cpr,) * 3, (1, 1, 1), limit_zero_angles(self.plant.arm))
        lo, hi = self.sim.pressure_range_bar
        self.adc = AdcModel(self.sim.adc_bits, lo * 1e5, hi * 1e5, self.sim.pressure_noise_bar * 1e5)
        self.seed = scenario.seed if seed is None else int(seed)
        self.reset()
        self.advance(np.zeros(3))  # warm up: the first plant step loads compiled code (~10 [ms])
        self.pressures()
        self.reset()

    @property
    def q_start(self) -> np.ndarray:
        """Initial joint angles [rad]: the scenario's, or the mechanical limits (``start_at_limits``)."""
        if self.sim.start_at_limits:
            return np.array(limit_zero_angles(self.plant.arm))
        return np.asarray(self.scenario.initial.q, dtype=np.float64)

    def reset(self) -> None:
        sc = self.scenario
        self.rng = np.random.default_rng(self.seed)
        self.k = 0
        self._payload = sc.payload.masses[0]
        self.plant.set_payload(self._payload)
        qd0 = np.zeros(3) if self.sim.start_at_limits else sc.initial.qd
        self.x = self.plant.initial_state(self.q_start, qd0)

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self.k * self.period

    @property
    def payload_kg(self) -> float:
        return self._payload

    def counts(self) -> np.ndarray:
        """Encoder counts now (int64, shape (3,))."""
        return self.encoders.counts(self.x[0:3])

    def pressures(self) -> np.ndarray:
        """Chamber pressures through the ADC now [Pa], shape (6,)."""
        return self.adc.measure(self.x[6:12], self.rng)

    def advance(self, u) -> None:
        """One period with valve command ``u`` [V] held."""
        m = self.scenario.payload.mass_at(self.t + 1e-12)
        if m != self._payload:
            self._payload = m
            self.plant.set_payload(m)
        self.plant.step(self.x, np.asarray(u, dtype=np.float64), self.dt_plant, self.substeps)
        self.k += 1
        if not np.isfinite(self.x).all():
            raise RigError(f"the simulated plant diverged at t = {self.t:.4f} [s]")


class SimRig(Rig):
    """A :class:`Rig` on the simulated bench of ``scenario`` (see the module docstring).

    ``sim``: a :class:`~hydroarm.rig.config.SimSection` (sensor and latency model);
    ``rate_hz``: loop rate (default 1 / scenario.dt_control); ``seed``: noise seed (default the
    scenario's).
    """

    name = "sim"
    clock = "simulated"

    def __init__(self, scenario, *, sim=None, rate_hz: float | None = None, seed: int | None = None) -> None:
        super().__init__()
        from hydroarm.rig.config import SimSection

        self.scenario = scenario
        self.sim = sim or SimSection()
        self.rate_hz = rate_hz
        self.seed = seed
        self.bench: BenchModel | None = None
        self.applied = np.zeros(3)  # [V] the command the plant got in the last period

    def open(self) -> None:
        self.bench = BenchModel(self.scenario, self.sim, self.rate_hz, self.seed)
        self._queue = deque(np.zeros(3) for _ in range(self.sim.latency_samples))
        if self.sim.sensors == "scenario":
            self.sensors = SensorModel.from_scenario(self.scenario, seed=self.bench.seed)
        else:
            self.sensors = SensorModel.for_bench(self.sim, self.bench.plant.arm, self.bench.seed)
        self._sample_k = -1
        self._m = None
        self._truth = None
        self.applied = np.zeros(3)
        self.is_open = True
        self.safe = True

    def read(self) -> Measurement:
        if not self.is_open:
            raise RigError("sim rig: read() before open()")
        b = self.bench
        if b.k != self._sample_k:
            v = np.empty(12)
            self.sensors.measure_into(b.t, b.x, v)
            self._m = Measurement(b.t, v[0:3], v[3:6], v[6:12], qd_measured=self.sensors.measures_velocity)
            self._truth = b.x[0:12].copy()
            self._sample_k = b.k
            self.fresh = True
        else:
            self.fresh = False
        return self._m

    def truth(self) -> tuple[np.ndarray, np.ndarray]:
        """True (q [rad], q̇ [rad/s]) at the time of the last read (for logs and tests)."""
        return self._truth[0:3].copy(), self._truth[3:6].copy()

    def truth_state(self) -> np.ndarray:
        """The true [q (3), q̇ (3), p (6)] at the time of the last read (the log's STATE block)."""
        return self._truth

    def plant_terms(self, states: np.ndarray, t: np.ndarray, nominal) -> np.ndarray:
        """τ, x3 and the true load torque of Eq. 2 (:func:`hydroarm.sim.step.plant_terms`) of
        logged true ``states`` read at bench times ``t`` [s], against the ``nominal`` machine
        ``(arm, actuators)``."""
        from hydroarm.sim.step import plant_terms

        pay = self.scenario.payload
        at = np.searchsorted(np.asarray(pay.times), np.asarray(t) + 1e-12, side="right") - 1
        return plant_terms(self.bench.plant, nominal, states, np.asarray(pay.masses, dtype=np.float64)[at])

    @property
    def pending_commands(self) -> list[np.ndarray]:
        """Commands written but not yet applied (the latency queue), oldest first."""
        return [u.copy() for u in self._queue]

    def _write(self, u: np.ndarray) -> None:
        if not self.is_open:
            raise RigError("sim rig: write() before open()")
        if self._queue:
            self._queue.append(u.copy())
            u = self._queue.popleft()
        self.applied = u.copy()
        self.bench.advance(u)

    def safe_stop(self) -> bool:
        """0 V from the next period on (pending commands are overwritten, as on the DAQ); the
        plant is not advanced."""
        if self.is_open:
            for i in range(len(self._queue)):
                self._queue[i] = np.zeros(3)
        self.safe = True
        return True

    def _close(self) -> None:
        pass

    def stats(self) -> dict:
        return {"latency_samples": self.sim.latency_samples,
                "encoder_counts_per_rev": self.sim.encoder_ppr * self.sim.encoder_decoding}
