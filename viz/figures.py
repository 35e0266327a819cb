"""matplotlib figures like the paper's, from one or several results of the same scenario.

Each function takes ``results``: a mapping controller name → :class:`hydroarm.sim.Result`, and
returns a matplotlib Figure; :func:`write_figures` saves all of them as PNG and SVG. One colour
per controller, the same in every figure; the reference is black dashed.

- :func:`joint_tracking`: q and q_d per joint, and the error (paper Fig. 10, 13, 16);
- :func:`load_torques`: estimated d̂ vs true load torque per joint (Fig. 11, 14, 19);
- :func:`valve_voltages`: u per joint (Fig. 12, 15, 20);
- :func:`cartesian_tracking` and :func:`path_3d`: end effector x, y, z over time and in 3D (Fig. 17, 18);
- :func:`fuzzy_gains`: K1 and Km over time;
- :func:`payload_schedule`: payload mass over time (Fig. 9).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["COLOURS", "cartesian_tracking", "colour", "fuzzy_gains", "joint_tracking", "load_torques",
           "path_3d", "payload_schedule", "valve_voltages", "write_figures"]

COLOURS = {"pid": "#7f7f7f", "bsmc": "#1f77b4", "fbsmc": "#2ca02c", "afbsmc": "#d62728"}
_EXTRA = ["#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#ff7f0e"]
JOINTS = ("joint 1 (base yaw)", "joint 2 (shoulder)", "joint 3 (elbow)")


def colour(name: str, order: int = 0) -> str:
    """The controller's colour (fixed for the built-in names)."""
    return COLOURS.get(name, _EXTRA[order % len(_EXTRA)])


def _first(results):
    return next(iter(results.values()))


def _title(fig, results, what):
    sc = _first(results).meta.get("scenario", "")
    fig.suptitle(f"{what} — {sc}" if sc else what)


def joint_tracking(results: Mapping) -> plt.Figure:
    fig, axes = plt.subplots(2, 3, figsize=(15, 7), sharex=True)
    ref = _first(results)
    for j in range(3):
        axes[0, j].plot(ref.t, np.degrees(ref.q_d[:, j]), "k--", lw=1.2, label="reference")
        for i, (name, r) in enumerate(results.items()):
            axes[0, j].plot(r.t, np.degrees(r.q[:, j]), color=colour(name, i), lw=1.0, label=name)
            axes[1, j].plot(r.t, np.degrees(r.q[:, j] - r.q_d[:, j]), color=colour(name, i), lw=1.0, label=name)
        axes[0, j].set_title(JOINTS[j])
        axes[0, j].set_ylabel("angle [deg]")
        axes[1, j].set_ylabel("error q − q_d [deg]")
        axes[1, j].set_xlabel("time [s]")
        axes[1, j].axhline(0.0, color="k", lw=0.5)
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    _title(fig, results, "Joint tracking")
    fig.tight_layout()
    return fig


def load_torques(results: Mapping) -> plt.Figure:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4), sharex=True)
    ref = _first(results)
    for j in range(3):
        axes[j].plot(ref.t, ref.tau_load[:, j], "k--", lw=1.2, label="true load torque")
        for i, (name, r) in enumerate(results.items()):
            if np.any(r.d_hat[:, j] != 0.0):
                axes[j].plot(r.t, r.d_hat[:, j], color=colour(name, i), lw=1.0, label=f"{name} d̂")
        axes[j].set_title(JOINTS[j])
        axes[j].set_xlabel("time [s]")
        axes[j].set_ylabel("load torque [N·m]")
        axes[j].grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    _title(fig, results, "Estimated vs true load torque")
    fig.tight_layout()
    return fig


def valve_voltages(results: Mapping) -> plt.Figure:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4), sharex=True)
    for j in range(3):
        for i, (name, r) in enumerate(results.items()):
            axes[j].plot(r.t, r.u[:, j], color=colour(name, i), lw=0.8, label=name)
        axes[j].set_title(JOINTS[j])
        axes[j].set_xlabel("time [s]")
        axes[j].set_ylabel("valve command [V]")
        axes[j].grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    _title(fig, results, "Control input (valve voltage)")
    fig.tight_layout()
    return fig


def cartesian_tracking(results: Mapping) -> plt.Figure:
    fig, axes = plt.subplots(1, 3, figsize=(15, 4), sharex=True)
    ref = _first(results)
    for j, lab in enumerate("xyz"):
        axes[j].plot(ref.t, ref.ee_d[:, j], "k--", lw=1.2, label="reference")
        for i, (name, r) in enumerate(results.items()):
            axes[j].plot(r.t, r.ee[:, j], color=colour(name, i), lw=1.0, label=name)
        axes[j].set_title(f"end effector {lab}")
        axes[j].set_xlabel("time [s]")
        axes[j].set_ylabel(f"P{lab} [m]")
        axes[j].grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    _title(fig, results, "Cartesian tracking")
    fig.tight_layout()
    return fig


def path_3d(results: Mapping) -> plt.Figure:
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ref = _first(results)
    ax.plot(*ref.ee_d.T, "k--", lw=1.2, label="reference")
    for i, (name, r) in enumerate(results.items()):
        ax.plot(*r.ee.T, color=colour(name, i), lw=1.0, label=name)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="best", fontsize=8)
    _title(fig, results, "End-effector path")
    return fig


def fuzzy_gains(results: Mapping) -> plt.Figure:
    fig, axes = plt.subplots(2, 3, figsize=(15, 6), sharex=True)
    for j in range(3):
        for i, (name, r) in enumerate(results.items()):
            axes[0, j].plot(r.t, r.K1[:, j], color=colour(name, i), lw=0.8, label=name)
            axes[1, j].plot(r.t, r.Km[:, j], color=colour(name, i), lw=0.8, label=name)
        axes[0, j].set_title(JOINTS[j])
        axes[0, j].set_ylabel("K1 [N·m·s/rad]")
        axes[1, j].set_ylabel("Km [N·m·s/rad]")
        axes[1, j].set_xlabel("time [s]")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    _title(fig, results, "Gains K1 (FLS 1) and Km (FLS 2)")
    fig.tight_layout()
    return fig


def payload_schedule(results: Mapping) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(7, 3))
    r = _first(results)
    ax.step(r.t, r.payload_kg, where="post", color="k")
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
