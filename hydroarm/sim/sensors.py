"""The simulator's measurement model is :class:`hydroarm.sensors.SensorModel` (shared with the
simulated rig); this name is kept for imports of ``hydroarm.sim.sensors``."""

from hydroarm.sensors import SensorModel

__all__ = ["SensorModel"]
