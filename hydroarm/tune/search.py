"""The search: Optuna's TPE over the tuned gains, each trial scored over the study's cases.

Each trial runs the study's cases with the trial's gains through the study engine's worker
(:func:`hydroarm.study.engine.run_one`, after :func:`~hydroarm.study.engine.init_worker`) on a pool
that lives for the whole search: in this process (``jobs = 1``), a local process pool, or Ray tasks
on a cluster (:func:`hydroarm.study.engine.ray_rows`). Cases run hardest first (by past trials:
divergences, then the metric relative to each trial's worst), ``jobs`` at a time; the results are
read in that order and the trial stops at the first diverged case (``objective.prune``) or, for the
worst-case statistic, as soon as its worst case so far is above the best objective found
(``objective.bound_prune``: it cannot win). Runs past the stopping point in the same batch are
discarded, so the trial's outcome — and the search — is the same for any number of workers.

The study lives in Optuna's storage on disk (``optuna.db``, SQLite): a rerun continues to the
file's ``trials``; a trial left running by a crash is marked failed and not counted. The sampler
is seeded per trial from ``seed`` and the trial number, so a resumed search draws what an
uninterrupted one would have.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

from hydroarm.errors import HydroarmError
from hydroarm.study.engine import connect_ray, init_worker, local_pool, ray_rows, run_one
from hydroarm.study.spec import run_id
from hydroarm.tune.spec import ENGINES, Objective, Tune

__all__ = ["TuneOutcome", "case_score", "objective_value", "run_tune"]

DB = "optuna.db"


def _optuna():
    try:
        import optuna
    except ImportError:
        raise HydroarmError("hydroarm tune needs Optuna: pip install 'hydroarm[tune]'") from None
    import warnings

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    # multivariate TPE and PED-ANOVA are marked experimental; they are used on purpose
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


# ---------------------------------------------------------------- the objective

def case_score(row: dict, obj: Objective) -> dict:
    """One run's part of the objective: its metric (``diverged_value`` if it did not complete),
    saturated fraction of the worst joint and mean chattering [V/s]."""
    ok = row.get("status") == "completed"
    v = row.get(obj.metric)
    if ok and (v is None or not math.isfinite(float(v))):
        raise HydroarmError(f"objective.metric: run {row.get('run_id')} has no {obj.metric!r} (is the "
                            "scenario's metrics.window set?)")
    sat = [row.get(f"saturation_fraction_{j}") for j in (1, 2, 3)]
    chat = [row.get(f"chattering_V_per_s_{j}") for j in (1, 2, 3)]
    return {"metric": float(v) if ok else obj.diverged_value, "diverged": not ok,
            "saturation": max((float(x) for x in sat if x is not None), default=0.0),
            "chattering": float(np.mean([float(x) for x in chat if x is not None])) if any(
                x is not None for x in chat) else 0.0}


def statistic(values, obj: Objective) -> float:
    v = np.asarray(values, dtype=float)
    if obj.statistic == "max":
        return float(v.max())
    if obj.statistic == "mean":
        return float(v.mean())
    return float(np.quantile(v, obj.quantile))


def objective_value(scores: list[dict], obj: Objective) -> dict:
    """The objective of a trial's case scores, and its parts:
    J = statistic(metric) + divergence · (diverged cases / cases) + saturation · mean(saturated
    fraction of the worst joint) + chattering · mean(chattering V/s)."""
    n = len(scores)
    parts = {"stat": statistic([s["metric"] for s in scores], obj),
             "diverged_pen": obj.divergence * sum(s["diverged"] for s in scores) / n,
             "saturation_pen": obj.saturation * float(np.mean([s["saturation"] for s in scores])),
             "chattering_pen": obj.chattering * float(np.mean([s["chattering"] for s in scores]))}
    parts["value"] = sum(parts.values())
    return parts


# ---------------------------------------------------------------- the pool around the study engine's worker

class Evaluator:
    """Runs study tasks (dicts for :func:`run_one`) on a pool (or a Ray connection) that lives as
    long as this object."""

    def __init__(self, warm: list[tuple[str, dict]], jobs: int, engine: str = "local", address: str | None = None):
        if engine not in ENGINES:
            raise HydroarmError(f"--engine: {engine!r} is not one of {', '.join(ENGINES)}")
        if jobs < 1:
            raise HydroarmError(f"--jobs: must be >= 1, got {jobs}")
        self.jobs, self.engine, self._pool, self._ray_started = jobs, engine, None, False
        self._warm = warm
        if engine == "ray":
            self._ray_started = connect_ray(address)
        elif jobs == 1:
            init_worker(warm, ignore_sigint=False)
        else:  # forked from this process once it loaded the kernels, where that is safe
            self._pool = local_pool(jobs, warm)

    def map(self, tasks: list[dict]) -> list[dict]:
        if self.engine == "ray":
            import contextlib

            rows: list = [None] * len(tasks)
            with contextlib.closing(ray_rows(tasks, self.jobs, self._warm)) as done:
                for i, row in done:
                    rows[i] = row
            return rows
        if self._pool is None:
            return [run_one(t) for t in tasks]
        from concurrent.futures.process import BrokenProcessPool

        try:
            return list(self._pool.map(run_one, tasks))
        except BrokenProcessPool as exc:
            raise HydroarmError(f"a worker process died ({exc}); finished trials are kept in the storage, "
                                "run the tune again to resume") from None

    def close(self, now: bool = False) -> None:
        if self.engine == "ray":
            if self._ray_started:
                import ray

                ray.shutdown()
                self._ray_started = False
            return
        if self._pool is None:
            return
        procs = list(getattr(self._pool, "_processes", {}).values())
        self._pool.shutdown(wait=not now, cancel_futures=True)
        if now:
            for p in procs:
                p.terminate()
            for p in procs:
                p.join(5)
        self._pool = None


# ---------------------------------------------------------------- the search

class TuneOutcome:
    def __init__(self, directory: Path, ran: int, before: int, interrupted: bool, best: dict | None):
        self.directory, self.ran, self.before, self.interrupted, self.best = directory, ran, before, interrupted, best


def storage_url(out: Path) -> str:
    return f"sqlite:///{(Path(out) / DB).resolve()}"


def open_study(tune: Tune, out: Path, create: bool = True):
    optuna = _optuna()
    kwargs = dict(study_name=tune.name, storage=storage_url(out))
    if not create:
        return optuna.load_study(**kwargs)
    return optuna.create_study(direction="minimize", load_if_exists=True, sampler=_sampler(tune, 0), **kwargs)


def _sampler(tune: Tune, number: int):
    optuna = _optuna()
    # seeded per trial: the draw of trial n depends on (seed, n) and the history, not on restarts
    return optuna.samplers.TPESampler(seed=(tune.file.seed * 1_000_003 + number) % (2 ** 32),
                                      n_startup_trials=tune.file.startup_trials, multivariate=True)


def case_order(tune: Tune, trials) -> list:
    """The cases hardest first by past trials: more divergences first, then the larger mean of the
    metric relative to the trial's worst; ties keep the study's order."""
    cases = list(tune.study.cases)
    div = {c.case_id: 0 for c in cases}
    rel = {c.case_id: [] for c in cases}
    for t in trials:
        per = t.user_attrs.get("cases") or {}
        vals = [v["metric"] for v in per.values()]
        top = max(vals, default=0.0) or 1.0
        for cid, v in per.items():
            if cid in div:
                div[cid] += bool(v["diverged"])
                rel[cid].append(v["metric"] / top)
    key = {c.case_id: (-div[c.case_id], -(float(np.mean(rel[c.case_id])) if rel[c.case_id] else 0.0), c.index)
           for c in cases}
    return sorted(cases, key=lambda c: key[c.case_id])


def trial_tasks(tune: Tune, cases, gains: dict, number: int) -> list[dict]:
    ctrl = tune.file.controller
    sets = {f"controller.gains.{k}": v for k, v in gains.items()}
    return [{"run_id": f"t{number}-{run_id(c, ctrl)}", "scenario": c.scenario_path, "keep": "none",
             "overrides": {**c.overrides, "controller.name": ctrl, **sets}, "keep_dir": None} for c in cases]


def _finished(trials):
    from optuna.trial import TrialState

    return [t for t in trials if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]


def inner_loop_radius(tune: Tune, gains: dict) -> float | None:
    """The largest spectral radius of the three joints' sampled inner loops (nominal model; None for PID)."""
    from hydroarm.control import Gains, inner_loop_spectral_radius

    if tune.file.controller == "pid":
        return None
    g = Gains.preset(tune.file.base, gains)
    dt = tune.dt_control
    return max(inner_loop_spectral_radius(g.K2[j], g.Gamma[j], dt, g.eta2[j], g.phi2[j]) for j in range(3))


