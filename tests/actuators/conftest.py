"""Fixtures for the actuator tests."""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.actuators import ArmActuators


@pytest.fixture(scope="session")
def acts() -> ArmActuators:
    """The paper's nominal actuators (static valves)."""
    return ArmActuators.paper()


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(20190816)
