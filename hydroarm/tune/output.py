"""What a search leaves in its folder besides the storage: the history table and the best preset."""

from __future__ import annotations

import json
from pathlib import Path

from hydroarm.study.table import write_tables
from hydroarm.tune.spec import Tune

__all__ = ["history_rows", "preset_text", "write_history", "write_preset"]

HISTORY_FIRST = ["trial", "state", "value", "cases_run", "diverged", "reason"]


def history_rows(tune: Tune, study) -> list[dict]:
    """One row per trial: state, objective and its parts, parameters, the gains they give."""
    rows = []
    for t in study.get_trials(deepcopy=False):
        a = t.user_attrs
        parts = a.get("parts") or {}
        row = {"trial": t.number, "state": t.state.name.lower(),
               "value": t.value if t.value is not None else parts.get("value"),
               "cases_run": a.get("cases_run"), "diverged": a.get("diverged"), "reason": a.get("reason", "")}
        for k in ("stat", "diverged_pen", "saturation_pen", "chattering_pen"):
            row[f"objective_{k}"] = parts.get(k)
        for k, v in t.params.items():
            row[f"param_{k}"] = v
        for k, v in (a.get("gains") or {}).items():
            row[f"gain_{k}"] = json.dumps(v) if isinstance(v, list) else v
        row["wall_s"] = a.get("wall_s")
        row["base"] = bool(a.get("base"))
        rows.append(row)
    return rows


def write_history(tune: Tune, study, out: Path) -> list[Path]:
    """``history.csv`` (and ``history.parquet`` with pyarrow) in ``out``."""
    rows = history_rows(tune, study)
    tmp = out / ".history"
    tmp.mkdir(exist_ok=True)
    written = []
    for p in write_tables(tmp, rows, HISTORY_FIRST):
        target = out / f"history{p.suffix}"
        p.replace(target)
        written.append(target)
    if not any(p.suffix == ".parquet" for p in written):  # no pyarrow: no stale Parquet beside the CSV
        (out / "history.parquet").unlink(missing_ok=True)
    return written


def _toml_value(v) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v)) if float(v) != float("inf") else "inf"


def preset_text(tune: Tune, trial) -> str:
    """A preset file (hydroarm.control.gains.load_preset_file) with the trial's gains."""
    gains = trial.user_attrs.get("gains") or tune.gains_of(trial.params)
    lines = [f"# Gain preset found by `hydroarm tune` ({tune.path.name}, trial {trial.number},",
             f"# objective {trial.value:.6g}); name it with controller.preset = \"<this file>\".",
             f"base = {_toml_value(tune.file.base)}",
             f"controller = {_toml_value(tune.file.controller)}",
             f"source = {_toml_value(f'hydroarm tune {tune.path.name}, trial {trial.number}')}",
             f"objective = {trial.value!r}", "", "[gains]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in gains.items()]
    return "\n".join(lines) + "\n"


def write_preset(tune: Tune, trial, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(preset_text(tune, trial))
    return p
