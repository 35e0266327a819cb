"""The live view: what the MeshCat server's scene tree holds after updates (read back from the
server with ``MeshcatServer.scene()``, the commands it replays to a browser), frame-rate
decimation, real-time pacing, and that a failing viewer never stops a run."""

from __future__ import annotations

import time
import warnings

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from hydroarm.viz import LiveView, MeshcatServer, payload_side
from hydroarm.viz import server as server_module

from hydroarm.errors import ParameterError

from .conftest import free_port, sine_q

ROBOT = "/meshcat/hydroarm/robot/visuals/"
GHOST = "/meshcat/hydroarm/ghost/visuals/"
PAYLOAD = "/meshcat/hydroarm/payload"


def latest(scene, kind, path):
    """The last command of type ``kind`` at ``path`` in the server's scene."""
    found = [c for c in scene if c["type"] == kind and c["path"] == path]
    assert found, f"no {kind} at {path}; paths: {sorted({c['path'] for c in scene})}"
    return found[-1]


def matrix(cmd) -> np.ndarray:
    return np.array(cmd["matrix"], float).reshape(4, 4).T  # meshcat sends column-major


def geometry_placements(arm, q) -> dict[str, np.ndarray]:
    """Each visual geometry's world placement at q, from a fresh Pinocchio data."""
    model, geom = arm.model, arm.visual_model
    data, gdata = model.createData(), geom.createData()
    pin.forwardKinematics(model, data, np.asarray(q, float))
    pin.updateGeometryPlacements(model, data, geom, gdata)
    return {g.name: gdata.oMg[i].homogeneous for i, g in enumerate(geom.geometryObjects)}


def run_view(view, q_of, n_steps, dt=1e-3, kg=3.0, t0=0.0):
    for k in range(n_steps):
        t = t0 + k * dt
        view.update(t, q_of(t), q_of(t + 0.2), kg)


@pytest.fixture(params=["server draws", "thread draws"])
def view(request, paper_arm):
    """A LiveView drawing in the server it started, or from a thread into an external server."""
    if request.param == "server draws":
        v = LiveView(paper_arm, port=free_port(), realtime=False)
        yield v
        v.close()
    else:
        with MeshcatServer(port=free_port()) as external:
            v = LiveView(paper_arm, zmq_url=external.zmq_url, realtime=False)
            yield v
            v.close()


def test_scene_holds_links_ghost_traces_and_payload_at_the_right_places(view, paper_arm):
    q_of = lambda t: sine_q(t)  # noqa: E731
    run_view(view, q_of, 300)
    q, q_ref = q_of(1.0), q_of(1.2)
    view.update(1.0, q, q_ref, 3.0, force=True)
    assert view.flush(), "the frames were not drawn"
    scene = view.server.scene()
    paths = {c["path"] for c in scene}
    # every URDF link with visuals is drawn, once as the robot and once as the ghost
    urdf = yourdfpy.URDF.load(str(paper_arm.urdf_path), build_scene_graph=False, load_meshes=False)
    for link in urdf.robot.links:
        for k in range(len(link.visuals)):
            assert f"{ROBOT}{link.name}_{k}" in paths and f"{GHOST}{link.name}_{k}" in paths, link.name
    # the robot at q and the ghost at q_ref, as Pinocchio's forward kinematics puts them
    for name, T in geometry_placements(paper_arm, q).items():
        np.testing.assert_allclose(matrix(latest(scene, "set_transform", ROBOT + name)), T, atol=1e-6, err_msg=name)
    for name, T in geometry_placements(paper_arm, q_ref).items():
        np.testing.assert_allclose(matrix(latest(scene, "set_transform", GHOST + name)), T, atol=1e-6, err_msg=name)
    # the ghost is translucent, the robot is not
    ghost_material = latest(scene, "set_object", GHOST + "link2_0")["object"]["materials"][0]
    assert ghost_material["transparent"] and ghost_material["opacity"] < 0.6
    assert not latest(scene, "set_object", ROBOT + "link2_0")["object"]["materials"][0]["transparent"]
    # the payload: a cube at the end effector, side of a 3 kg steel cube
    T = matrix(latest(scene, "set_transform", PAYLOAD))
    np.testing.assert_allclose(T[:3, 3], paper_arm.ee_position(q), atol=1e-6)
    side = np.cbrt(3.0 / 7850.0)
    np.testing.assert_allclose(np.linalg.norm(T[:3, :3], axis=0), [side] * 3, rtol=1e-6)
    assert latest(scene, "set_property", PAYLOAD)["value"] is True
    # the traces: polylines whose newest point is the end effector at q and at q_ref
    for trace, qq in (("actual", q), ("reference", q_ref)):
        chunks = sorted((c for c in scene if c["type"] == "set_object" and f"/trace/{trace}/" in c["path"]),
                        key=lambda c: int(c["path"].rsplit("/c", 1)[1]))
        assert chunks, f"no {trace} trace"
        obj = chunks[-1]["object"]
        assert obj["object"]["type"] == "Line"
        points = np.frombuffer(obj["geometries"][0]["data"]["attributes"]["position"]["array"].data, np.float32)
        np.testing.assert_allclose(points.reshape(-1, 3)[-1], paper_arm.ee_position(qq), atol=1e-5)
    colors = {c["object"]["materials"][0]["color"] for c in scene
              if c["type"] == "set_object" and "/trace/" in c["path"]}
    assert len(colors) == 2, "actual and reference traces must have two colours"


