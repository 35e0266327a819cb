"""matplotlib figures like the paper's, from one or several results of the same scenario.

Each function takes ``results``: a mapping controller name → :class:`hydroarm.sim.Result`, and
returns a matplotlib Figure; :func:`write_figures` saves all of them as PNG and SVG. One colour
and one line style per controller, the same in every figure; the reference is black dashed,
drawn over the controllers' curves. Every plot over time marks the payload changes (grey dotted
verticals). The tracking-window figures follow the paper's error figures: the error axes are
scaled by the data inside the scenario's ``metrics.window`` (after the reaching transient), and
the start, up to the window, has its own panel with its own scale. Without a window the whole
run sets the scale.

- :func:`joint_tracking`: q and q_d per joint, the error in the window and at the start (paper
  Fig. 10, 13, 16);
- :func:`load_torques`: estimated d̂ vs true load torque per joint, the range set by the window
  (the start-up spike is clipped, and said so) (Fig. 11, 14, 19);
- :func:`valve_voltages`: u per joint, one row per controller, the range set by the window
  (Fig. 12, 15, 20);
- :func:`cartesian_tracking` and :func:`path_3d`: end effector x, y, z and its error over time,
  and the path in 3D (Fig. 17, 18);
- :func:`fuzzy_gains`: K1 and Km over time, only for the controllers that have them;
- :func:`payload_schedule`: payload mass over time (Fig. 9).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

__all__ = ["COLOURS", "FORMATS", "cartesian_tracking", "colour", "fuzzy_gains", "joint_tracking", "load_torques",
           "path_3d", "payload_changes", "payload_schedule", "tracking_window", "valve_voltages", "write_figures"]

COLOURS = {"pid": "#7f7f7f", "bsmc": "#1f77b4", "fbsmc": "#2ca02c", "afbsmc": "#d62728"}
_EXTRA = ["#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#ff7f0e"]
_STYLES = ["-", (0, (6, 2)), "-.", (0, (2, 1.5)), (0, (8, 2, 2, 2, 2, 2))]
JOINTS = ("joint 1 (base yaw)", "joint 2 (shoulder)", "joint 3 (elbow)")
REFERENCE = {"color": "k", "ls": "--", "lw": 1.1, "zorder": 5, "label": "reference"}
CHANGE = {"color": "0.45", "ls": ":", "lw": 1.0, "zorder": 0}
_MARGIN = 0.08  # share of the data range added above and below a scaled axis


def colour(name: str, order: int = 0) -> str:
    """The controller's colour (fixed for the built-in names)."""
    return COLOURS.get(name, _EXTRA[order % len(_EXTRA)])


def _style(name: str, order: int) -> dict:
    return {"color": colour(name, order), "ls": _STYLES[order % len(_STYLES)], "lw": 1.0}


def _longest(results):
    """The result with the most samples (an interrupted run stops early): its reference is drawn."""
    return max(results.values(), key=len)


def _title(fig, results, what):
    sc = _longest(results).meta.get("scenario", "")
    fig.suptitle(f"{what} — {sc}" if sc else what)


def payload_changes(result) -> list[float]:
    """Times [s] at which the payload mass changes."""
    pay = np.asarray(result.payload_kg)
    return [float(result.t[k]) for k in np.nonzero(np.diff(pay) != 0.0)[0] + 1]


def tracking_window(result) -> tuple[float, float] | None:
    """The scenario's ``metrics.window`` as (t0, t1) inside the run, or None (no window, or one
    that leaves no samples)."""
    from hydroarm.errors import HydroarmError

    try:
        w = tuple(result.scenario.metrics.window)
    except (HydroarmError, ValueError, TypeError, AttributeError):
        return None
    if not w or not len(result):
        return None
    t0, t1 = float(w[0]), min(float(w[1]) if len(w) > 1 else float("inf"), float(result.t[-1]))
    return (t0, t1) if t1 > t0 else None


