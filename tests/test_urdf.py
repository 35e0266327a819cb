"""The shipped URDF variants: generated from one source, valid, and the arm the paper describes."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy
from hydroarm.urdf import VARIANTS, generate, path

from hydroarm.arm import load_arm


def test_shipped_files_are_what_the_generator_writes(tmp_path):
    assert generate.main(["--check"]) == 0
    # and the check can fail: a hand-edited copy is reported stale
    for fname in generate.FILES.values():
        (tmp_path / fname).write_text(path(fname).read_text().replace("0.5", "0.55", 1))
    assert generate.main(["--check", "--out", str(tmp_path)]) == 1


@pytest.mark.parametrize("name", VARIANTS)
def test_variant_validates_and_needs_no_external_meshes(name):
    robot = yourdfpy.URDF.load(str(path(name)), build_scene_graph=False, load_meshes=False)
    assert robot.validate(), robot.errors
    assert "<mesh" not in path(name).read_text()
    kinds = {j.name: j.type for j in robot.robot.joints}
    assert kinds == {"joint1": "revolute", "joint2": "revolute", "joint3": "revolute", "ee_joint": "fixed"}
    colours = {tuple(m.color.rgba) for m in robot.robot.materials}
    assert len(colours) == len(robot.robot.materials) >= 5


@pytest.mark.parametrize("name", VARIANTS)
def test_kinematics_are_table3(name):
    arm = load_arm(path(name))
    # shoulder l1 = 0.3 above the base; arm upright (q2 = 0) with q3 at 0 would reach l1 + l2 + l3
    q = np.array([0.3, 0.0, np.radians(10)])
    r = 0.5 * 0 + 0.2 * np.sin(np.radians(10))
    z = 0.3 + 0.5 + 0.2 * np.cos(np.radians(10))
    assert np.allclose(arm.ee_position(q), [r * np.cos(0.3), r * np.sin(0.3), z], atol=1e-12)
    assert np.allclose(np.degrees(arm.lower_limits), [-120, -30, 10])
    assert np.allclose(np.degrees(arm.upper_limits), [120, 120, 160])


def test_masses_per_variant():
    paper = load_arm(path("hydroarm.urdf")).link_masses
    point = load_arm(path("hydroarm_point_mass.urdf")).link_masses
    real = load_arm(path("hydroarm_realistic.urdf")).link_masses
    assert paper == point == {"joint1": 5.0, "joint2": 5.0, "joint3": 5.0}
    assert real["joint1"] > 5.0 and real["joint2"] > 5.0 and real["joint3"] > 5.0  # actuators added
