"""After a search: the tuned preset against the base one, and ``report.md`` with figures.

``verify`` runs the verification study (the tune file's ``[verify] study``, only the tuned
controller) once with each preset through :func:`hydroarm.study.run_study` into
``verify-base/`` and ``verify-tuned/`` (resumable like any study), and the nominal case with
each preset through the study engine's worker. ``write_report`` draws the objective against the
trials, Optuna's parameter importances and the two presets' heat maps of the window RMSE, and
writes ``report.md``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hydroarm.tune.spec import Tune, verify_source

__all__ = ["verify", "write_report"]

VERIFY = "verify.json"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _metric(row: dict, metric: str) -> float:
    v = row.get(metric)
    return float(v) if row.get("status") == "completed" and v is not None else math.nan


def _summary(rows: list[dict], metric: str) -> dict:
    vals = np.array([_metric(r, metric) for r in rows])
    ok = np.isfinite(vals)
    return {"runs": len(rows), "completed": int(ok.sum()),
            "worst": float(np.nanmax(vals)) if ok.any() else math.nan,
            "median": float(np.nanmedian(vals)) if ok.any() else math.nan,
            "mean": float(np.nanmean(vals)) if ok.any() else math.nan,
            "not_completed": [r["case_id"] for r, good in zip(rows, ok, strict=True) if not good]}


def verify(tune: Tune, out: Path, preset: Path, jobs: int | None = None, engine: str = "local",
           address: str | None = None, progress: bool = False) -> dict:
    """Base and tuned preset on the verification study and the nominal case; writes verify.json."""
    import hashlib

    from hydroarm.sim import load_scenario
    from hydroarm.study import load_study, run_study
    from hydroarm.study.engine import init_worker, run_one
    from hydroarm.study.spec import flatten_keys, replace_file

    v = tune.file.verify
    metric = tune.file.objective.metric
    source = verify_source(tune)
    # verify a copy named by its content: a study case's id holds the preset's path, so a better
    # preset found by a resumed search gets new runs instead of the old preset's rows
    text = Path(preset).read_text()
    preset = out / "verify-presets" / f"{hashlib.sha256(text.encode()).hexdigest()[:12]}.toml"
    preset.parent.mkdir(exist_ok=True)
    preset.write_text(text)
    result = {"study": source, "metric": metric, "presets": {}, "nominal": {}}
    sets = flatten_keys(v.set) if v else {}
    ctrl = tune.file.controller
    for label, preset_name in (("base", tune.file.base), ("tuned", str(Path(preset).resolve()))):
        st = load_study(source, extra_set={**sets, "controller.preset": preset_name})
        st = replace_file(st, controllers=(ctrl,))
        outcome = run_study(st, out / f"verify-{label}", jobs=jobs, engine=engine, address=address,
                            progress=progress)
        succ = st.file.success
        ok = sum(r.get("status") == "completed" and (r.get(succ.metric) is not None)
                 and r[succ.metric] <= succ.threshold for r in outcome.rows)
        result["presets"][label] = {"preset": preset_name, **_summary(outcome.rows, metric),
                                    "success": ok, "success_rule": f"{succ.metric} <= {succ.threshold:g}"}
    nominal = v.nominal if v else "paper-sim-sine"
    nset = flatten_keys(v.nominal_set) if v else {}
    init_worker([(nominal, {**nset, "controller.name": ctrl})], ignore_sigint=False)
    for label, preset_name in (("base", tune.file.base), ("tuned", str(Path(preset).resolve()))):
        ov = {**nset, "controller.name": ctrl, "controller.preset": preset_name}
        load_scenario(nominal, overrides=ov)  # a bad nominal scenario is an error here, not a row
        row = run_one({"run_id": f"nominal-{label}", "scenario": nominal, "overrides": ov, "keep": "none"})
        result["nominal"][label] = {"status": row["status"], metric: row.get(metric),
                                    "rmse_overall_deg": row.get("rmse_overall_deg"),
                                    "chattering_V_per_s": [row.get(f"chattering_V_per_s_{j}") for j in (1, 2, 3)]}
    b, t = (result["nominal"][k].get(metric) for k in ("base", "tuned"))
    tol = v.tolerance if v else 0.10
    ratio = (t / b) if (b and t is not None) else math.nan
    result["nominal"]["ratio"] = ratio
    result["nominal"]["tolerance"] = tol
    tuned = result["presets"]["tuned"]
    result["all_completed"] = tuned["completed"] == tuned["runs"]
    result["nominal_ok"] = bool(math.isfinite(ratio) and ratio <= 1.0 + tol)
    (out / VERIFY).write_text(json.dumps(result, indent=1, default=float))
    return result


# ---------------------------------------------------------------- figures

def _history_figure(rows: list[dict], path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for state, style in (("complete", dict(marker="o", color="C0")), ("pruned", dict(marker="x", color="C3"))):
        pts = [(r["trial"], r["value"]) for r in rows if r["state"] == state and r["value"] is not None]
        if pts:
            x, y = zip(*pts, strict=True)
            label = "complete" if state == "complete" else "pruned (objective of the cases run)"
            ax.scatter(x, y, s=18, label=label, linestyle="none", **style)
    best, xs, ys = math.inf, [], []
    for r in rows:
        if r["state"] == "complete" and r["value"] is not None:
            best = min(best, r["value"])
        if math.isfinite(best):
            xs.append(r["trial"])
            ys.append(best)
    if xs:
        ax.step(xs, ys, where="post", color="k", lw=1.2, label="best so far")
    norun = sum(r["state"] == "pruned" and r["value"] is None for r in rows)
    if norun:
        ax.plot([], [], " ", label=f"{norun} pruned before any run (not drawn)")
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def importances(study) -> tuple[dict, str]:
    """Optuna's parameter importances (fANOVA; PED-ANOVA when fANOVA cannot run) and which."""
    import optuna

    try:
        return dict(optuna.importance.get_param_importances(study)), "fANOVA"
    except (ImportError, RuntimeError, ValueError):
        pass
    try:
        ev = optuna.importance.PedAnovaImportanceEvaluator()
        return dict(optuna.importance.get_param_importances(study, evaluator=ev)), "PED-ANOVA"
    except (ImportError, RuntimeError, ValueError, AttributeError):
        return {}, "none (too few complete trials)"


