"""How accurate a run's plant integration was: the same held commands against a tight reference.

:func:`check_accuracy` takes a finished run (its scenario and its logged commands and payloads),
replays the commands through the run's own plant integrator from t = 0 to the window's end (the
plant is deterministic given the commands, so this reproduces the run's states, spool included,
and is checked against the logged q), then integrates the same commands over the window
[t0, t1] with :func:`hydroarm.sim.plant.replay_reference` (LSODA at rtol 1e-10, restarted at each
hold) from the replayed state at t0, and returns the largest difference per state kind.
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


def check_accuracy(scenario, result, t0: float = 0.0, t1: float = 0.5, rtol: float = 1e-10,
                   method: str = "LSODA") -> dict:
    """Max error per state kind of the run's integrator over [t0, t1] [s] against the reference.

    Returns ``{"window_s": [t0, t1], "errors": {kind: max abs error}, "units": {...},
    "integration": the replay's integration figures, "replay_mismatch_rad": max |q_replay −
    q_logged|}`` (0 when the replay reproduced the run)."""
    from hydroarm.sim.plant import replay_reference
    from hydroarm.sim.simulate import build_plant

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
    ref = replay_reference(ref_plant, states[k0], u[k0:k1], dtc, payload=payload[k0:k1], rtol=rtol, method=method)
    errors = state_errors(states[k0:k1 + 1], ref, plant.n)
    units = {name: unit for name, sl, unit in KINDS if name in errors}
    return {"window_s": [k0 * dtc, k1 * dtc], "errors": errors, "units": units, "integration": stats,
            "replay_mismatch_rad": mismatch, "reference": f"{method} rtol {rtol:g}"}
