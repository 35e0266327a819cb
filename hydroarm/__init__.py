"""hydroarm: simulate, control and drive a 3-DOF electro-hydraulic manipulator.

Top-level names: :func:`load_arm` (the arm's URDF on Pinocchio) and :class:`Arm`;
:func:`load_scenario`, :func:`simulate`, :func:`load_result` (the simulator). All are imported on
first use, so ``import hydroarm`` (and the CLI's start, which must react to Ctrl-C at once) loads
neither numpy nor Pinocchio.
"""

from hydroarm import _jit_cache

_jit_cache.configure()  # before any kernel module is imported (see hydroarm/_jit_cache.py)

__all__ = ["Arm", "__version__", "load_arm", "load_result", "load_scenario", "simulate"]
__version__ = "0.1.0"

_LAZY = {"Arm": "hydroarm.arm", "load_arm": "hydroarm.arm", "load_scenario": "hydroarm.sim",
         "simulate": "hydroarm.sim", "load_result": "hydroarm.sim"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'hydroarm' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The module's names, the lazy ones included (``dir(hydroarm)``, tab completion)."""
    return sorted(set(globals()) | set(_LAZY))