def evaluate_trial(tune: Tune, evaluator: Evaluator, trial, past, best: float | None) -> tuple[str, dict]:
    """Run ``trial``'s cases; returns ("complete" | "pruned", user attrs) and reports each case's
    partial objective to the trial."""
    obj = tune.file.objective
    gains = tune.gains_of(trial.params)
    order = case_order(tune, past)
    scores: dict[str, dict] = {}
    state, reason = "complete", ""
    t0 = time.perf_counter()
    rho = inner_loop_radius(tune, gains)
    if obj.stable_inner_loop and rho is not None and rho >= 1.0:
        order, state = [], "pruned"
        reason = f"inner loop unstable sampled: spectral radius {rho:.3f} >= 1 (no run)"
    for i in range(0, len(order), evaluator.jobs):
        batch = order[i:i + evaluator.jobs]
        rows = evaluator.map(trial_tasks(tune, batch, gains, trial.number))
        for case, row in zip(batch, rows, strict=True):
            if row["status"] == "error":
                raise HydroarmError(f"trial {trial.number}, case {case.case_id}: {row['message']}")
            s = case_score(row, obj)
            scores[case.case_id] = s
            part = objective_value(list(scores.values()), obj)
            trial.report(part["value"], step=len(scores) - 1)
            if s["diverged"] and obj.prune:
                state, reason = "pruned", f"diverged: case {case.case_id} ({row['message'][:200]})"
            elif (obj.bound_prune and obj.statistic == "max" and best is not None and len(scores) < len(order)
                  and part["stat"] > best):
                state, reason = "pruned", f"bound: worst case so far {part['stat']:.4g} > best {best:.4g}"
            if state == "pruned":
                break
        if state == "pruned":
            break
    parts = objective_value(list(scores.values()), obj) if scores else {}
    attrs = {"cases": scores, "gains": gains, "parts": parts, "cases_run": len(scores), "reason": reason,
             "diverged": sum(s["diverged"] for s in scores.values()), "wall_s": time.perf_counter() - t0}
    return state, attrs


