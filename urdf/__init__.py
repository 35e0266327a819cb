"""The arm's URDF files and the script that generates them (``python -m hydroarm.urdf.generate``).

``path(name)`` returns the absolute path of a shipped URDF, so code never depends on the working
directory or on where the package is installed.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["DEFAULT", "VARIANTS", "path"]

_HERE = Path(__file__).resolve().parent
DEFAULT = "hydroarm.urdf"
VARIANTS = ("hydroarm.urdf", "hydroarm_point_mass.urdf", "hydroarm_realistic.urdf")


def path(name: str = DEFAULT) -> Path:
    """Absolute path of the shipped URDF ``name`` (one of :data:`VARIANTS`)."""
    p = _HERE / name
    if name not in VARIANTS or not p.is_file():
        from hydroarm.errors import UrdfError

        raise UrdfError(f"no shipped URDF named {name!r}; valid names: {', '.join(VARIANTS)}")
    return p
