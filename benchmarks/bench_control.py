"""Cost of the control layer's building blocks at the 1 [kHz] control rate.

- ``control.fuzzy.eval_us``: one FLS evaluation (one joint's FLS 1, a point where four rules fire).
- ``control.fuzzy.bank3_eval_us``: FLS 1 for all three joints in one call, as a controller uses it.
- ``control.fls.eval_us``: the compiled kernel alone, one ``fls_eval`` of the FLS 1 bank for the
  three joints as the fused controllers call it, from a numba loop over 20,000 seeded inputs
  (tracking errors of a few 10 mrad and rates of a few 0.1 rad/s, so three or four rules fire):
  median over 31 such loops of the time per call, Python dispatch excluded.
- ``control.observer.update_us``: one :meth:`DisturbanceObserver.update` on the shipped arm
  (mass matrix and C q̇ + G from Pinocchio included), ``method="exact"``;
  ``control.observer.update_given_model_us``: the same with M and C q̇ + G passed in, as a
  controller that has computed them for its own law does.
- ``control.interface.records_us``: building one Measurement, Reference and Command with a full
  Diagnostics (validation included).

Each figure is the median of single-call timings (``perf_counter_ns``) after a warm-up that
compiles the numba kernels; ``..._p99_us`` is the 99th percentile.

- ``control.<name>.update.median_us`` / ``control.<name>.update.p99_us`` for every controller of
  :data:`hydroarm.control.registry.CONTROLLERS` (preset ``"hydroarm"``, dt = 1 [ms]): one
  ``update`` (Command and Diagnostics included, Measurement and Reference built beforehand), over
  20,000 consecutive samples of the Sec. 4 sine reference with a tracking error of a few mrad,
  velocities near the reference's and chamber pressures near the holding pressures plus 0.2 [bar]
  noise (seeded), so the law runs unsaturated as in tracking. Target for AFBSMC:
  median ≤ 50 [us], p99 ≤ 200 [us].
"""

from __future__ import annotations

import time

import numpy as np
from hydroarm.actuators import ArmActuators
from hydroarm.control import (
    Command,
    Diagnostics,
    DisturbanceObserver,
    Measurement,
    Reference,
    load_fls1,
)

from hydroarm.arm import load_arm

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
    out["control.fls.eval_us"] = _fls_kernel_us(fls1)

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
    out |= _controllers()
    return out


def _fls_kernel_us(bank, n: int = _N, loops: int = 31) -> float:
    """Median time [us] of one compiled ``fls_eval`` of ``bank`` (module docstring)."""
    from hydroarm.control._fuzzy_kernel import fls_eval
    from numba import njit

    @njit(cache=False)
    def many(x1, x2, f, h):
        acc = 0.0
        for i in range(x1.shape[0]):
            y = fls_eval(x1[i], x2[i], f, h)
            acc += y[0] + y[1] + y[2]
        return acc

    rng = np.random.default_rng(7)
    x1 = rng.normal(0.0, 0.03, (n, 3))
    x2 = rng.normal(0.0, 0.15, (n, 3))
    f, h = bank.kernel_pack
    many(x1[:10], x2[:10], f, h)  # compiles
    clock = time.perf_counter_ns
    per_call = np.empty(loops)
    for k in range(loops):
        t0 = clock()
        many(x1, x2, f, h)
        per_call[k] = (clock() - t0) / n / 1e3
    return float(np.median(per_call))


def _samples(arm, acts, n: int = _N, dt: float = 1e-3):
    """n (t, Measurement, Reference) of tracking on the Sec. 4 sine reference (module docstring)."""
    rng = np.random.default_rng(4)
    amp = np.radians([60.0, 40.0, 60.0])
    off = np.radians([0.0, 60.0, 90.0])
    w = np.pi / 5.0
    out = []
    for k in range(n):
        t = k * dt
        a = w * t - np.pi / 2.0
        q_d, qd_d, qdd_d = off + amp * np.sin(a), amp * w * np.cos(a), -amp * w * w * np.sin(a)
        q = q_d + 0.003 * np.sin(7.0 * t + np.arange(3))
        qd = qd_d + 0.02 * np.cos(7.0 * t + np.arange(3))
        p = acts.initial_pressures(q, arm.gravity(q)) + rng.normal(0.0, 2e4, 6)
        out.append((t, Measurement(t, q, qd, p), Reference(q_d, qd_d, qdd_d)))
    return out


def _controllers() -> dict[str, float]:
    from hydroarm.control.registry import CONTROLLERS, make_controller

    arm = load_arm()
    acts = ArmActuators.paper()
    samples = _samples(arm, acts)
    out: dict[str, float] = {}
    clock = time.perf_counter_ns
    for name in CONTROLLERS:
        ctrl = make_controller(name, arm=load_arm(), actuators=ArmActuators.paper(), dt=1e-3, preset="hydroarm")
        update = ctrl.update
        ctrl.reset()
        for t, m, r in samples[:500]:  # warm-up: compiles the kernels
            update(t, m, r)
        ctrl.reset()
        times = np.empty(len(samples))
        for i, (t, m, r) in enumerate(samples):
            t0 = clock()
            update(t, m, r)
            times[i] = clock() - t0
        times /= 1e3
        out[f"control.{name}.update.median_us"] = float(np.median(times))
        out[f"control.{name}.update.p99_us"] = float(np.percentile(times, 99))
    return out
