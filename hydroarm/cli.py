"""The ``hydroarm`` command line.

Each subcommand lives in ``hydroarm/commands/<name>.py`` with ``add_parser(subparsers)`` and
``run(args) -> int``. A :class:`~hydroarm.errors.HydroarmError` becomes one line on stderr and
exit code 2; programming errors keep their traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from hydroarm import __version__
from hydroarm.errors import HydroarmError

COMMANDS = ("check_urdf", "scenarios", "run", "compare", "report", "play", "rig", "study", "tune")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit 2), like every other user error."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hydroarm",
        description="Simulate, control and drive a 3-DOF electro-hydraulic manipulator.",
    )
    parser.add_argument("--version", action="version", version=f"hydroarm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        module = importlib.import_module(f"hydroarm.commands.{name}")
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except HydroarmError as exc:
        print(f"hydroarm {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hydroarm {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
