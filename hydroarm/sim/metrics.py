"""Metrics of a run: tracking errors overall and per payload segment, effort, chattering.

All errors are e = q − q_d [rad] (reported also in deg for reading). Per joint and overall RMSE
and max |e| over the whole run and over each payload segment; peak error and recovery time after
each payload change (time for the 50 ms moving RMS of ‖e‖ to fall to half its peak,
:func:`recovery_time`); RMS voltage; fraction of time in saturation; chattering index (total
variation of u per second [V/s]); observer error RMS (d̂ − τ_load).
"""

from __future__ import annotations

import numpy as np

__all__ = ["compute_metrics"]


def _rms(x, axis=0):
    return np.sqrt(np.mean(np.square(x), axis=axis)) if len(x) else np.full(np.shape(x)[1:], np.nan)


def recovery_time(t, err, window: int, search: int) -> float:
    """Seconds from ``t[0]`` (a payload change) until the error has recovered half-way: the first
    time after its peak (within the first ``search`` samples) that the moving RMS of the error norm
    ‖e‖ over ``window`` samples is down to half that peak. NaN if it is not within the segment.

    A half-decay time, because a tracking error along a trajectory has no fixed steady level to
    settle to (the payload also changes the level itself), while its peak after a step is sharp."""
    n = len(t)
    if n < window + 1:
        return float("nan")
    sq = np.sum(np.square(err), axis=1)
    c = np.concatenate([[0.0], np.cumsum(sq)])
    mov = np.sqrt((c[window:] - c[:-window]) / window)  # mov[i]: samples i .. i+window-1
    k_peak = int(np.argmax(mov[:max(1, min(search, len(mov)))]))
    below = np.nonzero(mov[k_peak:] <= 0.5 * mov[k_peak])[0]
    if len(below) == 0:
        return float("nan")
    return float(t[k_peak + below[0] + window - 1] - t[0])


def compute_metrics(result) -> dict:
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
            window = e[a:min(b, a + int(round(2.0 / dt)))]
            seg["peak_error_after_change_rad"] = np.abs(window).max(axis=0).tolist()
            seg["recovery_time_s"] = recovery_time(t[a:b], e[a:b], window=max(1, int(round(0.05 / dt))),
                                                   search=int(round(2.0 / dt)))
        segments.append(seg)
    m["segments"] = segments
    return m


def _fmt_mean(values) -> str:
    return "—" if values is None else f"{np.mean(values):.2f}"


def metrics_table(metrics: dict[str, dict]) -> str:
    """A Markdown table comparing controllers (name → :func:`compute_metrics` output)."""
    lines = [
        "| controller | RMSE q1 [deg] | RMSE q2 [deg] | RMSE q3 [deg] | RMSE all [deg] | max abs e [deg] "
        "| RMS u [V] | saturated [%] | chattering [V/s] | observer RMS [N·m] | status |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m in metrics.items():
        rm = m["rmse_deg"]
        lines.append(
            f"| {name} | {rm[0]:.3f} | {rm[1]:.3f} | {rm[2]:.3f} | {np.degrees(m['rmse_overall_rad']):.3f} "
            f"| {max(m['max_abs_error_deg']):.3f} | {np.mean(m['rms_voltage_V']):.2f} "
            f"| {100 * np.mean(m['saturation_fraction']):.1f} | {np.mean(m['chattering_V_per_s']):.0f} "
            f"| {_fmt_mean(m['observer_error_rms_Nm'])} | {m['status']} |")
    segs = next(iter(metrics.values()))["segments"]
    if len(segs) > 1:
        head = " | ".join(f"{s['t_start_s']:g}–{s['t_end_s']:.3g} s, {s['payload_kg']:g} kg" for s in segs)
        lines += ["", "Overall RMSE [deg] per payload segment, and peak error [deg] / recovery time [s] after "
                      "each change (rec.: time for the error's 50 ms moving RMS to halve from its peak; nan: "
                      "not within the segment, the load keeps the error up):", "",
                  f"| controller | {head} |", "|---|" + "---|" * len(segs)]
        for name, m in metrics.items():
            cells = []
            for s in m["segments"]:
                cell = f"{np.degrees(np.sqrt(np.mean(np.square(s['rmse_rad'])))):.3f}"
                if "peak_error_after_change_rad" in s:
                    cell += f" (peak {np.degrees(max(s['peak_error_after_change_rad'])):.2f}, " \
                            f"rec. {s['recovery_time_s']:.2f})"
                cells.append(cell)
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
