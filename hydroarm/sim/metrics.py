"""Metrics of a run: tracking errors overall, in a time window and per payload segment, effort,
chattering, joint speeds against the URDF's limits, and FLS 2's input clipping.

All errors are e = q − q_d [rad] (reported also in deg for reading). Per joint and overall RMSE
and max |e| over the whole run, inside ``metrics.window = [t0, t1]`` (``window``: samples with
t0 ≤ t_k ≤ t1; ``[t0]`` runs to the end; a t1 past the end is the end) and over each payload
segment; after each payload change, the peak |e| over the next 2 s and the RMS of ‖e‖ over the
0.5 s before it and the 2 s after it; RMS voltage; fraction of time in
saturation; chattering index (total variation of u per second [V/s]); observer error RMS
(d̂ − τ_load).

Per joint, over the whole run: the peak speed max|q̇| [rad/s] and the share of samples with
|q̇| above the plant URDF's velocity limit (``speed_above_limit_fraction``). For a controller with
FLS 2 (AFBSMC), the share of samples at which each of FLS 2's inputs (observed load torques
d̂_j, d̂_i, Table 2) was outside its universe and so clipped to its edge
(``fls2_input_clipped_fraction``). Both need the facts :func:`run_facts` records in the run's
``meta`` (limits, universes); without them these entries are None.
"""

from __future__ import annotations

import numpy as np

__all__ = ["compute_metrics", "metrics_table", "run_facts", "window_label"]


def run_facts(arm, controller) -> dict:
    """What the metrics need to know about the machine a run used, for ``Result.meta``: the
    plant's URDF limits and, for a controller with FLS 2, its input pairing and universes."""
    facts = {"joint_limits": {"lower_rad": arm.lower_limits.tolist(), "upper_rad": arm.upper_limits.tolist(),
                              "velocity_rad_s": arm.velocity_limits.tolist()}}
    fls2 = getattr(controller, "fls2", None)
    if fls2 is not None and hasattr(fls2, "systems"):
        facts["fls2_inputs"] = {
            "input1_joint": list(fls2.input1_joint), "input2_joint": list(fls2.input2_joint),  # 0-based
            "input1_universe": [list(sy.input1.universe) for sy in fls2.systems],
            "input2_universe": [list(sy.input2.universe) for sy in fls2.systems],
        }
    return facts


def _rms(x, axis=0):
    return np.sqrt(np.mean(np.square(x), axis=axis)) if len(x) else np.full(np.shape(x)[1:], np.nan)


AFTER_CHANGE_S = 2.0  # [s] after a payload change: its peak error and RMS
BEFORE_CHANGE_S = 0.5  # [s] before a payload change: the RMS the one after is compared with

# No recovery time is reported: along a moving reference the error has no steady level to come
# back to (it follows the reference's phase), and the new load shifts its level, so a "time to
# recover" depends on the threshold more than on the controller (a half-decay time read NaN for
# the 20 kg segment and the decay of a small bump elsewhere). The peak and the RMS after a change
# against the RMS before it say what the paper's figures show.


def _scenario_window(result):
    """``metrics.window`` of the result's scenario, or () where the scenario cannot be read."""
    from hydroarm.errors import HydroarmError

    try:
        return tuple(result.scenario.metrics.window)
    except (HydroarmError, ValueError, TypeError, AttributeError):
        return ()


def _window_metrics(t, e, window) -> dict:
    t0 = float(window[0])
    t1 = float(window[1]) if len(window) > 1 else float("inf")
    inside = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    ew = e[inside]
    n = int(inside.sum())
    m = {
        "requested_s": [float(x) for x in window],  # as given: [t0] runs to the end
        "t0_s": t0,
        "t1_s": min(t1, float(t[-1])) if len(t) else t1,  # the window's end inside the run
        "samples": n,
        "rmse_rad": _rms(ew).tolist(),
        "rmse_overall_rad": float(np.sqrt(np.mean(np.square(ew)))) if n else float("nan"),
        "max_abs_error_rad": np.abs(ew).max(axis=0).tolist() if n else [float("nan")] * 3,
    }
    m["rmse_deg"] = np.degrees(m["rmse_rad"]).tolist()
    m["max_abs_error_deg"] = np.degrees(m["max_abs_error_rad"]).tolist()
    return m


