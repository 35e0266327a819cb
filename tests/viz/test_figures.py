"""The comparison figures: payload changes marked on every time plot, error axes scaled by the
tracking window with the start in its own panel, controllers told apart, no "not applicable"
gains drawn, the reference on top in 3D."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest
from hydroarm.viz import figures as F

from hydroarm.sim import load_scenario, simulate
from tests.sim.helpers import JointPD

matplotlib.use("Agg")

CHANGES = [1.0, 2.0]


@pytest.fixture(scope="module")
def results():
    """Two runs of 3 s (payload 2 → 12 → 4 kg at 1 and 2 s, window from 0.5 s): AFBSMC (gains K1,
    Km, an observer) and a plain PD (none of them)."""
    sc = load_scenario("paper-sim-sine", overrides={"duration": 3.0, "payload.times": [0.0, 1.0, 2.0],
                                                    "payload.masses": [2.0, 12.0, 4.0], "metrics.window": [0.5]})
    a = simulate(sc, progress=False)
    b = simulate(sc, progress=False, controller=JointPD(sc.dt_control))
    return {"afbsmc": a, "pd": b}


def _vlines(ax):
    return sorted(round(float(line.get_xdata()[0]), 6) for line in ax.get_lines()
                  if line.get_linestyle() == ":" and len(set(np.atleast_1d(line.get_xdata()))) == 1)


@pytest.mark.parametrize("name", ["joint_tracking", "load_torques", "valve_voltages", "cartesian_tracking",
                                  "fuzzy_gains", "payload_schedule"])
def test_payload_changes_are_marked_on_every_time_plot(results, name):
    fig = F.FIGURES[name](results)
    for ax in fig.axes:
        assert _vlines(ax) == CHANGES, (name, ax.get_title())
    assert F.payload_changes(next(iter(results.values()))) == CHANGES


def test_error_axes_follow_the_tracking_window_and_the_start_has_its_own(results):
    fig = F.joint_tracking(results)
    axes = np.array(fig.axes).reshape(3, 3)
    for j in range(3):
        inside = [np.degrees(r.q[:, j] - r.q_d[:, j])[r.t >= 0.5] for r in results.values()]
        lo, hi = axes[1, j].get_ylim()
        assert lo <= min(x.min() for x in inside) and hi >= max(x.max() for x in inside)
        span = max(x.max() for x in inside) - min(x.min() for x in inside)
        assert hi - lo <= 1.2 * span + 1e-9  # the window's range, with a small margin only
        assert axes[1, j].get_xlim() == pytest.approx((0.5, 2.999))
        assert axes[2, j].get_xlim() == pytest.approx((0.0, 0.5))  # the start, on its own scale
        start = [np.degrees(r.q[:, j] - r.q_d[:, j])[r.t <= 0.5] for r in results.values()]
        s_lo, s_hi = axes[2, j].get_ylim()
        assert s_lo <= min(x.min() for x in start) and s_hi >= max(x.max() for x in start)
        assert s_hi - s_lo <= 1.2 * (max(x.max() for x in start) - min(x.min() for x in start)) + 1e-9


def test_controllers_are_told_apart(results):
    fig = F.joint_tracking(results)
    styles = {line.get_label(): (line.get_color(), str(line.get_linestyle())) for line in fig.axes[0].get_lines()}
    assert styles["afbsmc"] != styles["pd"] and styles["afbsmc"][1] != styles["pd"][1]
    assert fig.legends, "one shared legend for all panels"
    volts = F.valve_voltages(results)
    assert len(volts.axes) == 3 * len(results)  # one row per controller
    assert all(len([ln for ln in ax.get_lines() if ln.get_linestyle() != ":"]) == 1 for ax in volts.axes)


def test_gains_a_controller_does_not_have_are_not_drawn(results):
    fig = F.fuzzy_gains(results)
    for ax in fig.axes:  # the PD has neither K1 nor Km: no flat zero line of it
        assert [ln.get_label() for ln in ax.get_lines() if ln.get_linestyle() != ":"] == ["afbsmc"]
    only_pd = F.fuzzy_gains({"pd": results["pd"]})
    for ax in only_pd.axes:
        assert not [ln for ln in ax.get_lines() if ln.get_linestyle() != ":"]
        assert any("no controller" in t.get_text() for t in ax.texts)


def test_load_torque_range_is_the_windows(results):
    fig = F.load_torques(results)
    r = results["afbsmc"]
    for j, ax in enumerate(fig.axes):
        inside = np.concatenate([r.tau_load[r.t >= 0.5, j], r.d_hat[r.t >= 0.5, j]])
        lo, hi = ax.get_ylim()
        assert lo <= inside.min() and hi >= inside.max()
        assert hi - lo <= 1.2 * (inside.max() - inside.min()) + 1e-9


def test_reference_is_drawn_last_in_3d(results):
    fig = F.path_3d(results)
    ax = fig.axes[0]
    lines = ax.get_lines()
    assert lines[-1].get_label() == "reference" and not ax.computed_zorder
    assert lines[-1].get_zorder() > max(ln.get_zorder() for ln in lines[:-1])
