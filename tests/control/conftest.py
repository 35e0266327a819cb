"""Fixtures shared by the control tests: the nominal arm and actuators (module-scoped)."""

from __future__ import annotations

import pytest
from hydroarm.actuators import ArmActuators

from hydroarm.arm import load_arm


@pytest.fixture(scope="module")
def arm():
    return load_arm()


@pytest.fixture(scope="module")
def acts():
    return ArmActuators.paper()
