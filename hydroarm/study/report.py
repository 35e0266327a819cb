"""A study's report: ``report.md`` with figures, from the results table of a study folder.

Sections: runs and success per controller (success = completed and the file's ``[success]``
metric at most its threshold; 95 % Wilson intervals), the same per base scenario, paired win
rates (controller A against B on the same case: the better metric wins, a failed run loses
against a completed one, ties are left out), the distribution of each metric per controller
(completed runs), success against each swept parameter, heat maps over two parameters, and the
worst cases, each with the ``hydroarm run`` command that reruns it.
"""

from __future__ import annotations

import json
import math
import shlex
from collections import defaultdict
from pathlib import Path

import numpy as np

from hydroarm.errors import HydroarmError
from hydroarm.study.table import load_table

__all__ = ["paired_wins", "wilson", "write_report"]

Z95 = 1.959963984540054  # standard normal quantile of 0.975
MAX_CATEGORIES = 8       # a parameter with more distinct values is binned
BINS = 5


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (Wilson 1927); (nan, nan) for n = 0."""
    if n == 0:
        return float("nan"), float("nan")
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def _score(row: dict, metric: str) -> float:
    """Lower is better; a run that did not complete (or has no value) scores +inf."""
    v = row.get(metric)
    if row.get("status") != "completed" or v is None or (isinstance(v, float) and math.isnan(v)):
        return math.inf
    return float(v)


def paired_wins(rows: list[dict], a: str, b: str, metric: str) -> tuple[int, int, int]:
    """(wins of a, wins of b, ties) over the cases both controllers ran."""
    by_case: dict[str, dict[str, dict]] = defaultdict(dict)
    for r in rows:
        by_case[r["case_id"]][r["controller"]] = r
    wa = wb = ties = 0
    for runs in by_case.values():
        if a not in runs or b not in runs:
            continue
        sa, sb = _score(runs[a], metric), _score(runs[b], metric)
        if sa < sb:
            wa += 1
        elif sb < sa:
            wb += 1
        else:
            ties += 1
    return wa, wb, ties


def _succeeded(row: dict, metric: str, threshold: float) -> bool:
    return _score(row, metric) <= threshold


def _pct(x: float) -> str:
    return "—" if x != x else f"{100 * x:.0f} %"


def _ci(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return "—" if n == 0 else f"{100 * k / n:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        if v != v:
            return "nan"
        return f"{v:.4g}"
    return str(v)


def _categories(values: list) -> tuple[list, list[str]]:
    """For each value its category index, and the labels: distinct values, or equal-width bins."""
    present = [v for v in values if v is not None]
    distinct = sorted(set(present), key=lambda x: (isinstance(x, str), x))
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in distinct)
    if len(distinct) <= MAX_CATEGORIES or not numeric:
        index = {v: i for i, v in enumerate(distinct)}
        return [index.get(v) for v in values], [_fmt(v) for v in distinct]
    lo, hi = float(min(distinct)), float(max(distinct))
    edges = np.linspace(lo, hi, BINS + 1)
    idx = [None if v is None else int(min(BINS - 1, np.searchsorted(edges, v, side="right") - 1)) for v in values]
    labels = [f"{edges[i]:.3g}–{edges[i + 1]:.3g}" for i in range(BINS)]
    return idx, labels


def _swept(rows: list[dict], params: list[str]) -> list[str]:
    return [p for p in params if len({r.get(p) for r in rows if r.get(p) is not None}) > 1]


def _numeric_metrics(rows: list[dict], metrics: list[str]) -> list[str]:
    out = []
    names = set(metrics)
    for m in metrics:
        if m in ("samples", "duration_s"):
            continue
        base, sep, rest = m.partition("_rad")
        if sep and (rest == "" or rest.startswith("_")) and f"{base}_deg{rest}" in names:
            continue  # drawn in degrees
        vals = [r.get(m) for r in rows if r.get("status") == "completed"]
        if any(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            out.append(m)
    return out


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _distributions(rows, controllers, metrics, path: Path) -> Path:
    plt = _plt()
    ncol = min(4, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.4 * ncol, 2.6 * nrow), squeeze=False)
    for ax, m in zip(axes.flat, metrics, strict=False):
        data = []
        for c in controllers:
            v = [float(r[m]) for r in rows if r["controller"] == c and r.get("status") == "completed"
                 and r.get(m) is not None and np.isfinite(r[m])]
            data.append(v)
        ax.boxplot([d if d else [np.nan] for d in data], tick_labels=list(controllers), showfliers=True,
                   flierprops=dict(markersize=2))
        flat = [x for d in data for x in d]
        if flat and min(flat) > 0 and max(flat) / min(flat) > 100:
            ax.set_yscale("log")
        ax.set_title(m, fontsize=9)
        ax.tick_params(labelsize=8)
    for ax in list(axes.flat)[len(metrics):]:
        ax.axis("off")
    fig.suptitle("metric distributions per controller (completed runs)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _win_figure(controllers, matrix, path: Path) -> Path:
    plt = _plt()
    n = len(controllers)
    fig, ax = plt.subplots(figsize=(1.2 * n + 2, 1.0 * n + 1.2))
    im = ax.imshow(matrix, vmin=0, vmax=1, cmap="RdYlGn")
    ax.set_xticks(range(n), controllers)
    ax.set_yticks(range(n), controllers)
    ax.set_xlabel("against")
    ax.set_ylabel("controller")
    for i in range(n):
        for j in range(n):
            if i != j and matrix[i, j] == matrix[i, j]:
                ax.text(j, i, f"{100 * matrix[i, j]:.0f} %", ha="center", va="center", fontsize=9)
    fig.colorbar(im, ax=ax, label="paired win rate")
    ax.set_title("row beats column on the same case", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _heatmap(rows, controllers, px, py, metric, threshold, path: Path) -> Path:
    """Success rate over (px, py) cells, one panel per controller, one row of panels per base scenario."""
    plt = _plt()
    xi, xl = _categories([r.get(px) for r in rows])
    yi, yl = _categories([r.get(py) for r in rows])
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    n, m = len(controllers), len(scenarios)
    fig, axes = plt.subplots(m, n, figsize=(0.55 * len(xl) * n + 2.5 * n, (0.4 * len(yl) + 2.0) * m),
                             squeeze=False)
    for row_axes, scen in zip(axes, scenarios, strict=True):
        for ax, c in zip(row_axes, controllers, strict=True):
            ok = np.zeros((len(yl), len(xl)))
            tot = np.zeros_like(ok)
            div = np.zeros_like(ok)
            for r, i, j in zip(rows, yi, xi, strict=True):
                if r["controller"] != c or r["scenario"] != scen or i is None or j is None:
                    continue
                tot[i, j] += 1
                ok[i, j] += _succeeded(r, metric, threshold)
                div[i, j] += r.get("status") != "completed"
            rate = np.where(tot > 0, ok / np.maximum(tot, 1), np.nan)
            im = ax.imshow(rate, vmin=0, vmax=1, cmap="RdYlGn", origin="lower", aspect="auto")
            for i in range(len(yl)):
                for j in range(len(xl)):
                    if tot[i, j] and div[i, j]:
                        ax.text(j, i, f"{int(div[i, j])}/{int(tot[i, j])}", ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(xl)), xl, rotation=60, fontsize=7)
            ax.set_yticks(range(len(yl)), yl, fontsize=7)
            ax.set_title(f"{c}" + (f" — {scen}" if m > 1 else ""), fontsize=8)
        row_axes[0].set_ylabel(py, fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel(px, fontsize=8)
    fig.colorbar(im, ax=list(axes.flat), label="success rate", shrink=0.9)
    fig.suptitle(f"success ({metric} ≤ {threshold:g}); text: runs not completed / runs", fontsize=9, y=1.0)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def rerun_command(row: dict) -> str:
    """The ``hydroarm run`` command line that reruns the row's run."""
    ov = json.loads(row["overrides"]) if row.get("overrides") else {}
    parts = ["hydroarm", "run", shlex.quote(str(row.get("scenario_path") or row["scenario"])),
             "--controller", row["controller"]]
    for k, v in ov.items():
        parts += ["--set", shlex.quote(f"{k}={json.dumps(v)}")]
    return " ".join(parts)


