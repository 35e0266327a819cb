"""``hydroarm check-urdf PATH [--hydraulics FILE]``: model summary, the machine (the arm with its
hydraulics: what each actuator covers and can do), and, for the paper's structure, Appendix A/B
vs Pinocchio. An actuator that cannot reach its joint's limits is an error (exit 2)."""

from __future__ import annotations

import argparse

import numpy as np

from hydroarm.analytic import PaperModel
from hydroarm.arm import Arm, load_arm
from hydroarm.commands._common import positive_int_arg
from hydroarm.errors import MachineError, UrdfError


def add_parser(sub) -> None:
    p = sub.add_parser("check-urdf", help="summarise a URDF and compare it with the paper's model",
                       description=__doc__)
    p.add_argument("path", help="URDF file")
    p.add_argument("--lock", action="append", default=[], metavar="JOINT=RAD",
                   help="lock a joint at an angle [rad] (repeatable), to reduce a bigger robot to 3 joints")
    p.add_argument("--payload", type=float, default=0.0, metavar="KG", help="payload at the end effector [kg]")
    p.add_argument("--states", type=positive_int_arg, default=200,
                   help="random states for the comparison (default 200)")
    p.add_argument("--hydraulics", metavar="FILE",
                   help="hydraulics TOML (default: <urdf stem>.hydraulics.toml beside the URDF, else the paper's)")
    p.set_defaults(func=run)


def _parse_lock(items: list[str]) -> dict[str, float]:
    lock = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            lock[name] = float(value) if sep else 0.0
        except ValueError:
            raise UrdfError(f"--lock {item!r}: expected JOINT=RADIANS") from None
    return lock


def paper_structure(arm: Arm) -> PaperModel | None:
    """The corrected :class:`PaperModel` with this arm's l1, l2, l3, m2, m3, or None if the arm's
    kinematics are not the paper's (yaw z, pitch y, pitch y, links along z)."""
    m = arm.model
    kinds = [m.joints[i].shortname() for i in (1, 2, 3)]
    if kinds != ["JointModelRZ", "JointModelRY", "JointModelRY"]:
        return None
    placements = [m.jointPlacements[i] for i in (1, 2, 3)] + [m.frames[arm.ee_frame_id].placement]
    if m.frames[arm.ee_frame_id].parentJoint != 3:
        return None
    for pl in placements:
        if not np.allclose(pl.rotation, np.eye(3)) or not np.allclose(pl.translation[:2], 0.0):
            return None
    masses = arm.link_masses
    names = arm.joint_names
    return PaperModel(
        "corrected",
        m2=masses[names[1]], m3=masses[names[2]] + arm.payload_kg,
        l1=placements[0].translation[2] + placements[1].translation[2],
        l2=placements[2].translation[2], l3=placements[3].translation[2],
        g=float(np.linalg.norm(m.gravity.linear)),
    )


