"""``hydroarm check-urdf``: the summary on good files; one line on stderr and exit 2 on bad ones."""

from __future__ import annotations

import subprocess
import sys

import pytest
from hydroarm.urdf import VARIANTS, path

from hydroarm.cli import main

LINK = ('<link name="{n}"><inertial><origin xyz="0 0 0.2"/><mass value="{m}"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>')
JOINT = ('<joint name="{n}" type="{t}"><parent link="{p}"/><child link="{c}"/><origin xyz="0 0 0.3"/>'
         '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="100" velocity="2"/></joint>')


def chain(types, masses=None) -> str:
    masses = masses or [1.0] * len(types)
    links = ['<link name="base"/>'] + [LINK.format(n=f"l{i}", m=m) for i, m in enumerate(masses)]
    joints = [JOINT.format(n=f"j{i}", t=t, p="base" if i == 0 else f"l{i-1}", c=f"l{i}") for i, t in enumerate(types)]
    return f'<robot name="bad">{"".join(links)}{"".join(joints)}</robot>'


@pytest.mark.parametrize("name", VARIANTS)
def test_summary_of_each_variant(name, capsys):
    assert main(["check-urdf", str(path(name))]) == 0
    out = capsys.readouterr().out
    for word in ("joint1", "joint2", "joint3", "RZ", "RY", "total moving mass", "ee_link", "Appendix A/B"):
        assert word in out
    if name == "hydroarm_point_mass.urdf":
        assert "equals Pinocchio" in out
        verdicts = {line.split()[0] + (line.split()[1] if line.startswith(("FK", "J0")) else ""): line.split()[-1]
                    for line in out.splitlines() if line.endswith(("agrees", "differs"))}
        # docs/paper-notes.md findings 1, 4, 5, 6: only m11 of M, g2/g3, FK z and J11/J32/J33 differ
        assert verdicts["m11"] == "differs" and verdicts["m22"] == verdicts["m23"] == "agrees"
        assert verdicts["g2"] == verdicts["g3"] == "differs" and verdicts["FKz"] == "differs"
        assert [k for k, v in verdicts.items() if k.startswith("J0") and v == "differs"] == ["J011", "J032", "J033"]


def test_summary_of_reduced_example_robot(capsys):
    from hydroarm.arm import example_robot_urdf

    ur5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    args = ["check-urdf", str(ur5), "--lock", "wrist_1_joint=0", "--lock", "wrist_2_joint=0",
            "--lock", "wrist_3_joint=0"]
    assert main(args) == 0
    assert "not the paper's" in capsys.readouterr().out


BAD = {
    "missing": (None, "no such URDF file"),
    "malformed": ("<robot name='x'><link name='a'>", "malformed URDF"),
    "two_joints": (chain(["revolute", "revolute"]), "exactly 3 movable"),
    "prismatic": (chain(["revolute", "prismatic", "revolute"]), "is prismatic"),
    "zero_mass": (chain(["revolute", "revolute", "revolute"], [1.0, 1.0, 0.0]), "moves no mass"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_urdf_gives_one_line_and_exit_2(case, tmp_path):
    text, expected = BAD[case]
    f = tmp_path / f"{case}.urdf"
    if text is not None:
        f.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "hydroarm.cli", "check-urdf", str(f)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert expected in lines[0]
    assert proc.stdout == ""


def test_good_chain_built_by_the_test_is_accepted(tmp_path):
    """The bad-URDF cases fail for their stated reason: the same chain with 3 revolute joints loads."""
    f = tmp_path / "ok.urdf"
    f.write_text(chain(["revolute", "revolute", "revolute"]))
    assert main(["check-urdf", str(f)]) == 0


def test_bad_lock_argument(capsys):
    assert main(["check-urdf", str(path()), "--lock", "joint1=abc"]) == 2
    assert "JOINT=RADIANS" in capsys.readouterr().err
