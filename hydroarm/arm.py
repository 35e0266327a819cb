"""The rigid arm: a URDF parsed and validated by yourdfpy, its dynamics computed by Pinocchio.

:func:`load_arm` accepts any URDF whose movable joints form a serial chain of three revolute
joints (fixed joints allowed), or a bigger robot reduced to three joints by locking the others.
:class:`Arm` gives the terms of the paper's Eq. 1, ``M(q) q̈ + C(q, q̇) q̇ + G(q) = τ + τ_load``:
the mass matrix (CRBA), the Christoffel-consistent Coriolis matrix (so Ṁ − 2C is skew), the
gravity torque, inverse (RNEA) and forward (ABA) dynamics, the end-effector position and linear
Jacobian in the base frame, a bounded position IK, and a payload point mass at the end-effector
frame that can be changed in place during a simulation.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from hydroarm.errors import ParameterError, ReachabilityError, UrdfError

__all__ = ["Arm", "load_arm", "example_robot_urdf"]

_EE_FRAME_NAMES = ("ee_link", "tool0", "ee", "end_effector", "tcp")


def _default_urdf() -> Path:
    from hydroarm import urdf

    return urdf.path()


def example_robot_urdf(relative: str) -> Path:
    """Path of a URDF shipped by the ``example-robot-data`` package, e.g.
    ``"ur_description/urdf/ur5_robot.urdf"``.

    Version 6 installs its files under ``<prefix>/share/example-robot-data/robots`` and has no
    Python loader; the prefix is found from the installed distribution's file list, so no
    site-packages path is hard-coded.
    """
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError as exc:
        raise UrdfError("the example-robot-data package is not installed") from exc
    for f in dist.files or ():
        posix = f.as_posix()
        if posix.endswith("robots/" + relative):
            return Path(dist.locate_file(f)).resolve()
    raise UrdfError(f"example-robot-data ships no file robots/{relative}")


def example_robot_package_dirs() -> list[str]:
    """Folders that resolve ``package://`` mesh paths of example-robot-data URDFs."""
    try:
        robots = example_robot_urdf("ur_description/urdf/ur5_robot.urdf").parents[2]
    except UrdfError:
        return []
    return [str(robots), str(robots.parent), str(robots.parent.parent)]


@dataclass(frozen=True)
class _Joint:
    name: str
    type: str
    parent: str
    child: str
    lower: float | None
    upper: float | None


@dataclass(frozen=True)
class _Structure:
    """What :func:`load_arm` reads of a URDF besides Pinocchio's model: the joints and each link's
    mass (0.0 where the URDF gives none), from a file yourdfpy parsed and validated."""

    joints: tuple[_Joint, ...]
    masses: dict[str, float]

    def to_json(self) -> str:
        return json.dumps({"joints": [list(j.__dict__.values()) for j in self.joints], "masses": self.masses})

    @classmethod
    def from_json(cls, text: str) -> _Structure:
        d = json.loads(text)
        return cls(tuple(_Joint(*j) for j in d["joints"]), {str(k): float(v) for k, v in d["masses"].items()})


#: URDF structures already read by this process, by (path, size, mtime)
_STRUCTURES: dict[tuple, _Structure] = {}


def _urdf_cache_file(data: bytes) -> Path | None:
    """Where the structure of a validated URDF with these bytes is kept: importing yourdfpy (and
    trimesh and scipy.spatial under it) costs about a second per process, so a file validated
    once is not parsed again by later processes. The key is the file's content and yourdfpy's
    version; None when there is no user cache folder."""
    import hashlib
    from importlib.metadata import PackageNotFoundError, version

    from hydroarm._jit_cache import _user_cache

    try:
        tag = version("yourdfpy")
    except PackageNotFoundError:
        tag = "?"
    key = hashlib.sha256(tag.encode() + b"\0" + data).hexdigest()[:32]
    try:
        return _user_cache() / "hydroarm" / "urdf" / f"{key}.json"
    except (OSError, RuntimeError):
        return None