def _read_config(d: Path):
    from hydroarm.schema import build
    from hydroarm.study.spec import StudyFile, _read_toml

    if not (d / "study.toml").is_file():
        raise HydroarmError(f"{str(d)!r} is not a study folder (no study.toml); run `hydroarm study run` first")
    data, _ = _read_toml(d / "study.toml")
    return build(StudyFile, data)


def _integrators(rows) -> str:
    """One line: the plant integrator(s) and tolerances the runs used (the rows' ``integrator``)."""
    used = sorted({r.get("integrator") or "not recorded" for r in rows})
    return "Plant integrator: " + "; ".join(used) + "."


def write_report(directory: str | Path, figures_dir: str | Path | None = None, title: str | None = None) -> Path:
    """Write ``report.md`` (and ``figures/*.png``) in a study folder; returns the report's path.

    ``figures_dir``: where to put the figures instead (the report links them relatively)."""
    d = Path(directory)
    sf = _read_config(d)
    rows = load_table(d)
    if not rows:
        raise HydroarmError(f"{str(d)!r}: the results table has no rows yet")
    kinds = json.loads((d / "columns.json").read_text()) if (d / "columns.json").is_file() else {}
    params = kinds.get("params", [])
    metrics = kinds.get("metrics", [])
    figs = Path(figures_dir) if figures_dir else d / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    rel = Path(_relpath(figs, d))
    metric, thr = sf.success.metric, sf.success.threshold
    if metric not in metrics and metric not in rows[0]:
        raise HydroarmError(f"success.metric: {metric!r} is not a column of the results; metric columns: "
                            f"{', '.join(metrics)}")
    controllers = [c for c in sf.controllers if any(r["controller"] == c for r in rows)]
    cases = {r["case_id"] for r in rows}
    L = [f"# {title or 'Study ' + sf.name}", ""]
    if sf.description:
        L += [sf.description, ""]
    L += [f"{len(rows)} runs: {len(cases)} cases × {len(controllers)} controllers ({', '.join(controllers)}) "
          f"on {', '.join(sf.scenarios)}. Success: the run completed and `{metric}` ≤ {thr:g}. "
          f"Intervals are 95 % Wilson score intervals.", ""]
    L += [_integrators(rows), ""]
    swept = _swept(rows, params)
    if swept:
        L += ["Parameters varied: " + ", ".join(f"`{p}` ({_range(rows, p)})" for p in swept) + ".", ""]

    # -- success per controller
    L += ["## Success per controller", "",
          f"| controller | runs | completed | diverged | error | success [95 % CI] | median {metric} "
          f"| 90th pct | median wall [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for c in controllers:
        rc = [r for r in rows if r["controller"] == c]
        comp = [r for r in rc if r["status"] == "completed"]
        vals = [float(r[metric]) for r in comp if r.get(metric) is not None]
        k = sum(_succeeded(r, metric, thr) for r in rc)
        L.append(f"| {c} | {len(rc)} | {len(comp)} | {sum(r['status'] == 'diverged' for r in rc)} "
                 f"| {sum(r['status'] == 'error' for r in rc)} | {_ci(k, len(rc))} "
                 f"| {_fmt(float(np.median(vals))) if vals else '—'} "
                 f"| {_fmt(float(np.percentile(vals, 90))) if vals else '—'} "
                 f"| {_fmt(float(np.median([r['wall_s'] for r in rc if r.get('wall_s') is not None] or [np.nan])))} |")
    L.append("")
    scen = sorted({r["scenario"] for r in rows})
    if len(scen) > 1:
        L += ["Success per base scenario:", "", "| controller | " + " | ".join(scen) + " |",
              "|---|" + "---|" * len(scen)]
        for c in controllers:
            cells = []
            for s in scen:
                rs = [r for r in rows if r["controller"] == c and r["scenario"] == s]
                cells.append(_ci(sum(_succeeded(r, metric, thr) for r in rs), len(rs)))
            L.append(f"| {c} | " + " | ".join(cells) + " |")
        L.append("")

    # -- paired win rates
    if len(controllers) > 1:
        n = len(controllers)
        mat = np.full((n, n), np.nan)
        L += ["## Paired win rates", "",
              f"Controller A against B on the same case: the lower `{metric}` wins; a run that did not "
              "complete loses against one that did; cases where both failed (or tie) are left out.", "",
              "| A | B | A wins | B wins | ties | A's win rate [95 % CI] |", "|---|---|---|---|---|---|"]
        for i, a in enumerate(controllers):
            for j, b in enumerate(controllers):
                if j <= i:
                    continue
                wa, wb, t = paired_wins(rows, a, b, metric)
                if wa + wb:
                    mat[i, j], mat[j, i] = wa / (wa + wb), wb / (wa + wb)
                L.append(f"| {a} | {b} | {wa} | {wb} | {t} | {_ci(wa, wa + wb)} |")
        L += ["", f"![paired win rates]({rel / 'win_rates.png'})", ""]
        _win_figure(controllers, mat, figs / "win_rates.png")

    # -- distributions
    shown = list(sf.report.metrics) or _numeric_metrics(rows, metrics)
    if metric in shown:  # the success metric first
        shown = [metric] + [m for m in shown if m != metric]
    if shown:
        _distributions(rows, controllers, shown, figs / "distributions.png")
        L += ["## Metric distributions", "", "Completed runs only (a diverged run's metrics cover the time "
              "before it stopped).", "", f"![distributions]({rel / 'distributions.png'})", ""]

    # -- success against each swept parameter
    if swept:
        designs = list(dict.fromkeys(r["design"] for r in rows))
        L += ["## Success against each parameter", "",
              "Success rate over the runs at that value (other parameters varying), design by design; in "
              "brackets the share that did not complete.", ""]
        for dname in designs:
            drows = [r for r in rows if r["design"] == dname]
            for p in [q for q in _swept(drows, params) if q != "seed"]:  # a seed is a replicate, not a parameter
                idx, labels = _categories([r.get(p) for r in drows])
                head = f"`{p}`" + (f" (design `{dname}`)" if len(designs) > 1 else "")
                L += [f"{head}:", "", "| controller | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
                for c in controllers:
                    cells = []
                    for k in range(len(labels)):
                        rs = [r for r, i in zip(drows, idx, strict=True) if i == k and r["controller"] == c]
                        if not rs:
                            cells.append("—")
                            continue
                        s = sum(_succeeded(r, metric, thr) for r in rs) / len(rs)
                        f = sum(r["status"] != "completed" for r in rs) / len(rs)
                        cells.append(f"{_pct(s)} ({_pct(f)})" if f else _pct(s))
                    L.append(f"| {c} | " + " | ".join(cells) + " |")
                L.append("")

    # -- heat maps
    pairs = [tuple(p) for p in sf.report.heatmaps] or ([tuple(swept[:2])] if len(swept) >= 2 else [])
    if pairs:
        L += ["## Heat maps", ""]
    for k, pair in enumerate(pairs):
        px, py = pair[0], pair[1]
        hrows = [r for r in rows if len(pair) < 3 or r["design"] == pair[2]]
        if not hrows or px not in rows[0] or py not in rows[0]:
            raise HydroarmError(f"report.heatmaps: {list(pair)!r}: not two parameter columns (and a design); "
                                f"parameter columns: {', '.join(params)}")
        name = f"heatmap_{k + 1}.png"
        _heatmap(hrows, controllers, px, py, metric, thr, figs / name)
        where = f" (design `{pair[2]}`)" if len(pair) > 2 else ""
        L += [f"`{py}` against `{px}`{where}:", "", f"![heat map {px} × {py}]({rel / name})", ""]

    # -- worst cases
    if sf.report.worst:
        L += ["## Worst cases", "", f"Per controller, the runs that failed first, then the highest `{metric}`; "
              "each command reruns it exactly.", ""]
        for c in controllers:
            rc = sorted((r for r in rows if r["controller"] == c),
                        key=lambda r: (r["status"] == "completed", -_score(r, metric)
                                       if _score(r, metric) < math.inf else 0.0))
            L += [f"### {c}", ""]
            for r in rc[:sf.report.worst]:
                what = r["status"] if r["status"] != "completed" else f"{metric} = {_fmt(r.get(metric))}"
                ps = ", ".join(f"{p} = {_fmt(r.get(p))}" for p in swept if r.get(p) is not None)
                msg = f": {r['message']}" if r.get("message") else ""
                L += [f"- case `{r['case_id']}` ({r['scenario']}{', ' + ps if ps else ''}): {what}{msg}", "",
                      "  ```sh", f"  {rerun_command(r)}", "  ```", ""]
    path = d / "report.md"
    path.write_text("\n".join(L).rstrip() + "\n")
    return path


def _range(rows, p) -> str:
    vals = [r.get(p) for r in rows if r.get(p) is not None]
    distinct = sorted(set(vals), key=lambda x: (isinstance(x, str), x))
    if len(distinct) <= 6:
        return ", ".join(_fmt(v) for v in distinct)
    return f"{_fmt(min(distinct))} … {_fmt(max(distinct))}, {len(distinct)} values"


def _relpath(target: Path, start: Path) -> str:
    import os

    return os.path.relpath(target.resolve(), start.resolve())
