"""MeshCat views of the arm: a live view during a run, playback of a saved run as a scrubbable
animation, and a standalone HTML export.

Every view shows the arm from its URDF visuals (Pinocchio's ``MeshcatVisualizer``), a
translucent ghost at the reference pose, the end-effector traces (actual in orange, reference in
blue) and the payload as a steel cube at the end effector. See ``docs/viz.md``.
The matplotlib figures of results are in :mod:`hydroarm.viz.figures` (imported on demand).
"""

from hydroarm.viz.live import LiveView
from hydroarm.viz.playback import Playback, Trajectory, TrajectoryLike, build_animation, export_html, play
from hydroarm.viz.scene import STEEL_DENSITY, ArmScene, payload_side
from hydroarm.viz.server import MeshcatServer, ViewerError, decode_static_html

__all__ = [
    "ArmScene",
    "LiveView",
    "MeshcatServer",
    "Playback",
    "STEEL_DENSITY",
    "Trajectory",
    "TrajectoryLike",
    "ViewerError",
    "build_animation",
    "decode_static_html",
    "export_html",
    "payload_side",
    "play",
]