def _span(win) -> str:
    return f"{win[0]:.3g}–{win[1]:.3g} s"


def _mark_changes(ax, changes, label: bool = False) -> None:
    for i, tc in enumerate(changes):
        ax.axvline(tc, **CHANGE, label="payload change" if label and i == 0 else None)


def _limits(arrays, t_list, t0, t1):
    """(lo, hi) of the values at t0 ≤ t ≤ t1 over several series, with a margin; None if empty."""
    lo, hi = np.inf, -np.inf
    for y, t in zip(arrays, t_list, strict=True):
        m = (t >= t0) & (t <= t1)
        if m.any():
            v = y[m]
            v = v[np.isfinite(v)]
            if v.size:
                lo, hi = min(lo, v.min()), max(hi, v.max())
    if not np.isfinite(lo):
        return None
    pad = _MARGIN * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
    return lo - pad, hi + pad


def _clip_note(ax, arrays, lim) -> None:
    """Say on the axes that the curves leave the range shown (the start-up transient)."""
    if lim is None:
        return
    out = any(np.nanmax(y) > lim[1] or np.nanmin(y) < lim[0] for y in arrays if len(y))
    if out:
        ax.text(0.01, 0.98, "start-up transient off scale", transform=ax.transAxes, fontsize=7, va="top",
                color="0.3")


def _shared_legend(fig, ax, ncol=None) -> None:
    handles, labels = ax.get_legend_handles_labels()
    seen = {}
    for h, lab in zip(handles, labels, strict=True):
        seen.setdefault(lab, h)
    if not seen:
        return
    fig.legend(list(seen.values()), list(seen), loc="upper center", ncol=ncol or len(seen), fontsize=8,
               frameon=False, bbox_to_anchor=(0.5, 1.0 - 0.4 / fig.get_figheight()))


def _layout(fig, legend: bool = True) -> None:
    """tight_layout below the title and the shared legend (0.55 in; 0.4 in without a legend)."""
    fig.tight_layout(rect=(0, 0, 1, 1.0 - (0.55 if legend else 0.4) / fig.get_figheight()))


def joint_tracking(results: Mapping) -> plt.Figure:
    ref = _longest(results)
    win = tracking_window(ref)
    changes = payload_changes(ref)
    rows = 3 if win else 2
    fig, axes = plt.subplots(rows, 3, figsize=(15, 3.0 * rows + 1.0), squeeze=False)
    for j in range(3):
        ax = axes[0, j]
        for i, (name, r) in enumerate(results.items()):
            ax.plot(r.t, np.degrees(r.q[:, j]), **_style(name, i), label=name)
        ax.plot(ref.t, np.degrees(ref.q_d[:, j]), **REFERENCE)
        ax.set_title(JOINTS[j])
        ax.set_ylabel("angle [deg]")
        errs = [np.degrees(r.q[:, j] - r.q_d[:, j]) for r in results.values()]
        ts = [r.t for r in results.values()]
        e_ax = axes[1, j]
        for i, (name, r) in enumerate(results.items()):
            e_ax.plot(r.t, errs[i], **_style(name, i), label=name)
        e_ax.axhline(0.0, color="k", lw=0.5)
        if win:
            e_ax.set_xlim(*win)
            lim = _limits(errs, ts, *win)
            if lim:
                e_ax.set_ylim(*lim)
            e_ax.set_ylabel("error q − q_d [deg]")
            e_ax.set_title(f"error in the tracking window ({_span(win)})", fontsize=9)
            s_ax = axes[2, j]
            for i, (name, r) in enumerate(results.items()):
                s_ax.plot(r.t, errs[i], **_style(name, i), label=name)
            s_ax.axhline(0.0, color="k", lw=0.5)
            s_ax.set_xlim(0.0, win[0])
            lim = _limits(errs, ts, 0.0, win[0])
            if lim:
                s_ax.set_ylim(*lim)
            s_ax.set_ylabel("error q − q_d [deg]")
            s_ax.set_title(f"error at the start (0–{win[0]:.3g} s, own scale)", fontsize=9)
        else:
            e_ax.set_ylabel("error q − q_d [deg]")
        axes[-1, j].set_xlabel("time [s]")
        for ax in axes[:, j]:
            _mark_changes(ax, changes, label=True)
            ax.grid(alpha=0.3)
    _shared_legend(fig, axes[0, 0])
    _title(fig, results, "Joint tracking")
    _layout(fig)
    return fig