def _clipped_fraction(d_hat, facts) -> dict | None:
    """Share of samples, per joint i, at which FLS 2's input1 (d̂ of its partner joint), input2
    (d̂_i) or either was outside its universe (FLS 2 then acts as at the universe's edge)."""
    if facts is None or not len(d_hat):
        return None
    out, either = {}, np.zeros((len(d_hat), len(facts["input1_joint"])), bool)
    for key in ("input1", "input2"):
        x = d_hat[:, np.asarray(facts[f"{key}_joint"], int)]
        uni = np.asarray(facts[f"{key}_universe"], float)
        clipped = (x < uni[:, 0]) | (x > uni[:, 1])
        out[key] = np.mean(clipped, axis=0).tolist()
        either |= clipped
    out["either"] = np.mean(either, axis=0).tolist()
    return out


def compute_metrics(result, window=None) -> dict:
    """The metrics dict of a :class:`~hydroarm.sim.result.Result` (saved as ``metrics.json``).

    ``window`` ([t0] or [t0, t1] [s]) overrides the scenario's ``metrics.window``; ``()``: none."""
    s = result.series
    t, e = s["t"], s["q"] - s["q_d"]
    u = s["u"]
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    duration = float(t[-1] - t[0]) + dt if len(t) else 0.0
    m = {
        "status": result.status,
        "samples": int(len(t)),
        "duration_s": duration,
        "rmse_rad": _rms(e).tolist(),
        "rmse_overall_rad": float(np.sqrt(np.mean(np.square(e)))) if len(t) else float("nan"),
        "max_abs_error_rad": np.abs(e).max(axis=0).tolist() if len(t) else [float("nan")] * 3,
        "rms_voltage_V": _rms(u).tolist(),
        "saturation_fraction": np.mean(s["saturated"], axis=0).tolist() if len(t) else [0.0] * 3,
        "chattering_V_per_s": (np.abs(np.diff(u, axis=0)).sum(axis=0) / duration).tolist() if len(t) > 1 else [0.0] * 3,
        # only for controllers with an observer (d̂ not identically zero)
        "observer_error_rms_Nm": (_rms(s["d_hat"] - s["tau_load"]).tolist() if np.any(s["d_hat"] != 0.0)
                                  else None),
    }
    m["rmse_deg"] = np.degrees(m["rmse_rad"]).tolist()
    m["max_abs_error_deg"] = np.degrees(m["max_abs_error_rad"]).tolist()
    window = _scenario_window(result) if window is None else tuple(window)
    m["window"] = _window_metrics(t, e, window) if window else None
    # joint speeds against the URDF's velocity limits
    meta = getattr(result, "meta", None) or {}
    has_speed = "qd" in s and len(t) > 0  # a rig log may hold no true velocity
    speed = np.abs(s["qd"]) if has_speed else None
    m["peak_speed_rad_s"] = speed.max(axis=0).tolist() if has_speed else None
    vlim = (meta.get("joint_limits") or {}).get("velocity_rad_s")
    m["velocity_limit_rad_s"] = vlim
    m["speed_above_limit_fraction"] = (np.mean(speed > np.asarray(vlim), axis=0).tolist()
                                       if vlim is not None and has_speed else None)
    m["fls2_input_clipped_fraction"] = _clipped_fraction(s["d_hat"], meta.get("fls2_inputs"))
    # payload segments
    pay = s["payload_kg"]
    change = np.nonzero(np.diff(pay) != 0)[0] + 1
    bounds = [0, *change.tolist(), len(t)]
    segments = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if b <= a:
            continue
        seg = {
            "t_start_s": float(t[a]),
            "t_end_s": float(t[b - 1]),
            "payload_kg": float(pay[a]),
            "rmse_rad": _rms(e[a:b]).tolist(),
            "max_abs_error_rad": np.abs(e[a:b]).max(axis=0).tolist(),
        }
        if a > 0:
            after = e[a:min(b, a + int(round(AFTER_CHANGE_S / dt)))]
            before = e[max(0, a - int(round(BEFORE_CHANGE_S / dt))):a]
            seg["peak_error_after_change_rad"] = np.abs(after).max(axis=0).tolist()
            seg["error_after_change_rms_rad"] = float(np.sqrt(np.mean(np.sum(np.square(after), axis=1))))
            seg["error_before_change_rms_rad"] = float(np.sqrt(np.mean(np.sum(np.square(before), axis=1))))
        segments.append(seg)
    m["segments"] = segments
    return m


def _fmt_mean(values) -> str:
    return "—" if values is None else f"{np.mean(values):.2f}"


def window_label(w: dict) -> str:
    req = w.get("requested_s", [w["t0_s"], w["t1_s"]])
    return f"{req[0]:g}–{req[1]:g} s" if len(req) > 1 else f"from {req[0]:g} s"


def _pct3(values) -> str:
    return "—" if values is None else ", ".join(f"{100 * v:.1f}" for v in values)


