"""Generate the arm's URDF variants from one source, with yourdfpy.

``python -m hydroarm.urdf.generate [--out DIR] [--check]`` writes

- ``hydroarm.urdf``: the paper's arm (Table 3): 5 kg per link placed where Appendix A puts them
  (at the far end of links 2 and 3), each as a small solid sphere so the mass matrix stays
  positive definite in every pose (Appendix A's point masses make m11 vanish with the arm upright);
- ``hydroarm_point_mass.urdf``: exactly Appendix A's point masses (zero rotational inertia), the
  model the analytic M, C, G are checked against;
- ``hydroarm_realistic.urdf``: distributed link inertia (uniform bars) plus the masses of the
  shoulder rotary actuator and the elbow cylinder (barrel on link 2, rod on link 3).

All three share the kinematics (Appendix B, angle convention in docs/architecture.md): joint 1
yaw about the base z axis, the shoulder l1 = 0.3 m above the floor, joints 2 and 3 pitch about y,
l2 = 0.5 m, l3 = 0.2 m, and an ``ee_link`` frame at the tip where payloads attach. ``--check``
exits 1 if the shipped files differ from what this script generates (a test runs it), so the
variants never drift apart.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from yourdfpy import URDF
from yourdfpy.urdf import (
    Box,
    Color,
    Cylinder,
    Geometry,
    Inertial,
    Joint,
    Limit,
    Link,
    Material,
    Robot,
    Sphere,
    Visual,
)

HERE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class ArmGeometry:
    """Kinematics and joint limits shared by every variant (paper Table 3, docs/parameters.md)."""

    l1: float = 0.3  # [m] floor to shoulder axis
    l2: float = 0.5  # [m] shoulder to elbow
    l3: float = 0.2  # [m] elbow to end effector
    q_lower: tuple[float, float, float] = (math.radians(-120), math.radians(-30), math.radians(10))  # [rad]
    q_upper: tuple[float, float, float] = (math.radians(120), math.radians(120), math.radians(160))  # [rad]
    effort: tuple[float, float, float] = (1127.0, 1127.0, 1150.0)  # [N·m] D·(Ps−Pr); A1·Ps·max|J_a3|
    velocity: tuple[float, float, float] = (2.5, 2.5, 3.0)  # [rad/s]


_COLOURS = {
    "base": (0.25, 0.25, 0.28, 1.0),
    "link1": (0.12, 0.35, 0.75, 1.0),
    "link2": (0.95, 0.55, 0.10, 1.0),
    "link3": (0.20, 0.70, 0.30, 1.0),
    "actuator": (0.55, 0.55, 0.60, 1.0),
    "ee": (0.85, 0.15, 0.15, 1.0),
}


def _origin(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> np.ndarray:
    """4×4 homogeneous transform from a translation and roll-pitch-yaw [m, rad]."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = xyz
    return T


def _material(name: str) -> Material:
    return Material(name=name, color=Color(rgba=np.array(_COLOURS[name])))


def _visual(name, geometry: Geometry, colour: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)) -> Visual:
    return Visual(name=name, origin=_origin(xyz, rpy), geometry=geometry, material=_material(colour))


def _point(mass: float, xyz) -> tuple[float, np.ndarray, np.ndarray]:
    return mass, np.asarray(xyz, float), np.zeros((3, 3))


def _sphere(mass: float, radius: float, xyz) -> tuple[float, np.ndarray, np.ndarray]:
    return mass, np.asarray(xyz, float), np.eye(3) * 0.4 * mass * radius**2


def _bar(mass: float, sx: float, sy: float, sz: float, xyz) -> tuple[float, np.ndarray, np.ndarray]:
    inertia = mass / 12.0 * np.diag([sy**2 + sz**2, sx**2 + sz**2, sx**2 + sy**2])
    return mass, np.asarray(xyz, float), inertia


def _combine(*bodies) -> Inertial:
    """One rigid-body inertial from several (mass, com, inertia-about-own-com) parts."""
    m = sum(b[0] for b in bodies)
    com = sum(b[0] * b[1] for b in bodies) / m
    inertia = np.zeros((3, 3))
    for mi, ci, Ii in bodies:
        d = ci - com
        inertia += Ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
    return Inertial(origin=_origin(tuple(com)), mass=float(m), inertia=inertia)


def _inertials(variant: str, g: ArmGeometry) -> dict[str, Inertial]:
    m = 5.0  # [kg] each link, Table 3
    if variant == "point_mass":
        parts = {
            "link1": [_point(m, (0, 0, g.l1 / 2))],
            "link2": [_point(m, (0, 0, g.l2))],
            "link3": [_point(m, (0, 0, g.l3))],
        }
    elif variant == "paper":
        r = 0.05  # [m] sphere radius that keeps M positive definite (docs/parameters.md)
        parts = {
            "link1": [_sphere(m, r, (0, 0, g.l1 / 2))],
            "link2": [_sphere(m, r, (0, 0, g.l2))],
            "link3": [_sphere(m, r, (0, 0, g.l3))],
        }
    elif variant == "realistic":
        parts = {
            # column plus the shoulder rotary actuator housing (8 kg) at the shoulder axis
            "link1": [_bar(m, 0.10, 0.10, g.l1, (0, 0, g.l1 / 2)), _bar(8.0, 0.16, 0.14, 0.16, (0, 0, g.l1))],
            # uniform bar plus the cylinder barrel (2.5 kg) beside the upper arm
            "link2": [_bar(m, 0.07, 0.07, g.l2, (0, 0, g.l2 / 2)), _bar(2.5, 0.06, 0.06, 0.25, (-0.06, 0, 0.25))],
            # uniform bar plus the cylinder rod and eye (1.0 kg) near the elbow
            "link3": [_bar(m, 0.06, 0.06, g.l3, (0, 0, g.l3 / 2)), _bar(1.0, 0.03, 0.03, 0.12, (-0.05, 0, 0.02))],
        }
    else:
        raise ValueError(f"unknown variant {variant!r}")
    return {name: _combine(*p) for name, p in parts.items()}