def run_tune(tune: Tune, out: str | Path, jobs: int | None = None, engine: str = "local",
             address: str | None = None, log=print) -> TuneOutcome:
    """Run the trials the storage in ``out`` does not hold yet (up to ``tune.file.trials``).

    ``KeyboardInterrupt`` is caught: finished trials stay in the storage; the running one is
    marked failed (a rerun draws it again)."""
    _optuna()
    from optuna.trial import TrialState

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "tune.toml").write_text(tune.text)
    (out / "study.toml").write_text(tune.study.text)
    study = open_study(tune, out)
    _check_same_search(tune, study)
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING, TrialState.WAITING)):
        if t.state == TrialState.RUNNING:
            study.tell(t.number, state=TrialState.FAIL)  # left running by a crash or Ctrl-C
    past = _finished(study.get_trials(deepcopy=False))
    before = len(past)
    todo = tune.file.trials - before
    if not study.trials and tune.file.enqueue_base:
        study.enqueue_trial(tune.base_values(), user_attrs={"base": tune.file.base})
    if jobs is None:
        jobs = os.cpu_count() or 1
    ran, interrupted = 0, False
    if todo > 0:
        space = tune.search_space()
        first = tune.study.cases[0]
        warm = [(first.scenario_path, {**first.overrides, "controller.name": tune.file.controller})]
        evaluator = Evaluator(warm, jobs=min(jobs, len(tune.study.cases)), engine=engine, address=address)
        trial = None
        try:
            while ran < todo:
                study.sampler = _sampler(tune, len(study.trials))
                trial = study.ask(space)
                best = _best_value(study)
                state, attrs = evaluate_trial(tune, evaluator, trial, past, best)
                for k, v in attrs.items():
                    trial.set_user_attr(k, v)
                if state == "pruned":
                    study.tell(trial, state=TrialState.PRUNED)
                else:
                    study.tell(trial, attrs["parts"]["value"])
                trial = None
                ran += 1
                past = _finished(study.get_trials(deepcopy=False))
                log(_trial_line(past[-1], before + ran, tune.file.trials, _best_value(study)))
        except KeyboardInterrupt:
            interrupted = True
            if trial is not None:
                study.tell(trial, state=TrialState.FAIL)
        finally:
            evaluator.close(now=interrupted)
    best = best_trial(study)
    from hydroarm.tune.output import write_history, write_preset

    write_history(tune, study, out)
    if best is not None:
        write_preset(tune, best, out / "best.toml")
    return TuneOutcome(out, ran, before, interrupted, _trial_summary(best) if best else None)


def _check_same_search(tune: Tune, study) -> None:
    """A storage holds one search: the same gains and bounds (a changed range starts a new folder)."""
    key = json.dumps({k: str(d) for k, d in tune.search_space().items()}, sort_keys=True)
    old = study.user_attrs.get("search_space")
    if old is None:
        study.set_user_attr("search_space", key)
        study.set_user_attr("cases", [c.case_id for c in tune.study.cases])
    elif old != key or study.user_attrs.get("cases") != [c.case_id for c in tune.study.cases]:
        raise HydroarmError(f"{tune.name}: the storage in this folder holds a search over other gains, bounds or "
                            "cases; use another --out (or delete its optuna.db) to start anew")


def _best_value(study) -> float | None:
    t = best_trial(study)
    return None if t is None else float(t.value)


def best_trial(study):
    from optuna.trial import TrialState

    done = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))]
    return min(done, key=lambda t: (t.value, t.number)) if done else None


def _trial_summary(t) -> dict:
    return {"number": t.number, "value": t.value, "params": dict(t.params), "gains": t.user_attrs.get("gains")}


def _trial_line(t, k: int, n: int, best: float | None) -> str:
    value = t.value if t.value is not None else (t.user_attrs.get("parts") or {}).get("value", float("nan"))
    state = t.state.name.lower()
    extra = f" ({t.user_attrs.get('reason')})" if t.user_attrs.get("reason") else ""
    best_s = f"{best:.4g}" if best is not None else "-"
    done = t.user_attrs.get("cases_run")
    head = f"objective {value:.4g} after {done} cases" if done else "no case run"
    return f"trial {t.number} [{k}/{n}] {state}: {head}{extra}; best {best_s}"