def load_torques(results: Mapping) -> plt.Figure:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4), sharex=True)
    ref = _longest(results)
    win = tracking_window(ref)
    changes = payload_changes(ref)
    for j in range(3):
        ax = axes[j]
        series, ts = [ref.tau_load[:, j]], [ref.t]
        for i, (name, r) in enumerate(results.items()):
            if np.any(r.d_hat[:, j] != 0.0):
                ax.plot(r.t, r.d_hat[:, j], **_style(name, i), label=f"{name} d̂")
                series.append(r.d_hat[:, j])
                ts.append(r.t)
        ax.plot(ref.t, ref.tau_load[:, j], **dict(REFERENCE, label="true load torque"))
        if win:
            lim = _limits(series, ts, *win)
            if lim:
                ax.set_ylim(*lim)
                _clip_note(ax, series, lim)
        _mark_changes(ax, changes, label=True)
        ax.set_title(JOINTS[j])
        ax.set_xlabel("time [s]")
        ax.set_ylabel("load torque [N·m]")
        ax.grid(alpha=0.3)
    _shared_legend(fig, axes[0])
    _title(fig, results, "Estimated vs true load torque" + (f" (range of {_span(win)})" if win else ""))
    _layout(fig)
    return fig


def valve_voltages(results: Mapping) -> plt.Figure:
    n = len(results)
    fig, axes = plt.subplots(n, 3, figsize=(15, 1.9 * n + 1.4), sharex=True, sharey="col", squeeze=False)
    ref = _longest(results)
    win = tracking_window(ref)
    changes = payload_changes(ref)
    for j in range(3):
        us = [r.u[:, j] for r in results.values()]
        lim = _limits(us, [r.t for r in results.values()], *win) if win else None
        for i, (name, r) in enumerate(results.items()):
            ax = axes[i, j]
            ax.plot(r.t, r.u[:, j], **dict(_style(name, i), ls="-", lw=0.7), label=name)
            _mark_changes(ax, changes, label=True)
            if lim:
                ax.set_ylim(*lim)
                _clip_note(ax, [r.u[:, j]], lim)
            ax.text(0.995, 0.95, name, transform=ax.transAxes, ha="right", va="top", fontsize=8,
                    color=colour(name, i), fontweight="bold")
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel("u [V]")
        axes[0, j].set_title(JOINTS[j])
        axes[-1, j].set_xlabel("time [s]")
    _title(fig, results, "Control input (valve voltage)" + (f", range of {_span(win)}" if win else ""))
    _layout(fig, legend=False)
    return fig


def cartesian_tracking(results: Mapping) -> plt.Figure:
    fig, axes = plt.subplots(2, 3, figsize=(15, 7))
    ref = _longest(results)
    win = tracking_window(ref)
    changes = payload_changes(ref)
    for j, lab in enumerate("xyz"):
        ax, e_ax = axes[0, j], axes[1, j]
        for i, (name, r) in enumerate(results.items()):
            ax.plot(r.t, r.ee[:, j], **_style(name, i), label=name)
        ax.plot(ref.t, ref.ee_d[:, j], **REFERENCE)
        errs = [1e3 * (r.ee[:, j] - r.ee_d[:, j]) for r in results.values()]
        for i, (name, r) in enumerate(results.items()):
            e_ax.plot(r.t, errs[i], **_style(name, i), label=name)
        e_ax.axhline(0.0, color="k", lw=0.5)
        if win:
            e_ax.set_xlim(*win)
            lim = _limits(errs, [r.t for r in results.values()], *win)
            if lim:
                e_ax.set_ylim(*lim)
            e_ax.set_title(f"error in the tracking window ({_span(win)})", fontsize=9)
        ax.set_title(f"end effector {lab}")
        ax.set_ylabel(f"P{lab} [m]")
        e_ax.set_ylabel(f"error P{lab} − P{lab},d [mm]")
        e_ax.set_xlabel("time [s]")
        for a in (ax, e_ax):
            _mark_changes(a, changes, label=True)
            a.grid(alpha=0.3)
    _shared_legend(fig, axes[0, 0])
    _title(fig, results, "Cartesian tracking")
    _layout(fig)
    return fig


