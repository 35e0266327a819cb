"""What ``identify`` writes: the fitted hydraulics file, a Markdown and JSON report, the figures.

The fitted machine is a complete hydraulics file (the schema of ``urdf/hydroarm.hydraulics.toml``,
:mod:`hydroarm.actuators.hydraulics`), headed by comments naming the logs and the fitted values
with their intervals; a scenario uses it with ``--set plant.hydraulics=FILE`` (or
``controller.hydraulics``). The payload is not part of a hydraulics file: a fitted payload is
reported, and a scenario sets it with ``--set payload.masses=[...]``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hydroarm.errors import HydroarmError
from hydroarm.identify.fit import SIGNALS

__all__ = ["figures", "hydraulics_toml", "markdown", "write_report"]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} as TOML")


def hydraulics_toml(h, header: list[str] = ()) -> str:
    """A hydraulics file for ``h`` (a :class:`~hydroarm.actuators.hydraulics.Hydraulics`), every
    field written out; ``header`` lines become comments at the top."""
    from hydroarm.actuators.hydraulics import hydraulics_dict

    d = hydraulics_dict(h)
    lines = [f"# {line}" if line else "#" for line in header]
    tables = [(k, v) for k, v in d.items() if isinstance(v, dict)]
    lines += [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for name, table in tables:
        lines += ["", f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _fmt(x: float) -> str:
    return "inf" if not math.isfinite(x) else f"{x:.4g}"


def markdown(fit, validation: dict | None = None) -> str:
    """The report: parameters with 95 % intervals, identifiability, correlation, errors per signal."""
    d = fit.to_dict()
    out = [f"# Identification: {', '.join(d['logs'])}", "",
           f"{len(fit.specs)} parameters, {d['n_segments']} segments of {d['segment_s']:g} [s], signals "
           f"{', '.join(d['signals'])}; {d['nfev']} least-squares steps, {d['evaluations']} replays, "
           f"{d['wall_s']:.1f} [s]; residual σ {d['residual_sigma']:.3g} (scale units); {d['message']}", "",
           "| parameter | unit | nominal | fitted | fitted / nominal | ±95 % (fit) | ±95 % (sensor level) | "
           "identifiable |", "|---|---|---|---|---|---|---|---|"]
    for p in d["parameters"]:
        ratio = "" if p["ratio"] is None else f"{p['ratio']:.4f}"
        mark = "yes" if p["identifiable"] else ("**no** (on a bound)" if p["at_bound"] else "**no**")
        out.append(f"| {p['name']} | {p['unit']} | {_fmt(p['nominal'])} | {_fmt(p['fitted'])} | {ratio} | "
                   f"{_fmt(p['ci95'])} | {_fmt(p['ci95_sensor'])} | {mark} |")
    out += ["", f"Poorly identifiable from these logs (relative 95 % half-width above {d['ci_threshold']:g}, or on a "
                f"bound): {', '.join(d['poorly_identifiable']) or 'none'}.", "",
            f"Singular values of the scaled Jacobian: {', '.join(_fmt(s) for s in d['singular_values'])} "
            f"(condition number {_fmt(d['condition_number'])}).", "", "Correlation:", "",
            "| | " + " | ".join(fit.names) + " |", "|---" * (len(fit.names) + 1) + "|"]
    for name, row in zip(fit.names, fit.correlation, strict=True):
        out.append(f"| {name} | " + " | ".join("" if not np.isfinite(c) else f"{c:+.2f}" for c in row) + " |")
    out += ["", "RMS replay error per signal (segments from the measured state):", "",
            "| signal | unit | nominal | fitted |", "|---|---|---|---|"]
    for k, v in d["errors"]["nominal"].items():
        out.append(f"| {k} | {v['unit']} | {v['rms']:.4g} | {d['errors']['fitted'][k]['rms']:.4g} |")
    if validation:
        out += ["", f"Held-out logs ({', '.join(validation['logs'])}): RMS prediction error per signal", "",
                "| signal | unit | nominal | fitted | fitted / nominal |", "|---|---|---|---|---|"]
        for k, v in validation["nominal"].items():
            f = validation["fitted"][k]["rms"]
            out.append(f"| {k} | {v['unit']} | {v['rms']:.4g} | {f:.4g} | {f / v['rms']:.3f} |")
    return "\n".join(out) + "\n"


def figures(fit, out_dir: Path, window_s: float = 4.0, formats=("png",)) -> list[Path]:
    """Per log: measured against replayed (nominal and fitted) angles, velocities, pressures over
    the first ``window_s`` [s]; each replayed segment starts from the measured state."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rp = fit.replay
    nominal = rp.simulate(np.array([s.nominal for s in fit.specs]))
    fitted = rp.simulate(fit.values)
    paths = []
    for i, lg in enumerate(rp.logs):
        fig, axes = plt.subplots(3, 3, figsize=(13, 8), sharex=True)
        n = min(len(lg), int(round(window_s / lg.dt_control)) + 1)
        meas = {"q": lg.q, "qd": lg.qd, "p": lg.p}
        for row, (sig, scale, unit) in enumerate((("q", 180 / math.pi, "deg"), ("qd", 180 / math.pi, "deg/s"),
                                                  ("p", 1e-5, "bar"))):
            for j in range(3):
                ax = axes[row, j]
                cols = [2 * j, 2 * j + 1] if sig == "p" else [j]
                for c in cols:
                    ax.plot(lg.t[:n], meas[sig][:n, c] * scale, color="0.55", lw=0.8,
                            label="measured" if c == cols[0] else None)
                for seg, sn, sf in zip(rp.segments, nominal, fitted, strict=True):
                    li, k0, L = seg
                    if li != i or k0 >= n:
                        continue
                    t = lg.t[k0 + 1:k0 + L + 1]
                    base = SIGNALS[sig][0].start
                    for c in cols:
                        first = k0 == 0 and c == cols[0]
                        ax.plot(t, sn[:, base + c] * scale, color="tab:red", lw=0.9, ls="--",
                                label="nominal" if first else None)
                        ax.plot(t, sf[:, base + c] * scale, color="tab:blue", lw=0.9,
                                label="fitted" if first else None)
                ax.set_ylabel(f"{sig}{j + 1} [{unit}]" if sig != "p" else f"P1_{j + 1}, P2_{j + 1} [{unit}]")
                ax.grid(alpha=0.3)
        for ax in axes[-1]:
            ax.set_xlabel("t [s]")
        axes[0, 0].legend(loc="best", fontsize=8)
        fig.suptitle(f"{lg.name}: measured vs replayed ({len(fit.specs)} parameters, segments of "
                     f"{fit.extra['segment_s']:g} s from the measured state)")
        fig.tight_layout()
        for fmt in formats:
            p = out_dir / f"fit-{i + 1}-{_safe(lg.name)}.{fmt}"
            fig.savefig(p, dpi=100)
            paths.append(p)
        plt.close(fig)
    return paths