def test_works_with_a_stock_meshcat_server(paper_arm):
    """meshcat's own server (no batching, no drawing in the server): the thread draws."""
    from meshcat.servers.zmqserver import start_zmq_server_as_subprocess

    proc, zmq_url, _ = start_zmq_server_as_subprocess()
    try:
        with LiveView(paper_arm, zmq_url=zmq_url, realtime=False) as view:
            assert not view.server.batching
            q = sine_q(0.7)
            view.update(0.0, q, q, 2.0, force=True)
            assert view.flush() and view.frames_drawn == 1
            scene = view.server.scene()
        for name, T in geometry_placements(paper_arm, q).items():
            np.testing.assert_allclose(matrix(latest(scene, "set_transform", ROBOT + name)), T, atol=1e-6)
    finally:
        proc.kill()
        proc.wait()
        for pipe in (proc.stdout, proc.stderr):
            pipe.close()


def test_falls_back_to_a_drawing_thread_if_the_server_cannot_draw(paper_arm, monkeypatch, caplog):
    from hydroarm.viz import live

    def refuse(*args, **kwargs):
        raise live.ViewerError("the MeshCat server cannot draw the arm: test")

    monkeypatch.setattr(live._ServerBackend, "__init__", refuse)
    with caplog.at_level("WARNING", logger="hydroarm.viz"), \
            LiveView(paper_arm, port=free_port(), realtime=False) as view:
        assert isinstance(view._backend, live._ThreadBackend)
        q = sine_q(0.2)
        view.update(0.0, q, q, force=True)
        assert view.flush() and view.frames_drawn == 1
        scene = view.server.scene()
    assert "drawing from a thread instead" in caplog.text
    np.testing.assert_allclose(matrix(latest(scene, "set_transform", ROBOT + "link3_0")),
                               geometry_placements(paper_arm, q)["link3_0"], atol=1e-6)


def test_payload_box_follows_the_mass_and_hides_at_zero(paper_arm):
    assert payload_side(0.0) == 0.0
    np.testing.assert_allclose(payload_side(8.0) / payload_side(1.0), 2.0)  # side ∝ m^(1/3)
    with LiveView(paper_arm, port=free_port(), realtime=False) as view:
        q = sine_q(0.3)
        for k, kg in enumerate((8.0, 0.0)):
            view.update(k * 1.0, q, q, kg, force=True)
            assert view.flush()
            scene = view.server.scene()
            visible = latest(scene, "set_property", PAYLOAD)["value"]
            assert visible is (kg > 0), (kg, visible)
            if kg:
                side = np.linalg.norm(matrix(latest(scene, "set_transform", PAYLOAD))[:3, 0])
                np.testing.assert_allclose(side, np.cbrt(kg / 7850.0), rtol=1e-6)