def path_3d(results: Mapping) -> plt.Figure:
    fig = plt.figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    ax.computed_zorder = False  # draw in the order given: the reference last, on top
    ref = _longest(results)
    for i, (name, r) in enumerate(results.items()):
        ax.plot(*r.ee.T, **dict(_style(name, i), zorder=2 + i), alpha=0.85, label=name)
    ax.plot(*ref.ee_d.T, **dict(REFERENCE, lw=1.6, zorder=10))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=8, bbox_to_anchor=(0.0, 1.0))
    _title(fig, results, "End-effector path")
    return fig


def fuzzy_gains(results: Mapping) -> plt.Figure:
    fig, axes = plt.subplots(2, 3, figsize=(15, 6.6), sharex=True)
    ref = _longest(results)
    win = tracking_window(ref)
    changes = payload_changes(ref)
    for row, (key, label) in enumerate((("K1", "K1 [1/s]"), ("Km", "Km [1/s]"))):
        for j in range(3):
            ax = axes[row, j]
            drawn, ts = [], []
            for i, (name, r) in enumerate(results.items()):
                y = getattr(r, key)[:, j]
                if np.any(y != 0.0):  # a controller without this gain logs zeros: not drawn
                    ax.plot(r.t, y, **_style(name, i), label=name)
                    drawn.append(y)
                    ts.append(r.t)
            if not drawn:
                ax.text(0.5, 0.5, f"no controller here has {key}", transform=ax.transAxes, ha="center",
                        va="center", color="0.4")
            elif win:
                lim = _limits(drawn, ts, *win)
                if lim:
                    ax.set_ylim(*lim)
                    _clip_note(ax, drawn, lim)
            _mark_changes(ax, changes, label=True)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(JOINTS[j])
            else:
                ax.set_xlabel("time [s]")
    _shared_legend(fig, axes[0, 0] if axes[0, 0].get_legend_handles_labels()[0] else axes[1, 0])
    _title(fig, results, "Gains K1 (FLS 1 or fixed) and Km (FLS 2)" + (f", range of {_span(win)}" if win else ""))
    _layout(fig)
    return fig


def payload_schedule(results: Mapping) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(7, 3))
    r = _longest(results)
    ax.step(r.t, r.payload_kg, where="post", color="k")
    _mark_changes(ax, payload_changes(r))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("payload [kg]")
    ax.grid(alpha=0.3)
    _title(fig, results, "Payload at the end effector")
    fig.tight_layout()
    return fig


FIGURES = {
    "joint_tracking": joint_tracking,
    "load_torques": load_torques,
    "valve_voltages": valve_voltages,
    "cartesian_tracking": cartesian_tracking,
    "path_3d": path_3d,
    "fuzzy_gains": fuzzy_gains,
    "payload_schedule": payload_schedule,
}


FORMATS = ("png", "svg")


def write_figures(results: Mapping, out_dir: str | Path, formats=FORMATS) -> list[Path]:
    """Draw every figure and save it in ``out_dir`` as ``<name>.<fmt>``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fn in FIGURES.items():
        fig = fn(results)
        for fmt in formats:
            p = out / f"{name}.{fmt}"
            fig.savefig(p, dpi=110)
            paths.append(p)
        plt.close(fig)
    return paths
