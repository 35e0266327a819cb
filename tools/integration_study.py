"""Figures and the accuracy table of docs/integration.md (``make integration-docs``).

``python tools/integration_study.py figure`` writes docs/integration/step_size.png: the step
sizes of the study default integrator over the paper's sine case (payload changes marked) and
over the open-loop stop case of hydroarm.sim.accuracy.stop_press_case (stop contacts marked).
``python tools/integration_study.py table [SECONDS]`` prints the Markdown table of max errors
against the tight reference (LSODA, rtol 1e-12) for RK4 at 1e-4 s and the error-controlled
integrators (CONFIGS), all driven by the same held commands (RK4's closed-loop run), on the six
paper cases and the stop case, over the first SECONDS (default 20).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASES = ["paper-sim-sine", "paper-sim-sawtooth", "paper-sim-taskspace", "paper-exp-sine-5kg",
         "paper-exp-sine-noload", "paper-exp-step"]


def _traced(plant, x0, u, T, payload=None):
    plant.record_steps()
    x = np.array(x0, float)
    for k, uk in enumerate(u):
        if payload is not None and plant.arm.payload_kg != payload[k]:
            plant.set_payload(float(payload[k]))
        plant.step(x, uk, 1e-4, int(round(T / 1e-4)))
    tr = np.concatenate(plant.trace)
    return tr[:, 0] * T + tr[:, 1], tr[:, 2], tr[:, 3]


def figure(out=ROOT / "docs" / "integration" / "step_size.png") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hydroarm.sim import build_plant, load_scenario, simulate
    from hydroarm.sim.accuracy import stop_press_case
    from hydroarm.sim.plant import DEFAULT_STUDY_INTEGRATOR as M

    sc = load_scenario("paper-sim-sine", overrides={"integrator.method": M})
    res = simulate(sc, progress=False)
    plant = build_plant(sc)
    x0 = plant.initial_state(sc.initial.q, sc.initial.qd)
    sine = _traced(plant, x0, res.u, sc.dt_control, res.payload_kg)
    lo, hi = plant.arm.lower_limits, plant.arm.upper_limits
    in_stop_sine = ((res.q < lo) | (res.q > hi)).any(axis=1)
    splant, sx0, su, st = stop_press_case(20.0)
    splant.set_integrator(M)
    stop = _traced(splant, sx0, su, 1e-3)
    from hydroarm.sim.accuracy import integrate_commands

    splant.set_integrator(M)
    sq = integrate_commands(splant, sx0, su, 1e-3)[:-1, 2]
    contact = sq < splant.arm.lower_limits[2]
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), constrained_layout=True)
    for ax, (t, h, kind), title in ((axes[0], sine, f"paper-sim-sine, AFBSMC, {M} at default tolerances"),
                                    (axes[1], stop, f"open-loop stop case (joint 3 pressed into its stop), {M}")):
        ok = kind == 0
        ax.semilogy(t[ok], h[ok], ".", ms=1.5, color="C0", label="accepted step")
        ax.semilogy(t[kind == 1], h[kind == 1], "x", ms=4, color="C3", label="rejected (error test)")
        ax.semilogy(t[kind == 2], h[kind == 2], "^", ms=4, color="C2", label="retried at a stop contact")
        ax.axhline(1e-4, color="k", lw=0.8, ls=":", label="RK4 step 1e-4 s")
        ax.set_ylabel("step [s]")
        ax.set_title(title, fontsize=10)
    for tp in sc.payload.times[1:]:
        axes[0].axvline(tp, color="C1", lw=1.2)
    axes[0].text(0.01, 0.03, "orange: payload changes (5→20→5→0 kg); no stop contact in this case"
                 if not in_stop_sine.any() else "orange: payload changes; grey: stop contact",
                 transform=axes[0].transAxes, fontsize=8)
    edges = np.flatnonzero(np.diff(contact.astype(int)) != 0) + 1
    for e in edges:
        axes[1].axvline(st[e], color="0.5", lw=0.8)
    axes[1].text(0.01, 0.03, "grey: joint 3 meets or leaves its stop", transform=axes[1].transAxes, fontsize=8)
    axes[1].set_xlabel("t [s]")
    axes[0].legend(loc="upper right", fontsize=8, ncol=4)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


#: Integrators of the table: name, scenario overrides. DOP853 at its own parity tolerances
#: (rtol 3e-8, atol in proportion; at the defaults it is less accurate than RK4 in q̇ on the
#: saw-tooth case's start).
CONFIGS = (("rk4", {}),
           ("dop853", {"integrator.rtol": 3e-8, "integrator.atol_angle_rad": 3e-10,
                       "integrator.atol_velocity_rad_s": 3e-8, "integrator.atol_pressure_Pa": 0.03}),
           ("vern7", {}))


def _replay(plant, x0, u, T, payload=None):
    """States at the hold boundaries of ``plant`` (its own integrator) under the held commands."""
    x = np.array(x0, float)
    out = np.empty((len(u) + 1, plant.n))
    out[0] = x
    for k, uk in enumerate(u):
        if payload is not None and plant.arm.payload_kg != payload[k]:
            plant.set_payload(float(payload[k]))
        plant.step(x, uk, 1e-4, int(round(T / 1e-4)))
        out[k + 1] = x
    return out


def _row(case, name, e, ig, seconds):
    print(f"| {case} | {name} | {e['angle']:.1e} | {e['velocity']:.1e} | {e['pressure']:.1e} | "
          f"{ig['rhs_evals'] / seconds:,.0f} | {ig.get('rejected_steps', '—')} |", flush=True)


def table(seconds: float = 20.0) -> None:
    """One closed-loop run per case (RK4's), its held commands and payloads replayed through each
    integrator of CONFIGS and once through the tight reference: every integrator sees the same
    inputs, and one reference per case keeps the table cheap."""
    from hydroarm.sim import build_plant, load_scenario, simulate
    from hydroarm.sim.accuracy import state_errors, stop_press_case
    from hydroarm.sim.plant import DEFAULT_ATOL, DEFAULT_RTOL, replay_reference

    print("| case | integrator | max abs dq [rad] | max abs dq̇ [rad/s] | max abs dP [Pa] | RHS evals / s "
          "| steps rejected |")
    print("|---|---|---|---|---|---|---|")
    for case in CASES:
        sc = load_scenario(case, overrides={"duration": seconds})
        res = simulate(sc, progress=False)
        u, payload = res.series["u"], res.series["payload_kg"]
        plant = build_plant(sc)
        x0 = plant.initial_state(sc.initial.q, sc.initial.qd)
        ref = replay_reference(plant, x0, u, sc.dt_control, payload=payload, rhs="compiled")
        for m, ov in CONFIGS:
            p = build_plant(load_scenario(case, overrides={"duration": seconds, "integrator.method": m, **ov}))
            X = _replay(p, x0, u, sc.dt_control, payload)
            _row(case, m, state_errors(X, ref, p.n), p.integration_stats(), seconds)
    plant, x0, u, _ = stop_press_case(seconds)
    ref = replay_reference(plant, x0, u, 1e-3, rhs="compiled")
    for m, ov in CONFIGS + (("vern7", {"integrator.stop_events": False}),):
        rtol = ov.get("integrator.rtol", DEFAULT_RTOL)
        atol = {k: v * rtol / DEFAULT_RTOL for k, v in DEFAULT_ATOL.items()}
        events = ov.get("integrator.stop_events", True)
        plant.set_integrator(m, rtol=rtol, atol=atol, stop_events=events)
        X = _replay(plant, x0, u, 1e-3)
        _row("stop case (open loop)", m if events else f"{m}, stop events off", state_errors(X, ref, plant.n),
             plant.integration_stats(), seconds)


if __name__ == "__main__":
    if sys.argv[1:2] == ["figure"]:
        figure()
    elif sys.argv[1:2] == ["table"]:
        table(float(sys.argv[2]) if len(sys.argv) > 2 else 20.0)
    else:
        print(__doc__)
        sys.exit(2)
