"""The arm's MeshCat scene: the robot, a translucent ghost of the reference, the end-effector
traces and the payload box, drawn live or recorded into a MeshCat animation.

The robot and the ghost are two ``pinocchio.visualize.MeshcatVisualizer`` instances on the arm's
URDF visual model (the ghost with one translucent colour), each with its own ``pin.Data`` so
drawing never touches ``arm.data``. Scene paths, under the visualizer's root ``/meshcat``:

- ``hydroarm/robot/visuals/G``: each visual geometry ``G`` of the arm (Pinocchio names it
  ``<link>_<k>``), placed at the actual pose ``q``;
- ``hydroarm/ghost/visuals/G``: the same geometries at the reference pose ``q_ref``, translucent;
- ``hydroarm/trace/actual/cN``: the end-effector path, polyline chunks ``c0``, ``c1``, ... (orange);
- ``hydroarm/trace/reference/cN``: the reference end-effector path (blue);
- ``/Grid`` (MeshCat's floor grid): moved :data:`FLOOR_DROP` below the base, under the arm;
- ``hydroarm/payload``: a unit cube scaled to a steel cube of the payload's mass (side
  (m / ρ)^(1/3), ρ = 7850 [kg/m³]) at the end-effector frame; hidden at 0 [kg].
"""

from __future__ import annotations

import contextlib
from collections import deque

import numpy as np
import pinocchio as pin

__all__ = ["ArmScene", "STEEL_DENSITY", "payload_side"]

STEEL_DENSITY = 7850.0  # [kg/m³] the payload box is a steel cube of the payload's mass

ROOT = "hydroarm"
ROBOT = f"{ROOT}/robot"
GHOST = f"{ROOT}/ghost"
TRACE = f"{ROOT}/trace"
TRACE_ACTUAL = f"{TRACE}/actual"
TRACE_REFERENCE = f"{TRACE}/reference"
PAYLOAD = f"{ROOT}/payload"

GHOST_RGBA = (0.3, 0.6, 1.0, 0.4)
ACTUAL_COLOR = 0xE4572E  # orange-red
REFERENCE_COLOR = 0x1F6FD6  # blue, the ghost's hue
PAYLOAD_COLOR = 0x4A525A  # steel grey
CHUNK_POINTS = 64  # points per trace chunk: the live view re-sends only the newest chunk
_HIDDEN_SCALE = 1e-6  # a zero-mass payload box in an animation: hidden and shrunk
FLOOR_DROP = 0.005  # [m] MeshCat's floor grid is drawn this far below the base (z = 0)