def _read_structure(path: Path) -> _Structure:
    """The joints and link masses of ``path``, validated with yourdfpy (a one-line UrdfError on
    any failure); a file whose bytes were validated before is read from the cache."""
    if not path.is_file():
        raise UrdfError(f"{path}: no such URDF file")
    st = path.stat()
    memo = (str(path), st.st_size, st.st_mtime_ns)
    if memo in _STRUCTURES:
        return _STRUCTURES[memo]
    data = path.read_bytes()
    cached = _urdf_cache_file(data)
    structure = None
    if cached is not None and cached.is_file():
        try:
            structure = _Structure.from_json(cached.read_text())
        except (OSError, ValueError, KeyError, TypeError):
            structure = None  # a damaged entry: parse again and rewrite it
    if structure is None:
        structure = _structure_of(_parse_urdf(path))
        if cached is not None:
            try:
                cached.parent.mkdir(parents=True, exist_ok=True)
                tmp = cached.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_text(structure.to_json())
                os.replace(tmp, cached)
            except OSError:
                pass  # a read-only cache: parse each time
    _STRUCTURES[memo] = structure
    return structure


def _structure_of(robot) -> _Structure:
    joints = []
    for j in robot.robot.joints:
        lim = j.limit
        lower = None if lim is None or lim.lower is None else float(lim.lower)
        upper = None if lim is None or lim.upper is None else float(lim.upper)
        joints.append(_Joint(j.name, j.type, j.parent, j.child, lower, upper))
    masses = {}
    for lk in robot.robot.links:
        m = lk.inertial.mass if lk.inertial is not None and lk.inertial.mass is not None else 0.0
        masses[lk.name] = float(m)
    return _Structure(tuple(joints), masses)


def _parse_urdf(path: Path):
    """Parse and validate with yourdfpy; a one-line UrdfError on any failure."""
    import yourdfpy
    from lxml import etree

    try:  # strict XML first: yourdfpy's parser silently recovers from broken XML
        root = etree.parse(str(path), etree.XMLParser(recover=False)).getroot()
    except (etree.XMLSyntaxError, OSError) as exc:
        raise UrdfError(f"{path}: malformed URDF: {str(exc).splitlines()[0]}") from None
    if root.tag != "robot":
        raise UrdfError(f"{path}: malformed URDF: root element is <{root.tag}>, expected <robot>")
    try:
        robot = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
    except Exception as exc:  # noqa: BLE001 - lxml and yourdfpy raise many types; all mean a bad file
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise UrdfError(f"{path}: malformed URDF: {msg}") from None
    if not robot.validate():
        raise UrdfError(f"{path}: invalid URDF: {'; '.join(map(str, robot.errors))}")
    return robot


