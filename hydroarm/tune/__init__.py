"""Robust gain tuning: Optuna's TPE over a controller's gains, scored over a study's cases.

``load_tune(path)`` validates a tune file (gains, bounds, objective, the study whose cases it
runs); ``run_tune(tune, out)`` runs the trials not yet in ``out/optuna.db`` on the study engine's
workers and writes ``history.csv`` and ``best.toml`` (a preset file ``controller.preset`` can
name); ``verify`` and ``write_report`` put the tuned preset against the base one.
Needs Optuna (``pip install 'hydroarm[tune]'``).
"""

from hydroarm.tune.report import verify, write_report
from hydroarm.tune.search import TuneOutcome, objective_value, run_tune
from hydroarm.tune.spec import Tune, load_tune

__all__ = ["Tune", "TuneOutcome", "load_tune", "objective_value", "run_tune", "verify", "write_report"]
