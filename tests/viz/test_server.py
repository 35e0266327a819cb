"""The MeshCat server: free and busy ports, timeouts, batching, and reading its scene tree."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest
import umsgpack
from hydroarm.viz import MeshcatServer, ViewerError, decode_static_html
from hydroarm.viz.server import _pack_set_transform
from meshcat.commands import SetTransform
from meshcat.path import Path as MeshcatPath

from .conftest import free_port


def test_starts_on_the_requested_free_port_and_serves_the_viewer():
    port = free_port()
    with MeshcatServer(port=port) as server:
        assert server.port == port
        assert server.url == f"http://127.0.0.1:{port}/static/"
        from urllib.request import urlopen

        with urlopen(server.url, timeout=5) as page:
            assert b"MeshCat.Viewer" in page.read()
        assert server.alive
    assert not server.alive


def test_busy_port_moves_to_the_next_free_one_and_says_so(caplog):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with caplog.at_level("WARNING", logger="hydroarm.viz"), MeshcatServer(port=port) as server:
            assert server.port > port, server.url
    assert f"port {port} is busy; MeshCat serves on {server.port}" in caplog.text


def test_listens_on_the_loopback_only():
    port = free_port()
    with MeshcatServer(port=port):
        addresses = {a[4][0] for a in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)}
        addresses.discard("127.0.0.1")
        for address in addresses:  # a non-loopback address of this machine must refuse
            with socket.socket() as s, pytest.raises(OSError):
                s.settimeout(1.0)
                s.connect((address, port))


def test_missing_server_fails_fast_with_the_reason():
    start = time.perf_counter()
    with pytest.raises(ViewerError, match="no MeshCat server answers at tcp://127.0.0.1:"):
        MeshcatServer(zmq_url=f"tcp://127.0.0.1:{free_port()}", timeout=0.3)
    assert time.perf_counter() - start < 2.0


@pytest.mark.parametrize("port", [0, 70000, "7000"])
def test_bad_port_is_rejected(port):
    with pytest.raises(ViewerError, match="port must be an integer"):
        MeshcatServer(port=port)


def test_external_server_is_used_not_owned_and_batches_are_applied_in_order():
    import meshcat.geometry as mg

    with MeshcatServer(port=free_port()) as owner:
        guest = MeshcatServer(zmq_url=owner.zmq_url)
        assert not guest.owned and guest.url == owner.url and guest.batching
        vis = guest.visualizer()
        with vis.window.batch():
            vis["a"].set_object(mg.Box([1, 2, 3]))
            vis["a"].set_transform(np.diag([1.0, 1.0, 1.0, 1.0]))
            vis["b"].set_property("visible", False)
        guest.close()  # does not stop a server it did not start
        assert owner.alive
        scene = owner.scene()
    kinds = [(c["type"], c["path"]) for c in scene]
    assert kinds == [("set_object", "/meshcat/a"), ("set_transform", "/meshcat/a"), ("set_property", "/meshcat/b")]
    assert scene[0]["object"]["geometries"][0]["height"] == 2


def test_fast_transform_packing_is_byte_identical_to_umsgpack(rng):
    for path in ("/meshcat/a", "/meshcat/hydroarm/robot/visuals/link2_0", "/x" * 40, "/y" * 200):
        M = rng.normal(size=(4, 4))
        mpath = MeshcatPath(tuple(path.strip("/").split("/")))
        assert _pack_set_transform(mpath.lower(), M) == umsgpack.packb(SetTransform(M, mpath).lower())


def test_decode_static_html_reads_commands_in_order():
    import base64

    cmds = [{"type": "set_property", "path": "/meshcat/x", "property": "visible", "value": k % 2 == 0}
            for k in range(3)]
    html = "".join(f'fetch("data:application/octet-binary;base64,{base64.b64encode(umsgpack.packb(c)).decode()}")'
                   for c in cmds)
    assert decode_static_html(html) == cmds
