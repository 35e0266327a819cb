"""Small integrators shared by the actuator tests (kept outside the package on purpose)."""

from __future__ import annotations

import numpy as np

PS = 100.0e5  # [Pa] Table 4, written out so tests do not read it back from the code
PR = 2.0e5  # [Pa] Table 4
BETA = 1.25e9  # [Pa] Table 4


def rk4_step(f, x: np.ndarray, dt: float) -> np.ndarray:
    """One classical Runge–Kutta step of x' = f(x)."""
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_amplification(z: complex) -> complex:
    """RK4's stability polynomial R(z) = 1 + z + z²/2 + z³/6 + z⁴/24."""
    return 1.0 + z + z * z / 2.0 + z**3 / 6.0 + z**4 / 24.0
