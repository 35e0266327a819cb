"""The MeshCat server process does not outlive ``hydroarm play``: SIGTERM closes it like Ctrl-C,
and a parent killed outright (SIGKILL) leaves a server that stops by itself."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

import psutil
import pytest

from hydroarm.sim import load_scenario, simulate
from tests.sim.helpers import JointPD

from .conftest import free_port


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory):
    sc = load_scenario("paper-sim-sine", overrides={"duration": 0.3})
    return simulate(sc, progress=False, controller=JointPD(sc.dt_control)).save(tmp_path_factory.mktemp("r") / "run")


def _play(result_dir):
    proc = subprocess.Popen([sys.executable, "-m", "hydroarm.cli", "play", str(result_dir), "--port", str(free_port())],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ready = threading.Event()

    def read():
        for line in proc.stdout:
            if line.startswith("playing"):
                ready.set()

    threading.Thread(target=read, daemon=True).start()
    assert ready.wait(120), proc.stderr.read() if proc.poll() is not None else "no 'playing' line"
    servers = [c for c in psutil.Process(proc.pid).children(recursive=True)
               if "hydroarm.viz._server_main" in " ".join(c.cmdline())]
    assert len(servers) == 1
    return proc, servers[0]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_play_leaves_no_server_behind(result_dir, sig):
    proc, server = _play(result_dir)
    proc.send_signal(sig)
    proc.wait(timeout=30)
    if sig == signal.SIGTERM:
        assert "Traceback" not in proc.stderr.read()
    gone, alive = psutil.wait_procs([server], timeout=10.0)
    assert not alive, f"the MeshCat server (pid {server.pid}) outlived its parent after {sig.name}"


def test_floor_grid_lies_below_the_base(paper_arm):
    """The scene moves MeshCat's floor grid under the base plate (whose underside is z = 0)."""
    import numpy as np
    from hydroarm.viz.scene import FLOOR_DROP, ArmScene
    from hydroarm.viz.server import MeshcatServer

    with MeshcatServer(port=free_port()) as server:
        ArmScene(paper_arm, server.visualizer())
        grid = [c for c in server.scene() if c["type"] == "set_transform" and c["path"].rstrip("/").endswith("Grid")]
    assert grid, "no transform of the floor grid"
    m = np.asarray(grid[-1]["matrix"], float).reshape(4, 4, order="F")
    assert np.isclose(m[2, 3], -FLOOR_DROP) and FLOOR_DROP > 0.0


@pytest.mark.long
def test_sigterm_to_run_viz_closes_the_server_and_keeps_the_partial_run(tmp_path):
    from hydroarm.sim import load_result

    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "hydroarm.cli", "run", "paper-sim-sine", "--viz", "--fast",
                             "--set", "duration=60", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ready = threading.Event()

    def read():
        for line in proc.stderr:
            if line.startswith("live view"):
                ready.set()

    threading.Thread(target=read, daemon=True).start()
    assert ready.wait(120), "no live view"
    servers = [c for c in psutil.Process(proc.pid).children(recursive=True)
               if "hydroarm.viz._server_main" in " ".join(c.cmdline())]
    assert len(servers) == 1
    time.sleep(1.0)  # some samples simulated (the view starts before the first)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    gone, alive = psutil.wait_procs(servers, timeout=10.0)
    assert not alive
    assert load_result(out).status == "interrupted"
