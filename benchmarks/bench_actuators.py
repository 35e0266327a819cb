"""Cost of one evaluation of all three actuators' pressure derivatives.

``actuators.eval_us`` is the median time [µs] of one call of the compiled kernel
``hydroarm.actuators.kernel.pressure_rates`` from Python with preallocated arrays (medians of
batches of 1000 calls timed with ``time.perf_counter``). ``actuators.eval_njit_us`` is the same
call made from compiled code, as the simulator's numba RK4 step makes it (dispatch overhead gone);
``actuators.eval_wrapper_us`` is ``ArmActuators.pressure_derivatives`` (checks and allocation
included) and ``actuators.eval_reference_us`` the tests' plain-numpy transcription of the same
equations (tests/actuators/reference.py), for scale.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from hydroarm.actuators import ArmActuators, kernel
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the checkout, for tests/
from tests.actuators import reference as ref_eq

_BATCH = 1000
_REPEATS = 51


@njit(cache=True)
def _njit_loop(q, qd, p, u, prm, dp, n):
    for k in range(n):
        q[0] = 0.1 + 1e-9 * k  # defeat loop-invariant hoisting
        kernel.pressure_rates(q, qd, p, u, prm, dp)
    return dp[0]


def _median_us(fn, batch: int = _BATCH, repeats: int = _REPEATS) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(batch):
            fn()
        times.append((time.perf_counter() - t0) / batch)
    return float(np.median(times) * 1e6)


def run() -> dict:
    acts = ArmActuators.paper()
    q = np.array([0.1, 0.6, 0.8])
    qd = np.array([0.2, -0.3, 0.4])
    p = acts.initial_pressures(q)
    u = np.array([1.5, -2.0, 3.0])
    prm = acts.packed_params
    dp = np.empty(6)
    rates = kernel.pressure_rates

    direct = _median_us(lambda: rates(q, qd, p, u, prm, dp))
    wrapper = _median_us(lambda: acts.pressure_derivatives(q, qd, p, u))
    reference = _median_us(lambda: ref_eq.pressure_derivatives(acts, q, qd, p, u), batch=50, repeats=11)

    n = 100_000
    qq = q.copy()
    _njit_loop(qq, qd, p, u, prm, dp, 10)
    loops = []
    for _ in range(11):
        t0 = time.perf_counter()
        _njit_loop(qq, qd, p, u, prm, dp, n)
        loops.append((time.perf_counter() - t0) / n)
    return {
        "actuators.eval_us": direct,
        "actuators.eval_njit_us": float(np.median(loops) * 1e6),
        "actuators.eval_wrapper_us": wrapper,
        "actuators.eval_reference_us": reference,
    }
