"""Joint velocity from encoder angles: the filtered backward difference of the sensor model.

Every rig estimates q̇ as the simulator's ``filtered-difference`` sensor does; the estimator
lives with the sensor model, :class:`hydroarm.sensors.VelocityEstimator` (formula there).
"""

from hydroarm.sensors import VelocityEstimator

__all__ = ["VelocityEstimator"]