def validation_figure(validation: dict, path: Path) -> Path:
    """Bar chart: held-out RMS error per signal column, nominal against fitted machine."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sigs = list(validation["nominal"])
    fig, axes = plt.subplots(1, len(sigs), figsize=(4.2 * len(sigs), 3.4))
    axes = np.atleast_1d(axes)
    for ax, k in zip(axes, sigs, strict=True):
        nom = validation["nominal"][k]["per_column"]
        fit = validation["fitted"][k]["per_column"]
        x = np.arange(len(nom))
        ax.bar(x - 0.2, list(nom.values()), 0.4, color="tab:red", label="nominal")
        ax.bar(x + 0.2, list(fit.values()), 0.4, color="tab:blue", label="fitted")
        ax.set_xticks(x, list(nom))
        ax.set_yscale("log")
        ax.set_ylabel(f"RMS error [{validation['nominal'][k]['unit']}]")
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"held-out prediction error: {', '.join(validation['logs'])}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)[:60]


def write_report(fit, out_dir, validation: dict | None = None, header: list[str] = (),
                 window_s: float = 4.0) -> dict[str, Path]:
    """Write ``fitted.hydraulics.toml``, ``identify.md``, ``identify.json`` and the figures."""
    d = Path(out_dir)
    try:
        d.mkdir(parents=True, exist_ok=True)
        paths = {"hydraulics": d / "fitted.hydraulics.toml", "markdown": d / "identify.md",
                 "json": d / "identify.json"}
        lines = list(header) + ["fitted by hydroarm identify from " + ", ".join(fit.extra["logs"])]
        from hydroarm.identify.params import apply_params

        written = apply_params(fit.hydraulics, fit.specs, fit.values)[0] == fit.hydraulics
        for s, v, c in zip(fit.specs, fit.values, np.maximum(fit.ci95, fit.ci95_sensor), strict=True):
            poor = s.name in fit.poorly_identifiable
            note = ("  POORLY IDENTIFIABLE: " + ("written as fitted" if written else "left at the nominal value")
                    if poor else "")
            lines.append(f"{s.name} = {v:.6g} ± {c:.3g} [{s.unit}] (95 %; nominal {s.nominal:.6g}){note}")
        if fit.payload_kg is not None:
            lines.append(f"payload fitted: {fit.payload_kg:.4g} [kg] (not part of this file: set payload.masses)")
        paths["hydraulics"].write_text(hydraulics_toml(fit.hydraulics, lines))
        paths["markdown"].write_text(markdown(fit, validation))
        data = fit.to_dict()
        if validation:
            data["validation"] = validation
        paths["json"].write_text(json.dumps(data, indent=2))
        for i, p in enumerate(figures(fit, d, window_s)):
            paths[f"figure{i + 1}"] = p
        if validation:
            paths["validation_figure"] = validation_figure(validation, d / "validation.png")
    except OSError as exc:
        raise HydroarmError(f"cannot write the identification report to {str(d)!r}: {exc.strerror or exc}") from None
    return paths
