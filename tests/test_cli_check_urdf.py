"""``hydroarm check-urdf``: the summary on good files; one line on stderr and exit 2 on bad ones."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
from hydroarm.urdf import VARIANTS, path

from hydroarm.cli import main

LINK = ('<link name="{n}"><inertial><origin xyz="0 0 0.2"/><mass value="{m}"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>')
JOINT = ('<joint name="{n}" type="{t}"><parent link="{p}"/><child link="{c}"/><origin xyz="0 0 0.3"/>'
         '<axis xyz="0 1 0"/><limit lower="{lo}" upper="{hi}" effort="100" velocity="2"/></joint>')
#: joint limits [rad] the paper's hydraulics cover (stops ±120°, −30 … 120°, hinge 10 … 160°)
COVERED = [(-1.0, 1.0), (-0.5, 1.0), (0.5, 2.5)]


def chain(types, masses=None, limits=None) -> str:
    masses = masses or [1.0] * len(types)
    limits = limits or [(-1.0, 1.0)] * len(types)
    links = ['<link name="base"/>'] + [LINK.format(n=f"l{i}", m=m) for i, m in enumerate(masses)]
    joints = [JOINT.format(n=f"j{i}", t=t, p="base" if i == 0 else f"l{i-1}", c=f"l{i}", lo=limits[i][0],
                           hi=limits[i][1]) for i, t in enumerate(types)]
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
    """A UR5 reduced to 3 joints gets its summary, but the paper's hydraulics cannot turn its ±360°
    shoulder: exit 2 after the summary, naming the joint."""
    from hydroarm.arm import example_robot_urdf

    ur5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    args = ["check-urdf", str(ur5), "--lock", "wrist_1_joint=0", "--lock", "wrist_2_joint=0",
            "--lock", "wrist_3_joint=0"]
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert "not the paper's" in out and "no hydraulics file" in err
    assert "joint 1: the actuator's stops cover -120.00° … 120.00°" in err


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
    f.write_text(chain(["revolute", "revolute", "revolute"], limits=COVERED))
    assert main(["check-urdf", str(f)]) == 0


def test_bad_lock_argument(capsys):
    assert main(["check-urdf", str(path()), "--lock", "joint1=abc"]) == 2
    assert "JOINT=RADIANS" in capsys.readouterr().err


def _machine_rows(out: str) -> dict[str, list[str]]:
    return {line.split()[0]: line.split() for line in out.splitlines() if line.startswith("joint") and "…" in line}


def test_machine_table_of_the_paper_arm_against_closed_forms(capsys):
    """The printed figures against hand formulas: the rotary's unloaded speed k_q u sqrt((Ps − Pr)/2) / D
    and stall torque D (Ps − Pr); the cylinder's J_a3 = −d1 d2 sin q / L at the 10° end, its peak −d2
    (at cos q = −d2/d1) and its stall torque (A1 Ps − A2 Pr) d2, from Table 4's values."""
    import math

    assert main(["check-urdf", str(path())]) == 0
    out = capsys.readouterr().out
    rows = _machine_rows(out)
    kq, u, ps, pr, D = 2.16e-8, 15.0, 1e7, 2e5, 1.15e-4
    assert float(rows["joint1"][8]) == pytest.approx(kq * u * math.sqrt((ps - pr) / 2) / D, rel=1e-3)
    assert float(rows["joint2"][10]) == pytest.approx(D * (ps - pr), rel=1e-4)
    d1, d2, q = 0.30, 0.075, math.radians(10.0)
    ja_10 = -d1 * d2 * math.sin(q) / math.sqrt(d1 * d1 + d2 * d2 + 2 * d1 * d2 * math.cos(q))
    assert float(rows["joint3"][12]) == pytest.approx(-d2, rel=1e-4)  # |J_a3| peaks at d2 where cos q = −d2/d1
    assert float(rows["joint3"][14]) == pytest.approx(ja_10, rel=1e-3)
    a1, a2 = math.pi * 0.0442**2 / 4, math.pi * (0.0442**2 - 0.025**2) / 4
    assert float(rows["joint3"][10]) == pytest.approx((a1 * ps - a2 * pr) * d2, rel=1e-4)
    assert "every actuator covers" in out


def test_hydraulics_that_cannot_reach_the_limits_exit_2_naming_joint_and_range(tmp_path):
    """The paper's hydraulics beside an arm whose joint 3 reaches 5° … 170°: the stroke covers 10° … 160°."""
    limits = [(-1.0, 1.0), (-0.5, 1.0), (math.radians(5.0), math.radians(170.0))]
    f = tmp_path / "wide.urdf"
    f.write_text(chain(["revolute", "revolute", "revolute"], limits=limits))
    hydraulics = str(path().with_name("hydroarm.hydraulics.toml"))
    proc = subprocess.run([sys.executable, "-m", "hydroarm.cli", "check-urdf", str(f), "--hydraulics", hydraulics],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith("hydroarm check-urdf: error: joint 3:")
    assert "covers 10.00° … 160.00°" in lines[0] and "5.00° … 10.00° and 160.00° … 170.00° uncovered" in lines[0]
    assert "machine:" in proc.stdout  # the summary was printed before the error


def test_hinge_through_straight_elbow_is_not_monotone(capsys, tmp_path):
    """Joint 3 limits −57° … 57° include q3 = 0, where J_a3 = 0 and the hinge law folds back."""
    f = tmp_path / "fold.urdf"
    f.write_text(chain(["revolute", "revolute", "revolute"], limits=[(-1.0, 1.0), (-0.5, 1.0), (-1.0, 1.0)]))
    assert main(["check-urdf", str(f)]) == 2
    err = capsys.readouterr().err
    assert "joint 3: the hinge law y(q3) of Eq. 3–4 is monotone only on 0° < q3 < 180°" in err
    assert "-57.30° … 0.00° uncovered" in err
