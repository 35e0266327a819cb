"""The run log's writer process (standalone: imports numpy and the standard library only).

The loop process appends one row per period to ``raw/rows.f64`` (a float64 memory map) and
bumps ``raw/count.i64``. This process, started by :class:`hydroarm.rig.logger.RunLog`, wakes
every ``chunk_s``, flushes the map to disk (msync) and rewrites ``result.npz`` + ``meta.json``
atomically from the rows so far, so the folder opens with ``hydroarm.load_result`` at any time
and a crash of the loop process loses nothing that reached the map. Commands come on stdin,
one per line: ``close`` (the loop process writes the final log itself). End of stdin without
``close`` means the loop process died: the writer saves what it has with status ``"killed"``
and exits.

Rewriting the whole ``result.npz`` each chunk costs O(run length); past 20 chunks it is
rewritten every ``elapsed / 20`` instead (a 10-minute run: every 30 s). The raw map itself is
flushed every chunk regardless, and :func:`hydroarm.rig.logger.recover_log` rebuilds
``result.npz`` from it.

The writer runs at the lowest CPU priority it can get (Linux ``SCHED_IDLE``, else ``nice 19``):
a snapshot of a long run takes tens of milliseconds of CPU, and at normal priority it competes
with the loop (and, on the virtual rig, with the plant process) on a 2-core machine; at idle
priority it runs only on time the loop leaves free, and the log is still current within a chunk.
"""

from __future__ import annotations

import io
import json
import os
import select
import sys
import time
import zipfile
from pathlib import Path

import numpy as np

RAW = "raw"
ROWS = "rows.f64"
COUNT = "count.i64"
LAYOUT = "layout.json"


def read_layout(directory: Path) -> dict:
    return json.loads((directory / RAW / LAYOUT).read_text())


def open_maps(directory: Path, layout: dict, mode: str = "r"):
    rows = np.memmap(directory / RAW / ROWS, dtype=np.float64, mode=mode,
                     shape=(layout["capacity"], layout["ncols"]))
    count = np.memmap(directory / RAW / COUNT, dtype=np.int64, mode=mode, shape=(1,))
    return rows, count


def series_from_rows(rows: np.ndarray, n: int, layout: dict) -> dict[str, np.ndarray]:
    """Named series (rows [0, n)) from the column layout ``[[name, width, first_col], …]``."""
    out = {}
    block = np.array(rows[:n])  # one copy out of the map
    for name, width, col in layout["columns"]:
        out[name] = block[:, col].copy() if width == 0 else block[:, col:col + width].copy()
    return out


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_snapshot(directory: Path, status: str, message: str, layout: dict | None = None) -> int:
    """Rewrite ``result.npz`` (uncompressed) and ``meta.json`` from the raw rows; returns the
    number of samples written."""
    directory = Path(directory)
    layout = layout or read_layout(directory)
    rows, count = open_maps(directory, layout)
    n = int(min(max(count[0], 0), layout["capacity"]))
    series = series_from_rows(rows, n, layout)
    tmp = directory / ".result.npz.tmp"
    with open(tmp, "wb") as f:
        with zipfile.ZipFile(f, "w", zipfile.ZIP_STORED, allowZip64=True) as z:
            for name, arr in series.items():
                buf = io.BytesIO()
                np.lib.format.write_array(buf, np.ascontiguousarray(arr), allow_pickle=False)
                z.writestr(f"{name}.npy", buf.getvalue())
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, directory / "result.npz")
    meta = dict(layout.get("meta", {}), status=status, message=message, samples=n,
                log_written_at=time.time())
    _atomic_write_bytes(directory / "meta.json", json.dumps(meta, indent=2).encode())
    return n


def lower_priority() -> str:
    """Make this process the last to get a CPU: SCHED_IDLE where the OS has it, else nice 19."""
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        return "SCHED_IDLE"
    except (AttributeError, OSError):
        pass
    try:
        os.nice(19 - os.nice(0))
        return "nice 19"
    except (AttributeError, OSError):
        return "normal"


def main(argv: list[str]) -> int:
    lower_priority()
    directory = Path(argv[0])
    layout = read_layout(directory)
    chunk_s = float(layout["chunk_s"])
    rows, count = open_maps(directory, layout, mode="r")
    raw_fd = os.open(directory / RAW / ROWS, os.O_RDONLY)
    print("ready", flush=True)  # the loop starts once the writer's imports are done
    stdin = sys.stdin.buffer
    started = time.monotonic()
    last_n, last_write = -1, 0.0
    buf = b""
    while True:
        ready, _, _ = select.select([stdin], [], [], chunk_s)
        if ready:
            data = os.read(stdin.fileno(), 4096)
            if not data:  # the loop process is gone without closing the log
                n = write_snapshot(directory, "killed", "the loop process ended without closing the log; "
                                   "the samples up to its end are kept", layout)
                print(f"hydroarm rig log writer: loop process gone, {n} samples saved", file=sys.stderr)
                return 0
            buf += data
            if b"close" in buf:
                return 0
        now = time.monotonic()
        n = int(count[0])
        interval = max(chunk_s, (now - started) / 20.0)
        if n != last_n and now - last_write >= interval - 1e-3:
            try:
                os.fsync(raw_fd)  # the rows reach the disk (pages dirtied through the loop's map)
                write_snapshot(directory, "running", "", layout)
            except OSError as exc:  # disk full, folder removed: say so once per chunk, keep going
                print(f"hydroarm rig log writer: cannot write {directory}: {exc}", file=sys.stderr)
            last_n, last_write = n, now


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
