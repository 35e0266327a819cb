"""A study's results: one row per run, appended as it finishes, consolidated to Parquet and CSV.

Rows are appended to ``rows.jsonl`` (one JSON object a line, flushed and synced as each run
ends), so an interrupted study keeps every finished run and a rerun skips them. ``write_tables``
writes ``results.parquet`` (pyarrow) and ``results.csv`` with the rows of the study's current
runs in table order; rows of cases no longer in the file stay in ``rows.jsonl`` only.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["RowLog", "flatten_metrics", "load_table", "write_tables"]

ROWS = "rows.jsonl"
PARQUET = "results.parquet"
CSV = "results.csv"
#: statuses of a finished run (not run again on resume)
DONE = ("completed", "diverged", "error")
#: metrics that are bookkeeping, not a figure of merit
NOT_METRICS = ("status",)


def _number_list(v) -> bool:
    return isinstance(v, (list, tuple)) and all(
        (isinstance(x, (int, float)) and not isinstance(x, bool)) or x is None for x in v)


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``Result.metrics()`` as flat columns: a per-joint list ``rmse_deg`` -> ``rmse_deg_1..3``, a
    nested table ``window`` -> ``window_<name>``; lists of tables (payload segments) are left out.
    Every ``*_rad`` metric without a ``*_deg`` twin also gets one (degrees read better)."""
    out: dict[str, Any] = {}
    for key, v in metrics.items():
        if key in NOT_METRICS and not prefix:
            continue
        name = f"{prefix}{key}"
        if isinstance(v, Mapping):
            out.update(flatten_metrics(v, f"{name}_"))
        elif _number_list(v):
            for i, x in enumerate(v, start=1):
                out[f"{name}_{i}"] = None if x is None else float(x)
        elif isinstance(v, bool):
            out[name] = v
        elif isinstance(v, int):
            out[name] = v
        elif isinstance(v, float):
            out[name] = v
        elif v is None:
            continue
    for name in list(out):
        base, sep, rest = name.partition("_rad")
        if sep and (rest == "" or rest.startswith("_")):
            twin = f"{base}_deg{rest}"
            if twin not in out and isinstance(out[name], float):
                out[twin] = math.degrees(out[name])
    return out


class RowLog:
    """``rows.jsonl`` in a study folder: the rows done so far, and appending new ones."""

    def __init__(self, directory: str | Path):
        self.path = Path(directory) / ROWS

    def read(self) -> dict[str, dict]:
        """run id -> its last row (a line cut short by a crash is ignored)."""
        rows: dict[str, dict] = {}
        if not self.path.is_file():
            return rows
        with self.path.open() as f:
            for line in f:
                line = line.strip()
                if not line:
                    continue
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if isinstance(row, dict) and "run_id" in row:
                    rows[row["run_id"]] = row
        return rows

    def open(self):
        return _Appender(self.path)


class _Appender:
    def __init__(self, path: Path):
        self._f = path.open("a")

    def append(self, row: Mapping) -> None:
        self._f.write(json.dumps(row, separators=(",", ":"), allow_nan=True) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _columns(rows: Iterable[Mapping], first: list[str]) -> list[str]:
    cols = list(first)
    seen = set(cols)
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    return cols


def _column_values(rows: list[Mapping], col: str) -> list:
    vals = [r.get(col) for r in rows]
    nums = [v for v in vals if v is not None]
    if nums and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in nums) \
            and any(isinstance(v, float) for v in nums):
        vals = [None if v is None else float(v) for v in vals]
    return vals


def write_tables(directory: str | Path, rows: list[Mapping], first: list[str]) -> list[Path]:
    """``results.parquet`` (when pyarrow is installed) and ``results.csv``; returns the paths."""
    d = Path(directory)
    cols = _columns(rows, first)
    data = {c: _column_values(rows, c) for c in cols}
    written = []
    with (d / CSV).open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for i in range(len(rows)):
            w.writerow(["" if data[c][i] is None else data[c][i] for c in cols])
    written.append(d / CSV)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        (d / PARQUET).unlink(missing_ok=True)
        return written
    pq.write_table(pa.table(data), d / PARQUET)
    written.append(d / PARQUET)
    return written


def _parse(text: str):
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def load_table(directory: str | Path) -> list[dict]:
    """The rows of ``results.parquet`` (or ``results.csv`` without pyarrow) as dicts."""
    d = Path(directory)
    if (d / PARQUET).is_file():
        try:
            import pyarrow.parquet as pq
        except ImportError:
            pq = None
        if pq is not None:
            return pq.read_table(d / PARQUET).to_pylist()
    if (d / CSV).is_file():
        with (d / CSV).open(newline="") as f:
            return [{k: _parse(v) for k, v in r.items()} for r in csv.DictReader(f)]
    from hydroarm.errors import HydroarmError

    raise HydroarmError(f"{str(d)!r} holds no study results ({PARQUET} or {CSV}); run `hydroarm study run` first")
