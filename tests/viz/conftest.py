"""Fixtures for the MeshCat tests: a synthetic run, free localhost ports, a Chromium marker."""

from __future__ import annotations

import socket

import numpy as np
import pytest
from hydroarm.viz._chromium import CHROMIUM, chromium_path
from hydroarm.viz.server import _import_meshcat

_import_meshcat()  # before any test module imports meshcat: mutes its pyzmq DeprecationWarning

needs_chromium = pytest.mark.skipif(
    chromium_path() is None,
    reason=f"no Chromium at {CHROMIUM}: install Debian's package with `apt-get install -y chromium`"
           " (.ci/run installs it, so CI runs these tests)",
)


def free_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sine_q(t):
    """A smooth joint path inside the paper arm's limits [rad], shape (len(t), 3)."""
    t = np.asarray(t, float)
    return np.stack([0.8 * np.sin(0.9 * t), 0.5 + 0.4 * np.sin(1.7 * t), 0.9 + 0.4 * np.cos(1.3 * t)], axis=-1)


@pytest.fixture(scope="session")
def synthetic_run():
    """(t, q, q_d, payload_kg) of a 4 [s] run at 1 [kHz]: tracking lag, payload picked at 2 [s]."""
    t = np.arange(0.0, 4.0 + 1e-9, 1e-3)
    q_d = sine_q(t)
    q = sine_q(t - 0.08)
    payload = np.where(t < 2.0, 0.0, 8.0)
    return t, q, q_d, payload
