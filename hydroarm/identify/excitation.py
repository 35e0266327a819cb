"""The excitation trajectory for identification: holds, slow and fast multi-sines, steps.

``hydroarm/scenarios/excitation.csv`` (read by ``hydroarm/scenarios/excitation.toml``, a ``table``
reference followed by a stiff joint PID) is written by :func:`write_table` and checked against it
by the tests. Each phase makes some parameters visible (docs/identification.md):

- holds (0–2 s, 8–9 s, 16–17 s): the valve only makes up the leakage under the gravity load;
- slow multi-sine (2–8 s, 0.1–0.4 Hz, tens of degrees): viscous friction at low speed, Coulomb
  friction at each velocity reversal, the payload through the gravity torque over the pose;
- fast multi-sine (9–16 s, 0.8–3 Hz, a few degrees): pressure transients against the inertia,
  where the effective bulk modulus and the dead volumes set the hydraulic stiffness;
- smoothed steps (17–20 s): pressure build-up and release at each start and stop.

Bursts are shaped by a raised-cosine window so each starts and ends at rest; the components of
each joint are at different frequencies from the other joints', so the joints are not driven in
proportion. The whole path stays inside the bench's soft limits and below its velocity limits
(``hydroarm/rig/configs/bench.toml`` ``[safety]``; checked by the tests).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["CENTRE_DEG", "DURATION", "excitation_deg", "write_table"]

DURATION = 20.0  # [s]
CENTRE_DEG = np.array([0.0, 45.0, 80.0])  # [deg] the pose held, mid-range of each joint
ROW_DT = 0.005  # [s] table rows (the cubic spline between them is exact to well under a count)

#: (start, end) [s], per joint (frequencies [Hz], amplitudes [deg])
SLOW = ((2.0, 8.0), (((0.12, 0.31), (40.0, 15.0)), ((0.14, 0.37), (25.0, 10.0)), ((0.11, 0.29), (30.0, 12.0))))
FAST = ((9.0, 16.0), (((0.9, 1.7, 2.9), (4.0, 2.0, 1.0)), ((1.1, 2.1, 3.1), (3.0, 1.5, 0.8)),
                      ((0.8, 1.9, 2.7), (4.0, 2.0, 1.0))))
#: smoothed steps: switching times [s], transition [s], targets [deg] relative to the centre
STEPS = ((17.0, 17.75, 18.5, 19.25), 0.25, ((5.0, -4.0, 5.0), (-5.0, 4.0, -5.0), (5.0, 4.0, 5.0), (0.0, 0.0, 0.0)))


def _window(t, a, b):
    """Raised cosine rising over the first and falling over the last second of [a, b], 0 outside."""
    ramp = 1.0
    w = np.zeros_like(t)
    inside = (t >= a) & (t <= b)
    ti = t[inside]
    up = np.clip((ti - a) / ramp, 0.0, 1.0)
    down = np.clip((b - ti) / ramp, 0.0, 1.0)
    w[inside] = (0.5 - 0.5 * np.cos(math.pi * up)) * (0.5 - 0.5 * np.cos(math.pi * down))
    return w


def _burst(t, phase):
    (a, b), joints = phase
    out = np.zeros((len(t), 3))
    w = _window(t, a, b)
    for j, (hz, deg) in enumerate(joints):
        n = len(hz)
        for k, (f, amp) in enumerate(zip(hz, deg, strict=True)):
            phi = -math.pi * k * (k + 1) / n + 0.7 * j  # Schroeder phases, shifted per joint
            out[:, j] += amp * np.sin(2 * math.pi * f * (t - a) + phi)
        out[:, j] *= w
    return out


def _steps(t):
    times, tr, targets = STEPS
    out = np.zeros((len(t), 3))
    prev = np.zeros(3)
    for ts, tgt in zip(times, targets, strict=True):
        s = np.clip((t - ts) / tr, 0.0, 1.0)
        smooth = s**3 * (10 - 15 * s + 6 * s * s)  # C² smootherstep
        out += np.outer(smooth, np.asarray(tgt) - prev)
        prev = np.asarray(tgt, float)
    return out


def excitation_deg(t) -> np.ndarray:
    """q_d(t) [deg], shape (len(t), 3)."""
    t = np.asarray(t, float)
    return CENTRE_DEG + _burst(t, SLOW) + _burst(t, FAST) + _steps(t)


def write_table(path: str | Path) -> Path:
    """Write the table (t, q1_deg, q2_deg, q3_deg) every ROW_DT over DURATION."""
    t = np.round(np.arange(0.0, DURATION + ROW_DT / 2, ROW_DT), 6)
    q = excitation_deg(t)
    p = Path(path)
    with p.open("w") as f:
        f.write("t,q1_deg,q2_deg,q3_deg\n")
        for ti, qi in zip(t, q, strict=True):
            f.write(f"{ti:.3f},{qi[0]:.6f},{qi[1]:.6f},{qi[2]:.6f}\n")
    return p