def compare(arm: Arm, model: PaperModel, n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Largest |model − Pinocchio| of each element of M, C, G, FK, J0 over ``n`` random states
    within the limits (arrays of the terms' shapes)."""
    rng = np.random.default_rng(seed)
    worst = {"M": np.zeros((3, 3)), "C": np.zeros((3, 3)), "G": np.zeros(3), "FK": np.zeros(3), "J0": np.zeros((3, 3))}
    for _ in range(n):
        q = rng.uniform(arm.lower_limits, arm.upper_limits)
        v = rng.uniform(-2.0, 2.0, 3)
        pairs = {
            "M": (model.mass_matrix(q), arm.mass_matrix(q)),
            "C": (model.coriolis_matrix(q, v), arm.coriolis_matrix(q, v)),
            "G": (model.gravity(q), arm.gravity(q)),
            "FK": (model.ee_position(q), arm.ee_position(q)),
            "J0": (model.ee_jacobian(q), arm.ee_jacobian(q)),
        }
        for k, (a, b) in pairs.items():
            worst[k] = np.maximum(worst[k], np.abs(a - b))
    return worst


def _elements(worst: dict[str, np.ndarray]):
    """(label, value) for each element, e.g. ("m23", …), ("C31", …), ("g2", …), ("z", …)."""
    for i in range(3):
        for j in range(i, 3):
            yield f"m{i + 1}{j + 1}", worst["M"][i, j]
    for i in range(3):
        for j in range(3):
            yield f"C{i + 1}{j + 1}", worst["C"][i, j]
    for i in range(3):
        yield f"g{i + 1}", worst["G"][i]
    for i, axis in enumerate("xyz"):
        yield f"FK {axis}", worst["FK"][i]
    for i in range(3):
        for j in range(3):
            yield f"J0 {i + 1}{j + 1}", worst["J0"][i, j]


def print_machine(arm: Arm, urdf_name: str, hydraulics: str = "") -> MachineError | None:
    """Print the machine table: per joint, the range the actuator covers, the largest unloaded
    joint speed at full command and supply pressure, the largest torque and J_a over the URDF
    range. Returns the MachineError if an actuator does not cover its joint's limits."""
    from hydroarm.actuators import ArmActuators
    from hydroarm.actuators.hydraulics import check_covers, joint_figures
    from hydroarm.sim.machine import hydraulics_for

    path, name = hydraulics_for(urdf_name, hydraulics)
    acts = ArmActuators.from_file(path)
    lo, hi = arm.lower_limits, arm.upper_limits
    figs = joint_figures(acts, lo, hi)
    deg = np.degrees
    print(f"hydraulics  {path}")
    print(f"{'joint':<10}{'actuator':<10}{'covers [deg]':>18}{'URDF [deg]':>18}{'speed [rad/s]':>15}"
          f"{'(URDF)':>8}{'torque [N·m]':>14}{'(URDF)':>8}  J_a over the range")
    for i, f in enumerate(figs):
        kind = "rotary" if i < 2 else "cylinder"
        unit = "" if i < 2 else " [m/rad]"
        print(f"{'joint' + str(i + 1):<10}{kind:<10}{deg(f.covered[0]):>8.2f} … {deg(f.covered[1]):<7.2f}"
              f"{deg(lo[i]):>8.2f} … {deg(hi[i]):<7.2f}{f.max_speed:>15.4g}{arm.velocity_limits[i]:>8.3g}"
              f"{f.max_torque:>14.5g}{arm.effort_limits[i]:>8.5g}  {f.ja_range[0]:.4g} … {f.ja_range[1]:.4g}{unit}")
    print("speed: largest unloaded joint speed at full command and supply pressure over the URDF range; "
          "torque: stall torque (A1 Ps − A2 Pr) · max |J_a|")
    try:
        check_covers(acts, lo, hi, f"URDF {urdf_name}, hydraulics {name}")
    except MachineError as exc:
        print("machine: an actuator does not cover its joint's URDF limits (error below)")
        return exc
    print("machine: every actuator covers its joint's URDF limits")
    return None


def run(args: argparse.Namespace) -> int:
    arm = load_arm(args.path, payload_kg=args.payload, lock=_parse_lock(args.lock))
    deg = np.degrees
    print(f"URDF        {arm.urdf_path}")
    if arm.lock:
        print("locked      " + ", ".join(f"{k}={v:g} [rad]" for k, v in arm.lock.items()))
    print(f"end effector frame {arm.ee_frame!r}; payload {arm.payload_kg:g} [kg]")
    print(f"{'joint':<22}{'axis':<14}{'lower [deg]':>12}{'upper [deg]':>12}{'v max [rad/s]':>15}{'mass [kg]':>11}")
    masses = arm.link_masses
    for i, name in enumerate(arm.joint_names, start=1):
        axis = arm.model.joints[i].shortname().removeprefix("JointModel")
        print(f"{name:<22}{axis:<14}{deg(arm.lower_limits[i-1]):>12.2f}{deg(arm.upper_limits[i-1]):>12.2f}"
              f"{arm.velocity_limits[i-1]:>15.3g}{masses[name]:>11.4g}")
    total = sum(masses.values())
    print(f"total moving mass {total:.4g} [kg] (+ payload {arm.payload_kg:g} [kg])")
    mismatch = print_machine(arm, args.path, args.hydraulics or "")
    analytic(arm, args.states)
    if mismatch is not None:
        raise mismatch
    return 0


def analytic(arm: Arm, states: int) -> None:
    """Appendix A/B against Pinocchio, element by element, when the arm has the paper's structure."""
    model = paper_structure(arm)
    if model is None:
        print("structure: not the paper's (yaw z, pitch y, pitch y); no analytic comparison")
        return
    print(f"structure: the paper's arm, l1={model.l1:g} l2={model.l2:g} l3={model.l3:g} [m], "
          f"point masses m2={model.m2:g} m3={model.m3:g} [kg] for Appendix A")
    rows = {v: compare(arm, PaperModel(v, model.m2, model.m3, model.l1, model.l2, model.l3, model.g), states)
            for v in ("corrected", "printed")}
    print(f"Appendix A/B vs Pinocchio, element by element, max |difference| over {states} random states"
          f" (docs/paper-notes.md explains each disagreement):")
    print(f"{'term':<8}{'corrected':>12}{'printed':>12}  printed")
    corrected = dict(_elements(rows["corrected"]))
    for label, value in _elements(rows["printed"]):
        verdict = "agrees" if value <= 1e-9 else "differs"
        print(f"{label:<8}{corrected[label]:>12.2e}{value:>12.2e}  {verdict}")
    agree = all(float(v.max()) <= 1e-9 for v in rows["corrected"].values())
    print("corrected model " + ("equals Pinocchio (<= 1e-9)" if agree else
          "differs: this URDF's inertia is not Appendix A's point masses (see docs/paper-notes.md)"))
