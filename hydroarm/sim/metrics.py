"""Metrics of a run (issue 6): tracking errors overall and per payload segment, effort, chattering.

All errors are e = q − q_d [rad] (reported also in deg for reading). Per joint and overall RMSE
and max |e| over the whole run and over each payload segment; peak error and recovery time after
each payload change (time until the 0.1 s moving RMS error is back within 1.5× its level before
the change, :func:`recovery_time`); RMS voltage; fraction of time in saturation; chattering index (total
variation of u per second [V/s]); observer error RMS (d̂ − τ_load).
"""

from __future__ import annotations

import numpy as np

__all__ = ["compute_metrics"]


def _rms(x, axis=0):
    return np.sqrt(np.mean(np.square(x), axis=axis)) if len(x) else np.full(np.shape(x)[1:], np.nan)


def recovery_time(t, err, window: int, before) -> float:
    """Seconds from ``t[0]`` (a payload change) until the error has recovered: the first time,
    after it first rises above its normal level, that the moving RMS of every joint's error over
    ``window`` samples is back within 1.5× that level plus 1e-4 rad. The normal level of a joint is
    the larger of its RMS over the 0.5 s before the change (``before``, shape (3,)) and the median
    of its moving RMS over the segment (the new normal under the new payload). 0 if the change
    never raises the error above normal; NaN if it does not come back within the segment."""
    n = len(t)
    if n < window + 1:
        return float("nan")
    sq = np.square(err)
    c = np.cumsum(np.vstack([np.zeros((1, err.shape[1])), sq]), axis=0)
    mov = np.sqrt((c[window:] - c[:-window]) / window)  # mov[i]: samples i .. i+window-1
    bound = 1.5 * np.maximum(np.asarray(before), np.median(mov, axis=0)) + 1e-4
    exceeded = np.any(mov > bound, axis=1)
    if not exceeded.any():
        return 0.0
    after_peak = np.argmax(exceeded)  # the disturbance shows first ...
    back = np.nonzero(~exceeded[after_peak:])[0]  # ... then the error comes back
    if len(back) == 0:
        return float("nan")
    return float(t[after_peak + back[0] + window - 1] - t[0])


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
    for a, b in zip(bounds[:-1], bounds[1:]):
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
            pre = e[max(0, a - int(round(0.5 / dt))):a]
            seg["recovery_time_s"] = recovery_time(t[a:b], e[a:b], window=max(1, int(round(0.1 / dt))),
                                                   before=np.sqrt(np.mean(np.square(pre), axis=0)))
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
        lines += ["", f"Overall RMSE [deg] per payload segment, and peak error [deg] / recovery time [s] after "
                      f"each change:", "", f"| controller | {head} |", "|---|" + "---|" * len(segs)]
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
