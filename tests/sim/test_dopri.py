"""Error-controlled plant integration (hydroarm/sim/_dopri.py) against scipy and a tight reference."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hydroarm.actuators import ArmActuators
from scipy.integrate import solve_ivp
from scipy.integrate._ivp import rk

from hydroarm.arm import load_arm
from hydroarm.sim import _dopri, build_plant, load_scenario, simulate
from hydroarm.sim.accuracy import check_accuracy, integrate_commands, state_errors, stop_press_case
from hydroarm.sim.plant import DEFAULT_STUDY_INTEGRATOR, Plant, replay_reference

PAPER_CASES = ["paper-sim-sine", "paper-sim-sawtooth", "paper-sim-taskspace", "paper-exp-sine-5kg",
               "paper-exp-sine-noload", "paper-exp-step"]


@pytest.fixture(scope="module")
def plant():
    return Plant(load_arm(payload_kg=5.0), ArmActuators.paper())


def _scipy_step(cls, name, f, x, h):
    A, B, C = cls.A, cls.B, cls.C
    if name == "dop853":
        A, C = A[:cls.n_stages, :cls.n_stages], C[:cls.n_stages]
    K = np.empty((cls.n_stages + 1, x.size))
    y, _ = rk.rk_step(f, 0.0, x, f(0.0, x), h, A, B, C, K)
    E = cls.E5 if name == "dop853" else cls.E
    return y, h * K.T @ E


@pytest.mark.parametrize("name,cls", [("dopri5", rk.RK45), ("bs3", rk.RK23), ("dop853", rk.DOP853)])
def test_one_step_equals_scipy(plant, name, cls):
    """One step of each pair = scipy's explicit RK step of the same method on Plant.derivative
    (numpy + pin.aba), propagated solution and error estimate, at random states and steps."""
    rng = np.random.default_rng(11)
    _, A, _, E, _ = _dopri.TABLEAUX[name]
    lo, hi = plant.arm.lower_limits, plant.arm.upper_limits
    for _ in range(6):
        x = np.zeros(plant.n)
        x[0:3] = rng.uniform(lo + 0.2, hi - 0.2)
        x[3:6] = rng.uniform(-1.5, 1.5, 3) * [1.0, 0.6, 1.3]
        x[6:12] = rng.uniform(1e6, 8e6, 6)
        u = rng.uniform(-3, 3, 3) * [1.0, 0.5, 0.8]
        h = rng.uniform(5e-5, 8e-4)
        xn, err = np.empty(plant.n), np.empty((E.shape[0], plant.n))
        _dopri.one_step(x, u, h, plant.prm, plant.fric, plant.spool, plant.body, A, E, xn, err)
        y, e = _scipy_step(cls, name, lambda t, y, u=u: plant.derivative(y, u), x, h)
        assert np.abs(xn - x).max() > 1e-3  # the step moved the state
        assert np.allclose(xn, y, rtol=1e-12, atol=1e-12 * np.abs(x).max())
        # the estimate is a difference of stages (~1e9 Pa/s): compared to the stages' round-off
        scale = h * np.abs(plant.derivative(x, u)) * 1e-8 + 1e-15
        assert np.all(np.abs(err[0] - e) <= scale + 1e-6 * np.abs(e)), np.abs(err[0] - e).max()


@pytest.mark.parametrize("name,order,n0,order_e", [("dopri5", 5, 16, 4), ("bs3", 3, 16, 2), ("dop853", 8, 5, 5),
                                                   ("vern7", 7, 10, 6)])
def test_tableau_order_on_a_linear_ode(name, order, n0, order_e):
    """The tableaux of TABLEAUX, stepped at fixed h on ẏ = M y (a damped, asymmetric 3×3
    system, exact solution expm): the global error falls by ≈ 2^order per halving, and the
    first error estimate is of order order_e (local ratio ≈ 2^(order_e + 1); DOP853's first row
    is its 5th-order estimate)."""
    from scipy.linalg import expm

    M = np.array([[-0.3, 2.0, 0.1], [-2.5, -0.2, 0.4], [0.2, -0.7, -1.1]])
    y0 = np.array([1.0, -0.5, 0.3])
    c, A, b, E, _ = _dopri.TABLEAUX[name]
    assert np.allclose(A.sum(axis=1), c)  # row sums are the nodes

    def run(h, n):
        y = y0.copy()
        est = None
        for _ in range(n):
            K = np.zeros((A.shape[0], 3))
            K[0] = M @ y
            for s in range(1, A.shape[0]):
                K[s] = M @ (y + h * A[s, :s] @ K[:s])
            est = h * E[0] @ K if est is None else est
            y = y + h * A[-1, :-1] @ K[:-1]
        return y, np.abs(est).max()

    T = 2.0
    errs, ests = [], []
    for n in (n0, 2 * n0, 4 * n0):  # dop853: fewer steps, its error reaches round-off sooner
        y, est = run(T / n, n)
        errs.append(np.abs(y - expm(M * T) @ y0).max())
        ests.append(est)
    for r in (errs[0] / errs[1], errs[1] / errs[2]):
        assert 0.75 * 2**order < r < 1.35 * 2**order, (errs, r)
    r = ests[1] / ests[2]
    assert 0.75 * 2 ** (order_e + 1) < r < 1.35 * 2 ** (order_e + 1), (ests, r)


def _nonlinear(y):
    return np.array([y[1], 1.3 * (1.0 - y[0] ** 2) * y[1] - y[0] + 0.4 * y[2] ** 2, -0.7 * y[0] * y[2] + np.cos(y[1])])


@pytest.mark.parametrize("name,order,n0", [("dopri5", 5, 4), ("bs3", 3, 8), ("dop853", 8, 2), ("vern7", 7, 2)])
def test_tableau_order_on_a_nonlinear_ode(name, order, n0):
    """A linear ODE checks only part of the order conditions: on a coupled nonlinear system
    (van der Pol-like, three states), stepped at fixed h against solve_ivp at rtol 1e-14, the
    global error of each tableau falls at least as fast as its order per halving (observed
    orders of Verner 7(6): 7.3-7.7; a wrong digit in a coefficient drops it to 1-6)."""
    y0, T = np.array([1.2, -0.4, 0.8]), 1.0
    ref = solve_ivp(lambda t, y: _nonlinear(y), (0.0, T), y0, method="DOP853", rtol=2.3e-14, atol=1e-16).y[:, -1]
    _, A, _, _, _ = _dopri.TABLEAUX[name]

    def run(n):
        h, y = T / n, y0.copy()
        for _ in range(n):
            K = np.zeros((A.shape[0], 3))
            K[0] = _nonlinear(y)
            for s in range(1, A.shape[0] - 1):
                K[s] = _nonlinear(y + h * A[s, :s] @ K[:s])
            y = y + h * A[-1, :-1] @ K[:-1]
        return np.abs(y - ref).max()

    errs = [run(n) for n in (n0, 2 * n0, 4 * n0)]
    assert errs[-1] > 1e-13  # above the reference's round-off
    for r in (errs[0] / errs[1], errs[1] / errs[2]):
        assert r > 0.8 * 2**order, (errs, r)


@pytest.mark.parametrize("name", ["dop853", "vern7", "dopri5"])
def test_hold_evaluates_the_last_stage_only_when_needed(plant, name):
    """A hold of one step equals one step of the pair (one_step) and costs 1 + (stages − 1)
    evaluations when the error estimate does not use f(x_new) (DOP853: 12, Verner 7(6): 10),
    one more when it does (DOPRI5: 7); a hold of two steps evaluates f(x_new) after the first."""
    _, A, _, E, _ = _dopri.TABLEAUX[name]
    ns = A.shape[0]
    last = bool(np.any(E[:, -1] != 0.0))
    x0 = plant.initial_state([0.15, 0.55, 1.1], [0.2, -0.1, 0.3])
    u = np.array([0.4, -0.3, 0.2])
    for T, n in ((1e-3, 1), (1e-3, 2)):
        plant.set_integrator(name, rtol=1e-3, atol={"angle": 1e-3, "velocity": 1e-1, "pressure": 1e4},
                             max_step=T / n)
        x = x0.copy()
        plant.step(x, u, T / 10, 10)
        st = plant.integration_stats()
        assert st["steps"] == n and st["rejected_steps"] == 0
        assert st["rhs_evals"] == n * (ns - 1) + (1 if last else 0), st
        y = x0.copy()
        xn, err = np.empty(plant.n), np.empty((E.shape[0], plant.n))
        for _ in range(n):
            _dopri.one_step(y, u, T / n, plant.prm, plant.fric, plant.spool, plant.body, A, E, xn, err)
            y = xn.copy()
        assert np.array_equal(x, y)
    plant.set_integrator("rk4")


def test_pi_memory_across_holds_keeps_one_step_per_hold():
    """The sine case at 0 kg (where the default method's error estimate of a 1 ms step is 0.02-0.9):
    once the start transient is over every hold is one step, because the PI controller's memory
    runs on from hold to hold; restarted at each hold (a stats array of the older size without
    that slot), its first proposal falls just short of the hold and > 2 % of the holds take two
    steps."""
    sc = load_scenario("paper-sim-sine", overrides={"integrator.method": DEFAULT_STUDY_INTEGRATOR, "duration": 1.0,
                                                    "payload.times": [0.0], "payload.masses": [0.0]})
    u = simulate(sc, progress=False).series["u"]
    multi = {}
    for memory in (True, False):
        p = build_plant(sc)
        p.record_steps()
        if not memory:
            p._stats = p._stats[:_dopri.S_ERR_PREV].copy()
        x = p.initial_state(sc.initial.q, sc.initial.qd)
        steps = []
        for uk in u:
            p.step(x, uk, sc.dt_plant, sc.substeps)
            steps.append(p.trace[-1].shape[0])
        multi[memory] = np.mean(np.array(steps[300:]) > 1)
    assert multi[True] == 0.0 and multi[False] > 0.02, multi


def test_error_follows_the_tolerance(plant):
    """Against the tight reference, each tenfold tightening makes DOP853 and DOPRI5 more accurate,
    each compared at every hold boundary (one call of Plant.step per hold)."""
    rng = np.random.default_rng(5)
    n = 120
    U = np.repeat(rng.uniform(-1, 1, (n // 10, 3)) * [1.0, 0.7, 1.2], 10, axis=0)
    x0 = plant.initial_state([0.1, 0.6, 1.2], [0.0, 0.0, 0.0])
    ref = replay_reference(plant, x0, U, 1e-3)
    for method in ("dopri5", "dop853"):
        errs = []
        for scale in (100.0, 1.0):
            atol = {"angle": 3e-10 * scale, "velocity": 3e-8 * scale, "pressure": 0.03 * scale}
            plant.set_integrator(method, rtol=3e-8 * scale, atol=atol)
            X = integrate_commands(plant, x0, U, 1e-3)
            assert plant.integration_stats()["holds"] == n
            errs.append(state_errors(X, ref, plant.n))
        for kind in ("angle", "velocity", "pressure"):
            assert errs[1][kind] < 0.2 * errs[0][kind], (method, kind, errs)
    plant.set_integrator("rk4")


def test_stop_crossing_step_ends_at_the_contact(plant):
    """With stop events, an accepted step ends within EVENT_RESOLUTION after the contact time
    that solve_ivp's event location finds on the tight reference."""
    q_min = plant.arm.lower_limits[2]
    x0 = plant.initial_state([0.1, 0.6, q_min + 4e-4], [0.3, -0.2, -1.0])
    u = np.array([0.2, -0.1, 1.2])

    def gap(t, x):
        return x[2] - q_min
    gap.terminal = True
    sol = solve_ivp(lambda t, x: plant.derivative(x, u), (0, 1e-3), x0, method="LSODA", rtol=1e-11,
                    atol=np.r_[np.full(6, 1e-12), np.full(6, 1e-4)], events=gap)
    assert sol.t_events[0].size == 1, "the joint must meet its stop inside the hold"
    t_contact = sol.t_events[0][0]
    for events in (True, False):
        plant.set_integrator("dopri5", stop_events=events)
        plant.record_steps()
        x = x0.copy()
        plant.step(x, u, 1e-4, 10)
        tr = plant.trace[0]
        ends = tr[tr[:, 3] == 0, 1]
        near = np.abs(ends - t_contact).min()
        if events:
            assert plant.integration_stats()["stop_crossing_retries"] >= 1
            assert near <= _dopri.EVENT_RESOLUTION + 1e-9 * t_contact, (near, t_contact)
        else:
            assert plant.integration_stats()["stop_crossing_retries"] == 0
    plant.set_integrator("rk4")


def _accuracy(case, method, T):
    ov = {"duration": T, "integrator.method": method}
    sc = load_scenario(case, overrides=ov)
    res = simulate(sc, progress=False)
    return check_accuracy(sc, res, 0.0, T)


@pytest.mark.parametrize("case", PAPER_CASES)
def test_default_error_control_is_at_least_as_accurate_as_rk4(case):
    """Each integrator's own closed-loop run, replayed against the tight reference (LSODA at
    rtol 1e-12) over 0.3 s, start transient included: the study default at its default
    tolerances is no less accurate than RK4 at 1e-4 s in q, q̇ and P, with at most 0.35 of RK4's
    right-hand-side evaluations (14 per 1 ms hold; 10 once the start transient is over)."""
    rk = _accuracy(case, "rk4", 0.3)
    ad = _accuracy(case, DEFAULT_STUDY_INTEGRATOR, 0.3)
    assert rk["replay_mismatch_rad"] == 0.0 and ad["replay_mismatch_rad"] == 0.0
    for kind in ("angle", "velocity", "pressure"):
        assert ad["errors"][kind] <= rk["errors"][kind], (kind, ad["errors"], rk["errors"])
    assert ad["integration"]["rhs_evals"] <= 0.35 * rk["integration"]["rhs_evals"]


def test_stop_press_case_more_accurate_than_rk4():
    """Open loop, joint 3 driven into its lower stop (contact at ~0.11 s, pressing until 1 s):
    the study default beats RK4 with and without contact events. The events (on by default) cost
    < 1 % more evaluations and make q̇ more accurate (measured: 1.7×; q and P within 1 %, q's
    largest error falls before the contact; over 20 s: 3.4× in q, 1.8× in q̇): the C¹ stop law's
    second derivative still jumps at contact, where the error estimate is not to be trusted."""
    plant, x0, u, _ = stop_press_case(1.0)
    ref = replay_reference(plant, x0, u, 1e-3)
    assert (ref[:, 2] < plant.arm.lower_limits[2]).mean() > 0.5  # mostly inside the stop
    out, evals = {}, {}
    for method, events in (("rk4", True), (DEFAULT_STUDY_INTEGRATOR, True), (DEFAULT_STUDY_INTEGRATOR, False)):
        plant.set_integrator(method, stop_events=events)
        out[method, events] = state_errors(integrate_commands(plant, x0, u, 1e-3), ref, plant.n)
        evals[method, events] = plant.integration_stats()["rhs_evals"]
        if method != "rk4" and events:
            assert plant.integration_stats()["stop_crossing_retries"] > 10
    best = out[DEFAULT_STUDY_INTEGRATOR, True]
    for kind in ("angle", "velocity", "pressure"):
        assert best[kind] <= out["rk4", True][kind], out
        assert out[DEFAULT_STUDY_INTEGRATOR, False][kind] <= out["rk4", True][kind], out
        assert best[kind] <= (0.7 if kind == "velocity" else 1.05) * out[DEFAULT_STUDY_INTEGRATOR, False][kind], out
    assert evals[DEFAULT_STUDY_INTEGRATOR, True] <= 1.02 * evals[DEFAULT_STUDY_INTEGRATOR, False]
    assert evals[DEFAULT_STUDY_INTEGRATOR, True] <= 0.6 * evals["rk4", True]


def test_reference_is_tight_against_rk4_error():
    """The accuracy checks' reference (LSODA at REFERENCE_RTOL) agrees with scipy's DOP853 at rtol
    1e-13 (another method and code) to under a tenth of RK4's own error on a smooth experiment
    case, in every state kind; LSODA at the former rtol 1e-10 does not (it is off by about RK4's
    error there)."""
    from hydroarm.sim.plant import REFERENCE_RTOL, reference_atol

    sc = load_scenario("paper-exp-sine-5kg", overrides={"duration": 0.15})
    res = simulate(sc, progress=False)
    u, pl = res.series["u"], res.series["payload_kg"]
    plant = build_plant(sc)
    x0 = plant.initial_state(sc.initial.q, sc.initial.qd)
    tight = replay_reference(plant, x0, u, sc.dt_control, payload=pl, rhs="compiled", method="DOP853",
                             rtol=1e-13, atol=reference_atol(plant.n))
    rk = state_errors(integrate_commands(plant, x0, u, sc.dt_control), tight, plant.n)
    ref = state_errors(replay_reference(plant, x0, u, sc.dt_control, payload=pl, rhs="compiled"), tight, plant.n)
    old = state_errors(replay_reference(plant, x0, u, sc.dt_control, payload=pl, rhs="compiled", rtol=1e-10),
                       tight, plant.n)
    assert REFERENCE_RTOL <= 1e-12
    for kind in ("angle", "velocity", "pressure"):
        assert ref[kind] < 0.1 * rk[kind], (kind, ref, rk)
    assert any(old[k] > 0.1 * rk[k] for k in ("angle", "velocity", "pressure")), (old, rk)


def test_meta_reports_integration_figures():
    sc = load_scenario("paper-exp-step", overrides={"duration": 0.05, "integrator.method": "dopri5"})
    m = simulate(sc, progress=False).meta["integration"]
    assert m["integrator"] == "dopri5" and m["holds"] == 50
    assert m["steps"] >= 50 and m["rhs_evals"] == 50 + 6 * (m["steps"] + m["rejected_steps"] +
                                                             m["stop_crossing_retries"])
    assert 0.0 < m["smallest_step_s"] <= m["largest_step_s"] <= 1e-3
    assert m["rtol"] == sc.integrator.rtol and m["atol"]["pressure"] == sc.integrator.atol_pressure_Pa
    r = simulate(load_scenario("paper-exp-step", overrides={"duration": 0.05}), progress=False).meta["integration"]
    assert r == {"integrator": "rk4", "steps": 500, "rhs_evals": 2000, "smallest_step_s": 1e-4, "holds": 50}
    json.dumps(m)


def test_paper_scenarios_keep_rk4():
    for case in PAPER_CASES + ["paper-sim-taskspace-printed"]:
        sc = load_scenario(case)
        assert sc.integrator.method == "rk4" and sc.dt_plant == 1e-4


def test_cli_check_accuracy(tmp_path, capsys):
    from hydroarm.cli import main

    out = tmp_path / "run"
    code = main(["run", "paper-exp-step", "--set", "duration=0.04", "--set", "integrator.method=dop853",
                 "--check-accuracy", "0.01:0.04", "--out", str(out), "--no-progress"])
    text = capsys.readouterr().out
    assert code == 0
    assert "accuracy over [0.01, 0.04]" in text and "dop853" in text
    for kind in ("angle", "velocity", "pressure"):
        assert f"max |error| {kind}" in text
    acc = json.loads((out / "accuracy.json").read_text())
    assert acc["errors"]["angle"] < 1e-8
    assert main(["run", "paper-exp-step", "--set", "duration=0.04", "--check-accuracy", "0.03:0.5",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "check-accuracy" in err
