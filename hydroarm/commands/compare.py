"""``hydroarm compare NAME_OR_PATH``: run several controllers on the same scenario (same noise
seed), write each result, the paper's figures and the metrics table."""

from __future__ import annotations

import json
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hydroarm.commands._common import add_scenario_options, folder_name, overrides_from, writable_dir

DEFAULT_CONTROLLERS = "pid,bsmc,fbsmc,afbsmc"
STOP_GRACE = 10.0  # [s] for interrupted workers to save their partial results before they are killed


def add_parser(sub) -> None:
    p = sub.add_parser("compare", help="compare controllers on one scenario", description=__doc__)
    add_scenario_options(p)
    p.add_argument("--controllers", default=DEFAULT_CONTROLLERS, metavar="A,B,C",
                   help=f"comma-separated controller names, built-in, registered or module:Class "
                        f"(default: {DEFAULT_CONTROLLERS})")
    p.add_argument("--jobs", type=int, default=2, help="parallel runs (default 2)")
    p.set_defaults(func=run)


def _worker_init() -> None:
    """A pool worker ignores SIGINT while idle (Ctrl-C reaches the whole process group; the
    parent stops the pool) and dies silently on SIGTERM; :func:`_one` handles both during a run."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _one(scenario: str, overrides: dict, out: str, progress: bool, in_pool: bool = False) -> tuple[str, str, str]:
    from hydroarm.errors import Interrupted, SimulationDiverged, install_stop_handlers
    from hydroarm.sim import load_scenario, simulate

    if in_pool:
        install_stop_handlers()
    try:
        sc = load_scenario(scenario, overrides=overrides)
        try:
            res = simulate(sc, progress=progress)
            msg = ""
        except SimulationDiverged as exc:
            res, msg = exc.result, str(exc)
        except Interrupted as exc:  # keep the samples so far (status "interrupted"), then stop
            if exc.result is not None:
                _ignore_signals()
                exc.result.save(out)
            raise
        res.save(out)
    finally:
        if in_pool:
            _worker_init()
    return sc.controller.name, out, msg


def _ignore_signals() -> None:
    """No second signal breaks off the save of a partial result (the parent kills if need be)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def _run_pool(jobs: list, workers: int) -> list:
    """The jobs on a process pool. On Ctrl-C or SIGTERM: pending jobs are cancelled, running
    workers get SIGTERM (a run saves its partial result and stops), and whatever is left after
    :data:`STOP_GRACE` seconds is killed; then the interrupt propagates."""
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init)
    futures = [pool.submit(_one, *j, True) for j in jobs]
    try:
        done = [f.result() for f in futures]
    except BaseException:
        _ignore_signals()
        for f in futures:
            f.cancel()
        procs = list((getattr(pool, "_processes", None) or {}).values())  # the executor's worker processes
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        deadline = time.monotonic() + STOP_GRACE
        for proc in procs:
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)
        raise
    pool.shutdown()
    return done


def _clear_previous(out: Path, names: list[str]) -> None:
    """Remove an earlier comparison's files from ``out`` (its table, its figures, the results of
    the controllers about to run), so an interrupted run leaves nothing of the old one looking
    current."""
    from hydroarm.errors import HydroarmError
    from hydroarm.sim.result import clear_result
    from hydroarm.viz.figures import FIGURES, FORMATS

    try:
        for name in ("metrics.md", "metrics.json"):
            (out / name).unlink(missing_ok=True)
        for fig in FIGURES:
            for fmt in FORMATS:
                (out / "figures" / f"{fig}.{fmt}").unlink(missing_ok=True)
    except OSError as exc:
        raise HydroarmError(f"cannot clear the earlier comparison in {str(out)!r}: {exc.strerror or exc}") from None
    for n in names:
        clear_result(out / n)


def run(args) -> int:
    from hydroarm import control
    from hydroarm.errors import ScenarioError, interrupt_handled
    from hydroarm.sim import load_result, load_scenario
    from hydroarm.sim.metrics import metrics_table
    from hydroarm.viz.figures import write_figures

    names = [c.strip() for c in args.controllers.split(",") if c.strip()]
    if not names:
        raise ScenarioError(f"--controllers: no controller named in {args.controllers!r}; "
                            f"e.g. --controllers bsmc,afbsmc (valid: {', '.join(control.controller_names())}, "
                            "or module:Class)")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ScenarioError(f"--controllers: {', '.join(twice)} named more than once (each runs once, into its folder)")
    for n in names:
        try:
            control.resolve_controller(n)
        except ScenarioError as exc:
            raise ScenarioError(f"--controllers: {exc}") from None
    ov = overrides_from(args)
    sc = load_scenario(args.scenario, overrides=ov)  # validate once before starting anything
    for n in names:
        load_scenario(args.scenario, overrides={**ov, "controller.name": n})
    out = writable_dir(args.out or Path("out") / sc.name)
    jobs = [(args.scenario, {**ov, "controller.name": n}, str(out / folder_name(n)), False) for n in names]
    print(f"{sc.name}: running {', '.join(names)} ({sc.duration:g} s each) ...", flush=True)
    _clear_previous(out, names)
    try:
        if args.jobs > 1 and len(jobs) > 1:
            done = _run_pool(jobs, min(args.jobs, len(jobs)))
        else:
            done = [_one(*j) for j in jobs]
    except KeyboardInterrupt as exc:
        interrupt_handled()
        signum = getattr(exc, "signum", signal.SIGINT)
        print(f"hydroarm compare: {'interrupted' if signum == signal.SIGINT else 'terminated'}; no further "
              f"controller runs; {_partial_summary(out, names)}", file=sys.stderr)
        return 128 + int(signum)
    results, metrics = {}, {}
    for name, path, msg in done:
        results[name] = load_result(path)
        metrics[name] = results[name].metrics()
        if msg:
            print(f"  {name}: diverged: {msg}", file=sys.stderr)
    figs = write_figures(results, out / "figures")
    table = metrics_table(metrics)
    (out / "metrics.md").write_text(f"# {sc.name}\n\n{sc.description}\n\n{table}")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(table)
    print(f"figures: {out / 'figures'} ({len(figs)} files)")
    print(f"metrics: {out / 'metrics.md'}, {out / 'metrics.json'}")
    return 0


def _partial_summary(out: Path, names: list[str]) -> str:
    """Which controllers' results the interrupted comparison left in ``out``, and their status."""
    saved = []
    for n in names:
        meta = out / n / "meta.json"
        if (out / n / "result.npz").is_file() and meta.is_file():
            try:
                saved.append(f"{n} ({json.loads(meta.read_text()).get('status', '?')})")
            except (OSError, ValueError):
                pass
    return f"results in {out}: {', '.join(saved)}" if saved else "no results saved"