def _check_structure(path: Path, robot: _Structure, lock: Mapping[str, float]) -> list[str]:
    """Return the names of the three free joints; raise UrdfError if the chain does not fit."""
    joints = robot.joints
    by_name = {j.name: j for j in joints}
    for name in lock:
        if name not in by_name:
            raise UrdfError(f"{path}: cannot lock unknown joint {name!r}; joints: {', '.join(by_name)}")
    movable = [j for j in joints if j.type != "fixed" and j.name not in lock]
    for j in movable:
        if j.type in ("prismatic", "continuous", "floating", "planar"):
            raise UrdfError(
                f"{path}: joint {j.name!r} is {j.type}; hydroarm needs revolute joints (lock it or change the URDF)"
            )
        if j.type != "revolute":
            raise UrdfError(f"{path}: joint {j.name!r} has unsupported type {j.type!r}")
    if len(movable) != 3:
        raise UrdfError(
            f"{path}: need exactly 3 movable revolute joints, found {len(movable)}"
            f" ({', '.join(j.name for j in movable) or 'none'}); lock the others with lock={{name: angle}}"
        )
    # serial chain: each free joint must be an ancestor of the next one
    parent_joint_of_link = {j.child: j for j in joints}

    def ancestors(joint) -> list[str]:
        out, link = [], joint.parent
        while link in parent_joint_of_link:
            pj = parent_joint_of_link[link]
            out.append(pj.name)
            link = pj.parent
        return out

    names = {j.name for j in movable}
    ordered = sorted(movable, key=lambda j: len([a for a in ancestors(j) if a in names]))
    for k, j in enumerate(ordered):
        if [a for a in ancestors(j) if a in names] != [o.name for o in reversed(ordered[:k])]:
            raise UrdfError(f"{path}: the movable joints {sorted(names)} do not form a serial chain")
    # every free joint must move some mass, else the dynamics are undefined
    children: dict[str, list[str]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j.child)
    masses = robot.masses
    for name, m in masses.items():
        if not (np.isfinite(m) and m >= 0.0):
            raise UrdfError(f"{path}: link {name!r} has mass {m:g} [kg]; a mass must be finite and >= 0")

    def subtree_mass(link: str) -> float:
        return masses.get(link, 0.0) + sum(subtree_mass(c) for c in children.get(link, ()))

    for j in ordered:
        if subtree_mass(j.child) <= 0.0:
            raise UrdfError(
                f"{path}: joint {j.name!r} moves no mass (link {j.child!r} and its children have zero mass);"
                " its dynamics are undefined"
            )
    return [j.name for j in ordered]