def _translation(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def payload_side(kg: float) -> float:
    """Side [m] of a steel cube of mass ``kg`` [kg]: (m / ρ)^(1/3); 0 for no payload."""
    return float(np.cbrt(max(float(kg), 0.0) / STEEL_DENSITY))


class _Trace:
    """A bounded polyline drawn as chunks of at most CHUNK_POINTS points (consecutive chunks
    share their end point, so the line is unbroken); the oldest chunks are deleted first."""

    def __init__(self, path: str, color: int, max_points: int) -> None:
        self.path = path
        self.color = color
        self.max_chunks = 1 + -(-int(max_points) // (CHUNK_POINTS - 1))  # keeps >= max_points
        self.chunks: deque[int] = deque()  # indices of the chunks in the scene
        self.points: list[np.ndarray] = []  # the newest chunk's points
        self.finished: list[tuple[int, np.ndarray]] = []  # full chunks still to send
        self.next_index = 0
        self.dirty = False

    def append(self, p: np.ndarray) -> None:
        if len(self.points) >= CHUNK_POINTS or not self.chunks:
            if self.dirty and len(self.points) >= 2:  # a full chunk not sent yet: send it whole
                self.finished.append((self.chunks[-1], np.array(self.points)))
            last = self.points[-1] if self.points else None
            self.chunks.append(self.next_index)
            self.next_index += 1
            self.points = [] if last is None else [last]
        self.points.append(np.array(p, np.float32))
        self.dirty = True

    def flush(self, vis) -> None:
        """Send the chunks changed since the last flush, and delete chunks beyond the bound."""
        for index, points in self.finished:
            if index in self.chunks:
                vis[f"{self.path}/c{index}"].set_object(_polyline(points, self.color))
        self.finished.clear()
        while len(self.chunks) > self.max_chunks:
            vis[f"{self.path}/c{self.chunks.popleft()}"].delete()
        if self.dirty and len(self.points) >= 2:
            vis[f"{self.path}/c{self.chunks[-1]}"].set_object(_polyline(np.array(self.points), self.color))
        self.dirty = False

    def clear(self, vis) -> None:
        vis[self.path].delete()
        self.chunks.clear()
        self.finished.clear()
        self.points = []
        self.dirty = False


def _batch(vis):
    """The window's batch() when it has one (this package's server), else a no-op context."""
    batch = getattr(vis.window, "batch", None)
    return batch() if batch is not None else contextlib.nullcontext()


def _polyline(points: np.ndarray, color: int):
    import meshcat.geometry as mg

    return mg.Line(mg.PointsGeometry(np.ascontiguousarray(points.T, np.float32)),
                   mg.LineBasicMaterial(color=color))


class ArmScene:
    """The arm, its ghost, traces and payload in one MeshCat visualizer ``vis``.

    ``trace_points`` bounds each live trace (older points are dropped). Methods that send to
    the server raise whatever the meshcat connection raises (``zmq.Again`` on a timeout).
    """

    def __init__(self, arm, vis, trace_points: int = 1200) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        self.arm = arm
        self.vis = vis
        self.model = arm.model
        self.ee_frame_id = arm.ee_frame_id
        visual_model = arm.visual_model
        self.robot = MeshcatVisualizer(self.model, None, visual_model)
        self.ghost = MeshcatVisualizer(self.model, None, visual_model)
        self._trace_data = self.model.createData()
        self.traces = (_Trace(TRACE_ACTUAL, ACTUAL_COLOR, trace_points),
                       _Trace(TRACE_REFERENCE, REFERENCE_COLOR, trace_points))
        self._last_q = None
        self._last_q_ref = None
        self._payload_visible = None
        self._load(vis)

    # ---- setup ------------------------------------------------------------------------------
    def _load(self, vis) -> None:
        import meshcat.geometry as mg

        with _batch(vis):
            for viz, root, color in ((self.robot, ROBOT, None), (self.ghost, GHOST, list(GHOST_RGBA))):
                viz.initViewer(viewer=vis)
                viz.loadViewerModel(rootNodeName=root, visual_color=color)
            vis[PAYLOAD].set_object(mg.Box([1.0, 1.0, 1.0]), mg.MeshPhongMaterial(color=PAYLOAD_COLOR))
            # MeshCat's floor grid lies in z = 0, the plane of the base plate's underside, and shows
            # through it there: lowered by FLOOR_DROP it stays under the whole arm
            vis["/Grid"].set_transform(_translation(0.0, 0.0, -FLOOR_DROP))
            self._set_camera(vis)

    def _set_camera(self, vis) -> None:
        """Look at the arm from the front-right and above; MeshCat 0.3.2 orbits the origin."""
        reach = float(np.linalg.norm(self.ee_placement(np.zeros(self.model.nq)).translation)) or 1.0
        eye = reach * np.array([1.0, -1.15, 1.1])  # [m] in the base frame
        vis["/Cameras/default"].set_transform(np.eye(4))
        # the camera node is y-up: a base-frame point (x, y, z) is (x, z, -y) there
        vis["/Cameras/default/rotated/<object>"].set_property("position", [eye[0], eye[2], -eye[1]])

    # ---- live drawing -----------------------------------------------------------------------
    def ee_placement(self, q) -> pin.SE3:
        """End-effector placement at ``q`` (a copy), from the scene's own ``pin.Data``."""
        pin.framesForwardKinematics(self.model, self._trace_data, np.asarray(q, float))
        return self._trace_data.oMf[self.ee_frame_id].copy()

    def add_trace_points(self, q, q_ref) -> None:
        """Append the end-effector positions at ``q`` and ``q_ref`` to the traces (not sent)."""
        self.traces[0].append(self.ee_placement(q).translation)
        self.traces[1].append(self.ee_placement(q_ref).translation)

    def show(self, q, q_ref, payload_kg: float, traces: bool = True) -> None:
        """Place robot, ghost and payload, and (if ``traces``) send the traces' newest points;
        all in one request."""
        with _batch(self.vis):
            self._show(q, q_ref, payload_kg, traces)

    def _show(self, q, q_ref, payload_kg: float, traces: bool) -> None:
        q = np.asarray(q, float)
        q_ref = np.asarray(q_ref, float)
        if self._last_q is None or not np.array_equal(q, self._last_q):
            self.robot.display(q)
            self._last_q = q.copy()
        if self._last_q_ref is None or not np.array_equal(q_ref, self._last_q_ref):
            self.ghost.display(q_ref)
            self._last_q_ref = q_ref.copy()
        side = payload_side(payload_kg)
        visible = side > 0.0
        if visible:
            self.vis[PAYLOAD].set_transform(self._payload_matrix(self.ee_placement(q), side))
        if visible != self._payload_visible:  # properties pile up in the server: send changes only
            self.vis[PAYLOAD].set_property("visible", visible)
            self._payload_visible = visible
        if traces:
            for trace in self.traces:
                trace.flush(self.vis)

    def upload_traces(self) -> None:
        """Send the traces' points not sent yet."""
        with _batch(self.vis):
            for trace in self.traces:
                trace.flush(self.vis)

    def clear_traces(self) -> None:
        with _batch(self.vis):
            for trace in self.traces:
                trace.clear(self.vis)

    @staticmethod
    def _payload_matrix(placement: pin.SE3, side: float) -> np.ndarray:
        T = placement.homogeneous.copy()
        T[:3, :3] *= side
        return T

    # ---- animation --------------------------------------------------------------------------
    def record(self, animation, frames: list[tuple[np.ndarray, np.ndarray, float]]) -> None:
        """Record ``frames`` (each ``(q, q_ref, payload_kg)``, frame k at key time k) into the
        meshcat ``animation``, and draw the static parts (the full traces, split in chunks that
        appear as the end effector reaches them; the pose of frame 0)."""
        if not frames:
            return
        vis = self.vis
        ee = np.empty((len(frames), 2, 3))
        try:
            for k, (q, q_ref, kg) in enumerate(frames):
                frame = animation.at_frame(vis, k)
                self.robot.viewer = frame  # Pinocchio's display() then records instead of sending
                self.ghost.viewer = frame
                self.robot.display(q)
                self.ghost.display(q_ref)
                placement = self.ee_placement(q)
                ee[k, 0] = placement.translation
                ee[k, 1] = self.ee_placement(q_ref).translation
                side = payload_side(kg)
                node = frame[PAYLOAD]
                node.set_transform(placement.homogeneous)
                s = side if side > 0.0 else _HIDDEN_SCALE
                node.set_property("scale", "vector3", [s, s, s])
                node.set_property("visible", "boolean", side > 0.0)
        finally:
            self.robot.viewer = vis
            self.ghost.viewer = vis
        self._prune_constant_clips(animation)
        # static state = frame 0, so a pruned clip and a page before playback agree
        q0, q_ref0, kg0 = frames[0]
        self._last_q = self._last_q_ref = None
        self.show(q0, q_ref0, kg0)
        with _batch(vis):
            self._record_traces(animation, ee)

    def _record_traces(self, animation, ee: np.ndarray) -> None:
        n = len(ee)
        per_chunk = max(2, -(-n // 200))  # at most ~200 chunks per trace
        for j, (path, color) in enumerate(((TRACE_ACTUAL, ACTUAL_COLOR), (TRACE_REFERENCE, REFERENCE_COLOR))):
            self.vis[path].delete()
            for c, start in enumerate(range(0, n - 1, per_chunk)):
                stop = min(start + per_chunk, n - 1)  # chunk covers frames start..stop
                node = self.vis[f"{path}/c{c}"]
                node.set_object(_polyline(ee[start:stop + 1, j], color))
                node.set_property("visible", False)
                frame0 = animation.at_frame(self.vis, 0)[f"{path}/c{c}"]
                frame0.set_property("visible", "boolean", False)
                animation.at_frame(self.vis, stop)[f"{path}/c{c}"].set_property("visible", "boolean", True)

    @staticmethod
    def _prune_constant_clips(animation) -> None:
        """Drop clips whose every track holds one value (e.g. the fixed pedestal): less to embed."""
        for path in list(animation.clips):
            tracks = animation.clips[path].tracks.values()
            if all(all(np.allclose(v, t.values[0]) for v in t.values) for t in tracks):
                del animation.clips[path]