def test_traces_are_bounded(paper_arm):
    with LiveView(paper_arm, port=free_port(), realtime=False, trace_points=100) as view:
        for k in range(600):  # 600 forced frames, flushed in groups so that the server drops none
            view.update(float(k), sine_q(0.01 * k), sine_q(0.01 * k), force=True)
            if k % 40 == 39:
                assert view.flush()
        assert view.flush()
        assert view.frames_drawn == 600
        scene = view.server.scene()
    chunks = {c["path"] for c in scene if c["type"] == "set_object" and "/trace/actual/" in c["path"]}
    n_points = sum(len(latest(scene, "set_object", p)["object"]["geometries"][0]["data"]["attributes"]["position"]
                       ["array"].data) // 12 for p in chunks)
    assert 100 <= n_points <= 100 + 64 + 1, n_points  # at least the bound, at most one chunk more
    assert "/meshcat/hydroarm/trace/actual/c0" not in chunks  # the oldest were deleted


@pytest.mark.wallclock
def test_frames_are_decimated_to_max_fps_of_wall_time(paper_arm):
    with LiveView(paper_arm, port=free_port(), max_fps=20.0, realtime=False) as view:
        start = time.perf_counter()
        k = 0
        while time.perf_counter() - start < 0.5:
            view.update(k * 1e-4, sine_q(k * 1e-4), sine_q(k * 1e-4))
            k += 1
        elapsed = time.perf_counter() - start
        assert view.flush()
        assert k > 1000, "the loop should call update thousands of times"
        assert 2 <= view.frames_drawn <= elapsed * 20.0 + 1, (view.frames_drawn, elapsed)


@pytest.mark.wallclock
def test_realtime_paces_simulated_time_to_wall_time(paper_arm):
    with LiveView(paper_arm, port=free_port(), realtime=True) as view:
        start = time.perf_counter()
        for k in range(501):  # 0.5 [s] simulated at 1 [kHz], no work per step
            view.update(k * 1e-3, sine_q(k * 1e-3), sine_q(k * 1e-3))
        elapsed = time.perf_counter() - start
        assert view.flush()
        assert 0.5 - 0.01 <= elapsed <= 0.5 + 0.15, elapsed
        assert 0.5 * 60 * 0.5 <= view.frames_drawn <= 0.5 * 60 + 2, view.frames_drawn


@pytest.mark.wallclock
def test_update_is_cheap_between_frames(paper_arm):
    with LiveView(paper_arm, port=free_port(), realtime=False) as view:
        q = sine_q(0.0)
        view.update(0.0, q, q)
        start = time.perf_counter()
        for k in range(1, 20001):
            view.update(k * 1e-6, q, q)  # 20 [ms] of wall time: at most two frames due
        per_call = (time.perf_counter() - start) / 20000
    assert per_call < 20e-6, f"{per_call * 1e6:.2f} [us] per call"


@pytest.mark.parametrize("bad", [0.0, -1.0, 61.0, float("nan")])
def test_max_fps_is_checked(paper_arm, bad):
    with pytest.raises(ParameterError, match="max_fps"):
        LiveView(paper_arm, max_fps=bad)


def test_try_start_returns_none_and_says_why_once(paper_arm, monkeypatch):
    monkeypatch.setattr(server_module.sys, "executable", "/nonexistent/python")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        view = LiveView.try_start(paper_arm, port=free_port())
    assert view is None
    assert len(caught) == 1 and "live view disabled" in str(caught[0].message)
    assert "cannot start the MeshCat server" in str(caught[0].message)


def test_a_server_dying_mid_run_warns_once_and_the_run_goes_on(paper_arm):
    view = LiveView(paper_arm, port=free_port(), realtime=False)
    try:
        run_view(view, sine_q, 50)
        view.server._proc.kill()  # the server dies during the run
        worst = 0.0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            start = time.perf_counter()
            k = 0
            while time.perf_counter() - start < 1.5:  # the liveness check runs every second
                t0 = time.perf_counter()
                view.update(0.1 + k * 1e-3, sine_q(k * 1e-3), sine_q(k * 1e-3))
                worst = max(worst, time.perf_counter() - t0)
                k += 1
        assert not view.alive
        assert len([w for w in caught if "live view stopped" in str(w.message)]) == 1
        assert worst < 0.1, f"an update took {worst:.3f} [s]"  # vs the 3 [s] request timeout
    finally:
        view.close()


def test_an_external_server_stalling_never_blocks_the_run(paper_arm):
    """The drawing thread waits on the stalled server (3 [s] timeout), the run does not."""
    external = MeshcatServer(port=free_port())
    try:
        view = LiveView(paper_arm, zmq_url=external.zmq_url, realtime=False)
        external._proc.send_signal(19)  # SIGSTOP: the server hangs without closing its sockets
        worst = 0.0
        start = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            k = 0
            while time.perf_counter() - start < 4.0:
                t0 = time.perf_counter()
                view.update(k * 1e-3, sine_q(k * 1e-3), sine_q(k * 1e-3))
                worst = max(worst, time.perf_counter() - t0)
                k += 1
                time.sleep(1e-4)
        assert worst < 0.1, f"an update took {worst:.3f} [s]"  # vs the 3 [s] request timeout
        assert not view.alive
        assert len([w for w in caught if "live view stopped" in str(w.message)]) == 1
        view.close()
    finally:
        external._proc.send_signal(18)  # SIGCONT, then stop it
        external.close()
