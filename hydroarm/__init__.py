"""hydroarm: simulate, control and drive a 3-DOF electro-hydraulic manipulator.

Top-level names: :func:`load_arm` (the arm's URDF on Pinocchio) and :class:`Arm`.
"""

from hydroarm.arm import Arm, load_arm

__all__ = ["Arm", "__version__", "load_arm"]
__version__ = "0.1.0"
