"""The arm's URDF files and the script that generates them (``python -m hydroarm.urdf.generate``).

``path(name)`` returns the absolute path of a shipped URDF, so code never depends on the working
directory or on where the package is installed.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["DEFAULT", "HYDRAULICS", "PAPER_HYDRAULICS", "VARIANTS", "hydraulics_path", "path"]

_HERE = Path(__file__).resolve().parent
DEFAULT = "hydroarm.urdf"
VARIANTS = ("hydroarm.urdf", "hydroarm_point_mass.urdf", "hydroarm_realistic.urdf")
#: The paper's hydraulics (actuators/hydraulics.py reads it; values in docs/parameters.md).
PAPER_HYDRAULICS = "hydroarm.hydraulics.toml"
#: The hydraulics file of each shipped variant: all three share the paper's kinematics and actuators.
HYDRAULICS = {name: PAPER_HYDRAULICS for name in VARIANTS}


def path(name: str = DEFAULT) -> Path:
    """Absolute path of the shipped URDF ``name`` (one of :data:`VARIANTS`)."""
    p = _HERE / name
    if name not in VARIANTS or not p.is_file():
        from hydroarm.errors import UrdfError

        raise UrdfError(f"no shipped URDF named {name!r}; valid names: {', '.join(VARIANTS)}")
    return p


def hydraulics_path(name: str = PAPER_HYDRAULICS) -> Path:
    """Absolute path of a shipped hydraulics file (one of the values of :data:`HYDRAULICS`)."""
    p = _HERE / name
    if name not in set(HYDRAULICS.values()) or not p.is_file():
        from hydroarm.errors import ScenarioError

        raise ScenarioError(f"no shipped hydraulics file named {name!r}; valid names: "
                            f"{', '.join(sorted(set(HYDRAULICS.values())))}")
    return p
