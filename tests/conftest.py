"""Shared fixtures: the shipped arms and a seeded random generator."""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.urdf import path as urdf_path

from hydroarm.arm import load_arm


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def point_mass_arm():
    return load_arm(urdf_path("hydroarm_point_mass.urdf"))


@pytest.fixture(scope="session")
def paper_arm():
    return load_arm()


def random_states(arm, rng, n):
    """n random (q, v, a) triples with q inside the joint limits."""
    for _ in range(n):
        yield (rng.uniform(arm.lower_limits, arm.upper_limits), rng.uniform(-2.0, 2.0, 3), rng.uniform(-5.0, 5.0, 3))
