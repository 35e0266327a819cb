"""How accurate a run's plant integration was: the same held commands against a tight reference.

:func:`check_accuracy` takes a finished run (its scenario and its logged commands and payloads),
replays the commands through the run's own plant integrator from t = 0 to the window's end (the
plant is deterministic given the commands, so this reproduces the run's states, spool included,
and is checked against the logged q), then integrates the same commands over the window
[t0, t1] with :func:`hydroarm.sim.plant.replay_reference` (LSODA at rtol 1e-12, restarted at each
hold, on the compiled right-hand side: the equations are the integrators', the method is not)
from the replayed state at t0, and returns the largest difference per state kind.
"""

from __future__ import annotations

import numpy as np

from hydroarm.errors import ScenarioError

__all__ = ["KINDS", "check_accuracy", "parse_window", "state_errors"]

#: State kinds: name, slice of the state, unit.
KINDS = (("angle", slice(0, 3), "rad"), ("velocity", slice(3, 6), "rad/s"), ("pressure", slice(6, 12), "Pa"),
         ("spool", slice(12, 18), "V, V/s"))


def parse_window(text: str | None, duration: float, default: float = 0.5) -> tuple[float, float]:
    """``"T0:T1"`` [s] (either side may be empty), or None for [0, min(default, duration)]."""
    if text is None or text == "":
        return 0.0, min(default, duration)
    a, sep, b = str(text).partition(":")
    try:
        t0 = float(a) if a.strip() else 0.0
        t1 = float(b) if sep and b.strip() else (duration if sep else t0 + default)
    except ValueError:
        raise ScenarioError(f"--check-accuracy {text!r}: expected T0:T1 in seconds, e.g. 0:0.5") from None
    if not (0.0 <= t0 < t1 <= duration + 1e-12):
        raise ScenarioError(f"--check-accuracy {text!r}: need 0 <= T0 < T1 <= duration = {duration:g} [s]")
    return t0, t1


def state_errors(x, x_ref, n_state: int) -> dict:
    """Max |x − x_ref| per state kind over all rows."""
    d = np.abs(np.asarray(x) - np.asarray(x_ref))
    return {name: float(d[:, sl].max()) for name, sl, _ in KINDS if sl.start < n_state}


def check_accuracy(scenario, result, t0: float = 0.0, t1: float = 0.5, rtol: float | None = None,
                   method: str = "LSODA") -> dict:
    """Max error per state kind of the run's integrator over [t0, t1] [s] against the reference.

    Returns ``{"window_s": [t0, t1], "errors": {kind: max abs error}, "units": {...},
    "integration": the replay's integration figures, "replay_mismatch_rad": max |q_replay −
    q_logged|}`` (0 when the replay reproduced the run)."""
    from hydroarm.sim.plant import REFERENCE_RTOL, replay_reference
    from hydroarm.sim.simulate import build_plant

    rtol = REFERENCE_RTOL if rtol is None else rtol
    dtc = scenario.dt_control
    k0, k1 = int(round(t0 / dtc)), int(round(t1 / dtc))
    u, payload, q_log = result.series["u"], result.series["payload_kg"], result.series["q"]
    if k1 > len(u):
        raise ScenarioError(f"accuracy window ends at {t1:g} [s] but the run has {len(u) * dtc:g} [s]")
    plant = build_plant(scenario)
    x = plant.initial_state(scenario.initial.q, scenario.initial.qd)
    states = np.empty((k1 + 1, plant.n))
    states[0] = x
    for k in range(k1):
        if plant.arm.payload_kg != payload[k]:
            plant.set_payload(float(payload[k]))
        plant.step(x, u[k], scenario.dt_plant, scenario.substeps)
        states[k + 1] = x
    mismatch = float(np.abs(states[:k1, 0:3] - q_log[:k1]).max()) if k1 else 0.0
    stats = plant.integration_stats()
    ref_plant = build_plant(scenario)
    ref = replay_reference(ref_plant, states[k0], u[k0:k1], dtc, payload=payload[k0:k1], rtol=rtol, method=method,
                           rhs="compiled")
    errors = state_errors(states[k0:k1 + 1], ref, plant.n)
    units = {name: unit for name, sl, unit in KINDS if name in errors}
    return {"window_s": [k0 * dtc, k1 * dtc], "errors": errors, "units": units, "integration": stats,
            "replay_mismatch_rad": mismatch, "reference": f"{method} rtol {rtol:g}"}


def stop_press_case(duration: float = 20.0, dt_control: float = 1e-3):
    """An open-loop plant case that drives joint 3 into its lower end stop again and again.

    5 kg payload; commands held for ``dt_control`` [s]: u1 = 0.6 sin(2πt/5), u2 = 0.4 sin(2πt/3)
    and u3 = +1.5 V (toward the stop) for 2.5 s of every 4 s, −1.0 V otherwise [V]. From
    q = (0.1, 0.6, 0.6) rad at rest, joint 3 meets its stop at about 0.11 s, presses into it
    until 2.5 s, leaves, and comes back every 4 s. Returns (plant, x0, u (n, 3), t (n,)).
    """
    from hydroarm.actuators import ArmActuators
    from hydroarm.arm import load_arm
    from hydroarm.sim.plant import Plant

    plant = Plant(load_arm(payload_kg=5.0), ArmActuators.paper())
    x0 = plant.initial_state([0.1, 0.6, 0.6], [0.0, 0.0, 0.0])
    n = int(round(duration / dt_control))
    t = np.arange(n) * dt_control
    u = np.c_[0.6 * np.sin(2 * np.pi * t / 5.0), 0.4 * np.sin(2 * np.pi * t / 3.0),
              np.where((t % 4.0) < 2.5, 1.5, -1.0)]
    return plant, x0, u, t


def integrate_commands(plant, x0, u, T: float, dt_rk4: float = 1e-4) -> np.ndarray:
    """States at the hold boundaries of ``plant`` under held commands u (n, 3), with the plant's
    integrator (RK4 at ``dt_rk4``). Returns (n + 1, plant.n)."""
    sub = int(round(T / dt_rk4))
    x = np.array(x0, float)
    out = np.empty((len(u) + 1, plant.n))
    out[0] = x
    for k, uk in enumerate(u):
        plant.step(x, uk, T / sub, sub)
        out[k + 1] = x
    return out