class Arm:
    """A 3-joint serial arm on Pinocchio, with a payload point mass at the end-effector frame.

    Build with :func:`load_arm`. All methods take and return numpy arrays of shape (3,) or (3, 3)
    in SI units: q [rad], v [rad/s], a [rad/s²], tau [N·m], positions [m].
    """

    def __init__(self, model: pin.Model, urdf_path: Path, ee_frame: str, lock: Mapping[str, float],
                 geometry_builder=None) -> None:
        if model.nq != 3 or model.nv != 3:
            raise UrdfError(f"{urdf_path}: reduced model has nq={model.nq}, nv={model.nv}; need 3")
        self.model = model
        self.data = model.createData()
        self.urdf_path = Path(urdf_path)
        self.lock = dict(lock)
        if not model.existFrame(ee_frame):
            valid = ", ".join(f.name for f in model.frames if f.name != "universe")
            raise UrdfError(f"{urdf_path}: no frame {ee_frame!r} for the end effector; frames: {valid}")
        self.ee_frame = ee_frame
        self.ee_frame_id = model.getFrameId(ee_frame)
        frame = model.frames[self.ee_frame_id]
        self._payload_joint = frame.parentJoint
        self._payload_point = frame.placement.translation.copy()
        self._base_inertia = model.inertias[self._payload_joint].copy()
        self._payload_kg = 0.0
        self._geometry_builder = geometry_builder
        self._visual_model = None

    # ---- description ------------------------------------------------------------------------
    @property
    def joint_names(self) -> list[str]:
        """Names of the three free joints, base to tip."""
        return list(self.model.names[1:])

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower joint limits [rad]."""
        return self.model.lowerPositionLimit.copy()

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper joint limits [rad]."""
        return self.model.upperPositionLimit.copy()

    @property
    def velocity_limits(self) -> np.ndarray:
        """Joint velocity limits [rad/s] from the URDF."""
        return self.model.velocityLimit.copy()

    @property
    def effort_limits(self) -> np.ndarray:
        """Joint effort limits [N·m] from the URDF."""
        return self.model.effortLimit.copy()

    @property
    def link_masses(self) -> dict[str, float]:
        """Mass [kg] carried by each free joint's body (locked links merged, payload excluded)."""
        masses = {}
        for i, name in enumerate(self.model.names[1:], start=1):
            inertia = self._base_inertia if i == self._payload_joint else self.model.inertias[i]
            masses[name] = float(inertia.mass)
        return masses

    @property
    def visual_model(self) -> pin.GeometryModel:
        """Pinocchio visual geometry of the (reduced) arm, built on first use."""
        if self._visual_model is None:
            if self._geometry_builder is None:
                raise UrdfError(f"{self.urdf_path}: no visual geometry available")
            self._visual_model = self._geometry_builder()
        return self._visual_model

    # ---- payload ----------------------------------------------------------------------------
    @property
    def payload_kg(self) -> float:
        """Payload point mass at the end-effector frame [kg]."""
        return self._payload_kg

    def set_payload(self, kg: float) -> None:
        """Put a point mass of ``kg`` at the end-effector frame (replaces the previous payload).

        Changes the model in place: one spatial-inertia addition, cheap enough to call between
        integration steps.
        """
        kg = float(kg)
        if not np.isfinite(kg) or kg < 0.0:
            raise ParameterError(f"payload mass must be finite and >= 0 [kg], got {kg!r}")
        payload = pin.Inertia(kg, self._payload_point, np.zeros((3, 3)))
        self.model.inertias[self._payload_joint] = self._base_inertia + payload
        self._payload_kg = kg

    # ---- dynamics (Eq. 1) -------------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """Joint-space inertia matrix M(q) [kg·m²] (CRBA, symmetrised)."""
        M = pin.crba(self.model, self.data, np.asarray(q, float)).copy()  # upper triangle filled
        M[1, 0], M[2, 0], M[2, 1] = M[0, 1], M[0, 2], M[1, 2]
        return M

    def coriolis_matrix(self, q, v) -> np.ndarray:
        """Coriolis/centrifugal matrix C(q, q̇) [N·m·s] in Christoffel form (Ṁ − 2C skew)."""
        return pin.computeCoriolisMatrix(self.model, self.data, np.asarray(q, float), np.asarray(v, float)).copy()

    def gravity(self, q) -> np.ndarray:
        """Gravity torque G(q) [N·m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, float)).copy()

    def nonlinear_effects(self, q, v) -> np.ndarray:
        """C(q, q̇) q̇ + G(q) [N·m]."""
        return pin.nonLinearEffects(self.model, self.data, np.asarray(q, float), np.asarray(v, float)).copy()

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """τ = M q̈ + C q̇ + G [N·m] (RNEA)."""
        return pin.rnea(self.model, self.data, np.asarray(q, float), np.asarray(v, float), np.asarray(a, float)).copy()

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """q̈ = M⁻¹ (τ − C q̇ − G) [rad/s²] (ABA)."""
        return pin.aba(self.model, self.data, np.asarray(q, float), np.asarray(v, float), np.asarray(tau, float)).copy()

    # ---- kinematics (Appendix B) ------------------------------------------------------------
    def ee_position(self, q) -> np.ndarray:
        """End-effector position in the base frame [m]."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        return self.data.oMf[self.ee_frame_id].translation.copy()

    def ee_jacobian(self, q) -> np.ndarray:
        """Linear part of the end-effector Jacobian J0 in the base frame [m/rad], shape (3, 3)."""
        J = pin.computeFrameJacobian(
            self.model, self.data, np.asarray(q, float), self.ee_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return J[:3].copy()

    def ik(self, p, q0=None, tol: float = 1e-12) -> np.ndarray:
        """Joint angles that put the end effector at ``p`` [m], within the joint limits.

        Bounded least squares (scipy, trust-region reflective) from ``q0`` (default: mid-range)
        and, if that fails, from a grid of starts; the solution nearest ``q0`` among converged
        ones is returned. Raises :class:`ReachabilityError` when no start reaches ``p``.
        """
        from scipy.optimize import least_squares

        p = np.asarray(p, float)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ReachabilityError(f"IK target must be 3 finite numbers [m], got {p!r}")
        lo, hi = self.lower_limits, self.upper_limits
        mid = 0.5 * (lo + hi)
        q0 = mid if q0 is None else np.clip(np.asarray(q0, float), lo, hi)

        def residual(q):
            return self.ee_position(q) - p

        def jac(q):
            return self.ee_jacobian(q)

        starts = [q0] + [lo + (hi - lo) * np.array(f) for f in
                         ((0.5, 0.3, 0.3), (0.5, 0.7, 0.7), (0.2, 0.5, 0.5),
                          (0.8, 0.5, 0.5), (0.5, 0.2, 0.8), (0.5, 0.8, 0.2))]
        best, best_err = None, np.inf
        for s in starts:
            s = np.clip(s, lo + 1e-9, hi - 1e-9)
            sol = least_squares(residual, s, jac=jac, bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15, method="trf")
            err = float(np.linalg.norm(residual(sol.x)))
            if err <= max(tol, 1e-12) * 10 or err < 1e-10:
                return sol.x
            if err < best_err:
                best, best_err = sol.x, err
        raise ReachabilityError(
            f"point {np.array2string(p, precision=4)} [m] is not reachable within the joint limits"
            f" (closest miss {best_err:.4g} [m] at q={np.array2string(best, precision=3)} [rad])"
        )


def load_arm(
    urdf: str | Path | None = None,
    payload_kg: float = 0.0,
    lock: Mapping[str, float] | None = None,
    joints: Sequence[str] | None = None,
    ee_frame: str | None = None,
) -> Arm:
    """Load a 3-joint arm from a URDF (default: the shipped paper arm ``urdf/hydroarm.urdf``).

    ``lock`` maps joint names to the angles [rad] they are locked at; ``joints`` instead names
    the three joints to keep (every other movable joint is locked at 0 or the nearest limit).
    ``ee_frame`` names the payload/end-effector frame (default: the first of ee_link, tool0, ee,
    end_effector, tcp that exists, else the last free joint's child link).
    """
    path = Path(urdf).expanduser().resolve() if urdf is not None else _default_urdf()
    robot = _read_structure(path)
    lock = dict(lock or {})
    if joints is not None:
        joints = list(joints)
        movable = [j.name for j in robot.joints if j.type != "fixed"]
        unknown = [j for j in joints if j not in movable]
        if unknown:
            raise UrdfError(f"{path}: unknown joints {unknown}; movable joints: {', '.join(movable)}")
        for j in robot.joints:
            if j.type != "fixed" and j.name not in joints and j.name not in lock:
                lo = j.lower if j.lower is not None else 0.0
                hi = j.upper if j.upper is not None else 0.0
                lock[j.name] = float(np.clip(0.0, lo, hi)) if lo <= hi else 0.0
    free = _check_structure(path, robot, lock)
    try:
        full = pin.buildModelFromUrdf(str(path))
    except Exception as exc:  # noqa: BLE001 - Pinocchio's C++ errors arrive as several types
        raise UrdfError(f"{path}: Pinocchio cannot build the model: {str(exc).splitlines()[0]}") from None
    q_ref = pin.neutral(full)
    lock_ids = []
    for name, angle in lock.items():
        jid = full.getJointId(name)
        if jid >= full.njoints:  # fixed in Pinocchio too
            continue
        q_ref[full.joints[jid].idx_q] = float(angle)
        lock_ids.append(jid)
    model = pin.buildReducedModel(full, sorted(lock_ids), q_ref) if lock_ids else full
    if list(model.names[1:]) != free:
        raise UrdfError(f"{path}: Pinocchio's joint order {list(model.names[1:])} differs from the chain {free}")

    if ee_frame is None:
        ee_frame = next((n for n in _EE_FRAME_NAMES if model.existFrame(n)), None)
        if ee_frame is None:
            last = [j for j in robot.joints if j.name == free[-1]][0]
            ee_frame = last.child

    def build_visual() -> pin.GeometryModel:
        geom = pin.buildGeomFromUrdf(full, str(path), pin.GeometryType.VISUAL,
                                     package_dirs=[str(path.parent), *example_robot_package_dirs()])
        if lock_ids:
            _, geom = pin.buildReducedModel(full, geom, sorted(lock_ids), q_ref)
        return geom

    arm = Arm(model, path, ee_frame, lock, geometry_builder=build_visual)
    if payload_kg:
        arm.set_payload(payload_kg)
    return arm