def _importance_figure(imp: dict, how: str, path: Path) -> Path:
    plt = _plt()
    names = list(imp)[::-1]
    fig, ax = plt.subplots(figsize=(5.5, 0.3 * len(names) + 1.2))
    ax.barh(names, [imp[n] for n in names], color="C2")
    ax.set_xlabel(f"importance ({how})")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _heatmaps(out: Path, metric: str, px: str, py: str, path: Path) -> Path | None:
    from hydroarm.study import load_table

    tables = {}
    for label in ("base", "tuned"):
        d = out / f"verify-{label}"
        if (d / "results.csv").is_file() or (d / "results.parquet").is_file():
            tables[label] = load_table(d)
    if len(tables) < 2:
        return None
    rows_all = [r for rows in tables.values() for r in rows]
    if not all(px in r and py in r for r in rows_all if r.get("design") == rows_all[0].get("design")):
        return None
    design = rows_all[0].get("design")
    xs = sorted({r[px] for r in rows_all if r.get("design") == design and r.get(px) is not None})
    ys = sorted({r[py] for r in rows_all if r.get("design") == design and r.get(py) is not None})
    if not xs or not ys:  # the study's first design does not vary both
        return None
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows_all))
    finite = [_metric(r, metric) for r in rows_all if r.get("design") == design]
    finite = [v for v in finite if math.isfinite(v)]
    vmax = max(finite) if finite and max(finite) > 0 else 1.0
    plt = _plt()
    fig, axes = plt.subplots(len(scenarios), 2, figsize=(9, 3.0 * len(scenarios) + 0.6), squeeze=False,
                             layout="constrained")
    im = None
    for axrow, scen in zip(axes, scenarios, strict=True):
        for ax, (label, rows) in zip(axrow, tables.items(), strict=True):
            grid = np.full((len(ys), len(xs)), np.nan)
            div = np.zeros_like(grid, dtype=bool)
            for r in rows:
                if r.get("design") != design or r["scenario"] != scen or r.get(px) not in xs or r.get(py) not in ys:
                    continue
                i, j = ys.index(r[py]), xs.index(r[px])
                v = _metric(r, metric)
                if math.isfinite(v):
                    grid[i, j] = v if math.isnan(grid[i, j]) else max(grid[i, j], v)
                else:
                    div[i, j] = True
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis_r", vmin=0.0, vmax=vmax)
            for i in range(len(ys)):
                for j in range(len(xs)):
                    txt = "div" if div[i, j] else (f"{grid[i, j]:.2f}" if math.isfinite(grid[i, j]) else "")
                    dark = math.isfinite(grid[i, j]) and grid[i, j] > 0.5 * vmax
                    ax.text(j, i, txt, ha="center", va="center", fontsize=7,
                            color="red" if div[i, j] else ("w" if dark else "k"))
            ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs], fontsize=7)
            ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys], fontsize=7)
            ax.set_title(f"{label} preset — {scen}", fontsize=8)
            ax.set_xlabel(px, fontsize=8)
            ax.set_ylabel(py, fontsize=8)
    if im is not None:
        fig.colorbar(im, ax=list(axes.flat), label=metric, shrink=0.9)
    fig.suptitle(f"{metric} (worst over the cell's runs; div: not completed), design {design}", fontsize=9)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _f(v, spec=".3f") -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def write_report(tune: Tune, out: Path) -> Path:
    """``report.md`` and ``figures/`` in the tune's folder (from the storage and verify.json)."""
    from hydroarm.tune.output import history_rows
    from hydroarm.tune.search import best_trial, open_study

    out = Path(out)
    figs = out / "figures"
    figs.mkdir(exist_ok=True)
    study = open_study(tune, out, create=False)
    rows = history_rows(tune, study)
    best = best_trial(study)
    states = {s: sum(r["state"] == s for r in rows) for s in ("complete", "pruned", "fail")}
    obj = tune.file.objective
    lines = [f"# Tune {tune.name}: {tune.file.controller} from preset {tune.file.base!r}", ""]
    if tune.file.description:
        lines += [tune.file.description.strip(), ""]
    lines += [f"- study: `{tune.study.path.name}`, {len(tune.study.cases)} cases; objective: {obj.statistic}"
              f"{f' ({obj.quantile:g})' if obj.statistic == 'quantile' else ''} of `{obj.metric}` + "
              f"{obj.divergence:g}·diverged fraction + {obj.saturation:g}·saturated fraction + "
              f"{obj.chattering:g}·chattering [V/s]",
              f"- trials: {len(rows)} ({states['complete']} complete, {states['pruned']} pruned, "
              f"{states['fail']} failed), TPE seed {tune.file.seed}, {tune.file.startup_trials} random start trials",
              ""]
    if best is not None:
        base_row = next((r for r in rows if r["base"]), None)
        lines += [f"Best: trial {best.number}, objective {best.value:.4g}"
                  + (f" (base preset, trial {base_row['trial']}: {base_row['state']}, objective "
                     f"{_f(base_row['value'], '.4g')})" if base_row else "") + ".", "",
                  "| gain | base | tuned |", "|---|---|---|"]
        from hydroarm.control import Gains

        bd = Gains.preset(tune.file.base).to_dict()
        for k, v in (best.user_attrs.get("gains") or {}).items():
            lines.append(f"| {k} | {_fmtv(bd[k])} | {_fmtv(v)} |")
        lines.append("")
    lines += [f"![objective against trials](figures/{_history_figure(rows, figs / 'history.png').name})", ""]
    imp, how = importances(study) if states["complete"] >= 2 else ({}, "none (fewer than 2 complete trials)")
    if imp:
        _importance_figure(imp, how, figs / "importances.png")
        lines += [f"Parameter importances ({how}, Optuna):", "", "| parameter | importance |", "|---|---|"]
        lines += [f"| {k} | {v:.3f} |" for k, v in imp.items()]
        lines += ["", "![parameter importances](figures/importances.png)", ""]
    else:
        lines += [f"Parameter importances: {how}.", ""]
    vf = out / VERIFY
    if vf.is_file():
        res = json.loads(vf.read_text())
        m = res["metric"]
        lines += [f"## Base against tuned on `{Path(res['study']).name}`", "",
                  f"| preset | runs | completed | success ({next(iter(res['presets'].values())).get('success_rule')})"
                  f" | worst {m} | median | mean |", "|---|---|---|---|---|---|---|"]
        for label, s in res["presets"].items():
            name = tune.file.base if label == "base" else "best.toml"
            lines.append(f"| {label} (`{name}`) | {s['runs']} | {s['completed']} | {s.get('success', '—')} | "
                         f"{_f(s['worst'])} | {_f(s['median'])} | {_f(s['mean'])} |")
        n = res["nominal"]
        lines += ["", f"Nominal case: base {_f(n['base'].get(m))} ({n['base']['status']}), tuned "
                      f"{_f(n['tuned'].get(m))} ({n['tuned']['status']}), ratio {_f(n['ratio'])} "
                      f"(allowed ≤ {1 + n['tolerance']:.2f}).",
                  f"Tuned preset completes every verification run: {'yes' if res['all_completed'] else 'no'}; "
                  f"nominal within tolerance: {'yes' if res['nominal_ok'] else 'no'}.", ""]
        v = tune.file.verify
        px, py = (v.heatmap if v else ("plant.flow_gain_scale", "payload.masses_2"))
        hm = _heatmaps(out, m, px, py, figs / "heatmap.png")
        if hm is not None:
            lines += [f"![base against tuned]({'figures/' + hm.name})", ""]
    lines += ["Files: `optuna.db` (Optuna storage; rerun to continue), `history.csv`, `best.toml` (the preset).", ""]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


def _fmtv(v) -> str:
    if isinstance(v, list):
        return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"
    return f"{v:.4g}" if isinstance(v, float) else str(v)