def build_robot(variant: str = "paper", geometry: ArmGeometry | None = None) -> URDF:
    """The yourdfpy model of one variant: ``paper``, ``point_mass`` or ``realistic``."""
    g = geometry or ArmGeometry()
    inertial = _inertials(variant, g)
    links = [
        Link(
            name="base_link",
            visuals=[_visual("pedestal", Geometry(box=Box(size=np.array([0.30, 0.30, 0.04]))), "base", (0, 0, 0.02))],
        ),
        Link(
            name="link1",
            inertial=inertial["link1"],
            visuals=[
                _visual("column", Geometry(cylinder=Cylinder(radius=0.05, length=g.l1)), "link1", (0, 0, g.l1 / 2)),
                _visual(
                    "shoulder_actuator",
                    Geometry(cylinder=Cylinder(radius=0.07, length=0.16)),
                    "actuator",
                    (0, 0, g.l1),
                    (math.pi / 2, 0, 0),
                ),
            ],
        ),
        Link(
            name="link2",
            inertial=inertial["link2"],
            visuals=[
                _visual("upper_arm", Geometry(box=Box(size=np.array([0.06, 0.06, g.l2]))), "link2", (0, 0, g.l2 / 2)),
                _visual(
                    "elbow", Geometry(cylinder=Cylinder(radius=0.045, length=0.09)), "actuator", (0, 0, g.l2),
                    (math.pi / 2, 0, 0),
                ),
                _visual(
                    "cylinder_barrel", Geometry(cylinder=Cylinder(radius=0.028, length=0.25)), "actuator",
                    (-0.07, 0, 0.22),
                ),
            ],
        ),
        Link(
            name="link3",
            inertial=inertial["link3"],
            visuals=[
                _visual("forearm", Geometry(box=Box(size=np.array([0.05, 0.05, g.l3]))), "link3", (0, 0, g.l3 / 2)),
            ],
        ),
        Link(name="ee_link", visuals=[_visual("tool", Geometry(sphere=Sphere(radius=0.03)), "ee")]),
    ]

    def revolute(i: int, parent: str, child: str, z: float, axis) -> Joint:
        return Joint(
            name=f"joint{i + 1}",
            type="revolute",
            parent=parent,
            child=child,
            origin=_origin((0, 0, z)),
            axis=np.array(axis, float),
            limit=Limit(effort=g.effort[i], velocity=g.velocity[i], lower=g.q_lower[i], upper=g.q_upper[i]),
        )

    joints = [
        revolute(0, "base_link", "link1", 0.0, (0, 0, 1)),
        revolute(1, "link1", "link2", g.l1, (0, 1, 0)),
        revolute(2, "link2", "link3", g.l2, (0, 1, 0)),
        Joint(name="ee_joint", type="fixed", parent="link3", child="ee_link", origin=_origin((0, 0, g.l3))),
    ]
    materials = [_material(n) for n in _COLOURS]
    return URDF(robot=Robot(name=f"hydroarm_{variant}", links=links, joints=joints, materials=materials))


FILES = {
    "paper": "hydroarm.urdf",
    "point_mass": "hydroarm_point_mass.urdf",
    "realistic": "hydroarm_realistic.urdf",
}


def render(variant: str) -> str:
    """The URDF text of one variant (validated by yourdfpy)."""
    urdf = build_robot(variant)
    if not urdf.validate():
        raise RuntimeError(f"generated URDF {variant} does not validate: {urdf.errors}")
    from lxml import etree

    tree = etree.fromstring(urdf.write_xml_string())
    return etree.tostring(tree, pretty_print=True, xml_declaration=True, encoding="utf-8").decode()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Generate hydroarm's URDF variants with yourdfpy.")
    ap.add_argument("--out", type=Path, default=HERE, help="output folder (default: the package's urdf/)")
    ap.add_argument("--check", action="store_true", help="exit 1 if the files in --out differ from generated")
    args = ap.parse_args(argv)
    stale = []
    for variant, fname in FILES.items():
        text = render(variant)
        target = args.out / fname
        if args.check:
            if not target.is_file() or target.read_text() != text:
                stale.append(str(target))
        else:
            args.out.mkdir(parents=True, exist_ok=True)
            target.write_text(text)
            print(f"wrote {target}")
    if stale:
        print("out of date (run `make urdf`): " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
