"""Helpers shared by the CLI commands: --set parsing, output folders, running one scenario."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from hydroarm.errors import HydroarmError, ScenarioError


def add_scenario_options(p, controller: bool = True) -> None:
    p.add_argument("scenario", metavar="NAME_OR_PATH", help="built-in scenario name (hydroarm scenarios) or TOML file")
    p.add_argument("--urdf", metavar="PATH",
                   help="swap in another arm URDF (plant and controller model; its hydraulics: "
                   "<stem>.hydraulics.toml beside it, else the paper's)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field, e.g. --set duration=5 --set controller.gains.lambda=[60,60,50]")
    p.add_argument("--out", metavar="DIR", help="output folder (default: out/<scenario>...)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_window_option(p)


def add_window_option(p) -> None:
    p.add_argument("--window", metavar="T0:T1", help="also report errors inside [T0, T1] [s] (T1 empty: to the end), "
                                                     "e.g. --window 2: (sets metrics.window)")


def parse_window(text: str) -> list[float]:
    """``--window`` text: ``T0:T1``, ``T0:`` or ``T0`` [s] → [t0, t1] or [t0] (metrics.window)."""
    a, sep, b = text.partition(":")
    try:
        t0 = float(a) if a.strip() else 0.0
        out = [t0] + ([float(b)] if sep and b.strip() else [])
    except ValueError:
        raise ScenarioError(f"--window {text!r}: expected T0:T1 or T0: in seconds, e.g. --window 2:") from None
    return out


def overrides_from(args) -> dict:
    from hydroarm.schema import parse_value

    out = {}
    for item in args.sets:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ScenarioError(f"--set {item!r}: expected KEY=VALUE, e.g. --set duration=5")
        out[key.strip()] = parse_value(value.strip())
    if getattr(args, "urdf", None):
        out["arm.urdf"] = args.urdf
        out["plant.urdf"] = args.urdf
        out["controller.urdf"] = args.urdf
    if getattr(args, "window", None):
        out["metrics.window"] = parse_window(args.window)
    return out


def folder_name(controller: str) -> str:
    """A controller name as part of a folder name (``module:Class`` → ``module.Class``)."""
    return controller.replace(":", ".").replace("/", "_")


def add_cwd_to_path() -> None:
    """Make modules in the current folder importable for ``module:Class`` controller names (as
    ``python -m`` does; the ``hydroarm`` script's own folder is on sys.path instead)."""
    import sys

    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)


def writable_dir(path: str | Path) -> Path:
    d = Path(path)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise HydroarmError(f"cannot create output folder {str(d)!r}: {exc.strerror or exc}") from None
    if not os.access(d, os.W_OK):
        raise HydroarmError(f"output folder {str(d)!r} is not writable")
    return d


# ---- argparse types: a bad value is argparse's one-line usage error (exit 2) ---------------------


def port_arg(text: str) -> int:
    """A UDP/TCP port, 0 (any free port) to 65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number 0..65535, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number 0..65535, got {port}")
    return port


def positive_float_arg(text: str) -> float:
    """A finite number > 0 (a rate, a duration)."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return x


def positive_int_arg(text: str) -> int:
    """An integer >= 1 (a count)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {n}")
    return n


def rt_priority_arg(text: str) -> int:
    """A SCHED_FIFO priority, 1..99 (Linux's range)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a SCHED_FIFO priority 1..99, got {text!r}") from None
    if not 1 <= n <= 99:
        raise argparse.ArgumentTypeError(f"expected a SCHED_FIFO priority 1..99, got {n}")
    return n
