"""hydroarm.rig: the same controllers on the real bench, on a virtual bench in another process, or
on the simulator, in a safe real-time loop (docs/rig.md).

- :mod:`~hydroarm.rig.base`: the abstract :class:`Rig` (``open / read / write / safe_stop /
  close``, a context manager that always ends at the safe command).
- :mod:`~hydroarm.rig.config`: rig TOML files (:func:`load_rig_config`, :class:`RigConfig`).
- :mod:`~hydroarm.rig.nidaq`: :class:`NidaqRig`, the NI PCIe-6363 bench (``nidaqmx``, optional).
- :mod:`~hydroarm.rig.sim_rig`: :class:`SimRig` and :class:`BenchModel`, the simulated bench.
- :mod:`~hydroarm.rig.protocol`, :mod:`~hydroarm.rig.udp`, :mod:`~hydroarm.rig.virtual`: the
  virtual rig's UDP protocol, :class:`UdpRig`, :class:`VirtualRig` and :func:`serve_virtual`.
- :mod:`~hydroarm.rig.loop`: :func:`run_loop` and :class:`LoopReport`; its parts:
  :mod:`~hydroarm.rig.timing`, :mod:`~hydroarm.rig.safety`, :mod:`~hydroarm.rig.logger`,
  :mod:`~hydroarm.rig.live`, :mod:`~hydroarm.rig.signals`, :mod:`~hydroarm.rig.reference`.
- :mod:`~hydroarm.rig.runner`: :func:`run_rig`, what ``hydroarm rig run`` does.
- Sensor models: :class:`EncoderScale`, :class:`AdcModel`, :class:`VelocityEstimator`.

``nidaqmx`` is imported only when a :class:`NidaqRig` is opened.
"""

from hydroarm.rig.adc import AdcModel
from hydroarm.rig.base import SAFE_COMMAND, Rig
from hydroarm.rig.config import RigConfig, builtin_rig_configs, load_rig_config
from hydroarm.rig.encoder import EncoderScale
from hydroarm.rig.live import LiveFeed
from hydroarm.rig.logger import RunLog, recover_log
from hydroarm.rig.loop import LOG_COLUMNS, LoopReport, run_loop
from hydroarm.rig.nidaq import NidaqRig
from hydroarm.rig.reference import quintic_approach, reference_table
from hydroarm.rig.runner import build_rig_controller, make_rig, run_rig
from hydroarm.rig.safety import SafetyLimits, SafetyMonitor, Watchdog
from hydroarm.rig.sim_rig import BenchModel, SimRig
from hydroarm.rig.timing import Pacer, timing_summary
from hydroarm.rig.udp import UdpRig
from hydroarm.rig.velocity import VelocityEstimator
from hydroarm.rig.virtual import FaultInjection, VirtualRig, serve_virtual

__all__ = [
    "LOG_COLUMNS",
    "SAFE_COMMAND",
    "AdcModel",
    "BenchModel",
    "EncoderScale",
    "FaultInjection",
    "LiveFeed",
    "LoopReport",
    "NidaqRig",
    "Pacer",
    "Rig",
    "RigConfig",
    "RunLog",
    "SafetyLimits",
    "SafetyMonitor",
    "SimRig",
    "UdpRig",
    "VelocityEstimator",
    "VirtualRig",
    "Watchdog",
    "build_rig_controller",
    "builtin_rig_configs",
    "load_rig_config",
    "make_rig",
    "quintic_approach",
    "recover_log",
    "reference_table",
    "run_loop",
    "run_rig",
    "serve_virtual",
    "timing_summary",
]