def metrics_table(metrics: dict[str, dict]) -> str:
    """A Markdown table comparing controllers (name → :func:`compute_metrics` output).

    With a ``metrics.window``, each error cell reads "whole run / window"; a second table gives
    the joint speeds against the URDF's limits and how often FLS 2's inputs were clipped."""
    windows = [m["window"] for m in metrics.values() if m.get("window")]
    win = windows[0] if windows else None
    tag = " (run / win)" if win else ""
    lines = [
        f"| controller | RMSE q1 [deg]{tag} | RMSE q2 [deg]{tag} | RMSE q3 [deg]{tag} | RMSE all [deg]{tag} "
        f"| max abs e [deg]{tag} | RMS u [V] | saturated [%] | chattering [V/s] | observer RMS [N·m] | status |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]

    def pair(whole: float, w: dict | None, key, reduce=None) -> str:
        cell = f"{whole:.3f}"
        if win:
            if w is None or not w["samples"]:
                return cell + " / —"
            v = w[key] if reduce is None else reduce(w[key])
            cell += f" / {v:.3f}"
        return cell

    for name, m in metrics.items():
        rm, w = m["rmse_deg"], m.get("window")
        cells = [pair(rm[j], w, "rmse_deg", lambda x, j=j: x[j]) for j in range(3)]
        cells.append(pair(np.degrees(m["rmse_overall_rad"]), w, "rmse_overall_rad", np.degrees))
        cells.append(pair(max(m["max_abs_error_deg"]), w, "max_abs_error_deg", max))
        lines.append(
            f"| {name} | " + " | ".join(cells) + f" | {np.mean(m['rms_voltage_V']):.2f} "
            f"| {100 * np.mean(m['saturation_fraction']):.1f} | {np.mean(m['chattering_V_per_s']):.0f} "
            f"| {_fmt_mean(m['observer_error_rms_Nm'])} | {m['status']} |")
    if win:
        lines += ["", f"Error columns: whole run / inside the window (win: metrics.window, {window_label(win)}, "
                      f"{win['samples']} samples)."]
    if any(m.get("peak_speed_rad_s") is not None for m in metrics.values()):
        lims = next((m.get("velocity_limit_rad_s") for m in metrics.values() if m.get("velocity_limit_rad_s")), None)
        lim = f" (URDF limits {', '.join(f'{v:g}' for v in lims)} rad/s)" if lims else ""
        lines += ["", f"Joint speeds over the whole run{lim}, and the share of samples at which FLS 2's inputs "
                      f"(observed load torques) were outside their universes:", "",
                  "| controller | peak speed q1, q2, q3 [rad/s] | above velocity limit q1, q2, q3 [%] "
                  "| FLS 2 inputs clipped q1, q2, q3 [%] |", "|---|---|---|---|"]
        for name, m in metrics.items():
            clip = m.get("fls2_input_clipped_fraction")
            peak = m.get("peak_speed_rad_s")
            lines.append(f"| {name} | {'—' if peak is None else ', '.join(f'{v:.2f}' for v in peak)} "
                         f"| {_pct3(m.get('speed_above_limit_fraction'))} "
                         f"| {_pct3(None if clip is None else clip['either'])} |")
    segs = next(iter(metrics.values()))["segments"]
    if len(segs) > 1:
        head = " | ".join(f"{s['t_start_s']:g}–{s['t_end_s']:.3g} s, {s['payload_kg']:g} kg" for s in segs)
        lines += ["", f"Overall RMSE [deg] per payload segment; after each change, the peak |e| [deg] in the "
                      f"{AFTER_CHANGE_S:g} s after it, and the RMS of ‖e‖ [deg] in the {AFTER_CHANGE_S:g} s after it "
                      f"against the {BEFORE_CHANGE_S:g} s before it (no recovery time: along a moving reference "
                      "the error has no steady level to return to, see hydroarm/sim/metrics.py):", "",
                  f"| controller | {head} |", "|---|" + "---|" * len(segs)]
        for name, m in metrics.items():
            cells = []
            for s in m["segments"]:
                cell = f"{np.degrees(np.sqrt(np.mean(np.square(s['rmse_rad'])))):.3f}"
                if "peak_error_after_change_rad" in s:
                    cell += (f" (peak {np.degrees(max(s['peak_error_after_change_rad'])):.2f}, RMS "
                             f"{np.degrees(s['error_before_change_rms_rad']):.2f} → "
                             f"{np.degrees(s['error_after_change_rms_rad']):.2f})")
                cells.append(cell)
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
