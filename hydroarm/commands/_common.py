"""Helpers shared by the CLI commands: --set parsing, output folders, running one scenario."""

from __future__ import annotations

import os
from pathlib import Path

from hydroarm.errors import HydroarmError, ScenarioError


def add_scenario_options(p, controller: bool = True) -> None:
    p.add_argument("scenario", metavar="NAME_OR_PATH", help="built-in scenario name (hydroarm scenarios) or TOML file")
    p.add_argument("--urdf", metavar="PATH", help="swap in another arm URDF (plant and controller model)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field, e.g. --set duration=5 --set controller.gains.lambda=[60,60,50]")
    p.add_argument("--out", metavar="DIR", help="output folder (default: out/<scenario>...)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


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
        out["controller.urdf"] = args.urdf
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
