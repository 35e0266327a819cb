"""Studies: many runs from one file (base scenarios × controllers × parameter designs), on local
cores or a Ray cluster, with a results table and a report.

``load_study(path)`` validates a study file and resolves its cases; ``run_study(study, out)``
runs what is not done yet in ``out`` and writes ``results.parquet`` / ``results.csv``;
``write_report(out)`` writes ``report.md`` with figures.
"""

from hydroarm.study.engine import ENGINES, StudyOutcome, run_study
from hydroarm.study.spec import STUDY_DEFAULTS, Case, Study, load_study
from hydroarm.study.table import flatten_metrics, load_table

__all__ = ["ENGINES", "STUDY_DEFAULTS", "Case", "Study", "StudyOutcome", "flatten_metrics", "load_study",
           "load_table", "run_study", "write_report"]


def write_report(directory, **kwargs):
    """``report.md`` and ``figures/`` in a study's output folder (see hydroarm.study.report)."""
    from hydroarm.study.report import write_report as _write

    return _write(directory, **kwargs)
