"""Cost of the control layer's building blocks at the 1 [kHz] control rate.

- ``control.fuzzy.eval_us``: one FLS evaluation (one joint's FLS 1, a point where four rules fire).
- ``control.fuzzy.bank3_eval_us``: FLS 1 for all three joints in one call, as a controller uses it.
- ``control.observer.update_us``: one :meth:`DisturbanceObserver.update` on the shipped arm
  (mass matrix and C q̇ + G from Pinocchio included), ``method="exact"``;
  ``control.observer.update_given_model_us``: the same with M and C q̇ + G passed in, as a
  controller that has computed them for its own law does.
- ``control.interface.records_us``: building one Measurement, Reference and Command with a full
  Diagnostics (validation included).

Each figure is the median of single-call timings (``perf_counter_ns``) after a warm-up that
compiles the numba kernels; ``..._p99_us`` is the 99th percentile. The lead extends this group
with per-controller ``control.<name>.update.median_us`` / ``p99_us``.
"""

from __future__ import annotations

import time

import numpy as np

from hydroarm.arm import load_arm
from hydroarm.control import (
    Command,
    Diagnostics,
    DisturbanceObserver,
    Measurement,
    Reference,
    load_fls1,
)

_N = 20_000


def _timings_us(fn, n: int = _N) -> np.ndarray:
    for _ in range(200):
        fn()
    out = np.empty(n)
    clock = time.perf_counter_ns
    for i in range(n):
        t0 = clock()
        fn()
        out[i] = clock() - t0
    return out / 1e3


def _stats(key: str, samples: np.ndarray) -> dict[str, float]:
    return {f"{key}_us": float(np.median(samples)), f"{key}_p99_us": float(np.percentile(samples, 99))}


def run() -> dict[str, float]:
    out: dict[str, float] = {}
    fls1 = load_fls1()
    one = fls1.systems[0]
    out |= _stats("control.fuzzy.eval", _timings_us(lambda: one(0.013, -0.07)))
    e = np.array([0.013, -0.04, 0.07])
    ed = np.array([-0.07, 0.2, 0.01])
    out |= _stats("control.fuzzy.bank3_eval", _timings_us(lambda: fls1(e, ed)))

    arm = load_arm()
    obs = DisturbanceObserver(arm, alpha=30.0, dt=1e-3)
    q = np.array([0.1, 0.6, 0.8])
    qd = np.array([0.2, -0.1, 0.3])
    tau = arm.gravity(q)
    obs.reset(q, qd)
    out |= _stats("control.observer.update", _timings_us(lambda: obs.update(q, qd, tau)))
    M, n = arm.mass_matrix(q), arm.nonlinear_effects(q, qd)
    out |= _stats("control.observer.update_given_model", _timings_us(lambda: obs.update(q, qd, tau, M=M, n=n)))

    p = np.full(6, 5e6)
    z = np.zeros(3)

    def records():
        Measurement(0.0, q, qd, p)
        Reference(q, qd, z)
        Command(z, Diagnostics(q, q, q, q, q, q, np.zeros(3, bool)))

    out |= _stats("control.interface.records", _timings_us(records))
    return out
