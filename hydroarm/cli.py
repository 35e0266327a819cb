"""The ``hydroarm`` command line.

Each subcommand lives in ``hydroarm/commands/<name>.py`` with ``add_parser(subparsers)`` and
``run(args) -> int``. A :class:`~hydroarm.errors.HydroarmError` becomes one line on stderr and
exit code 2; programming errors keep their traceback. Ctrl-C (SIGINT) and SIGTERM end a command
with one line and exit code 130 / 143 (SIGTERM is raised as :class:`~hydroarm.errors.Interrupted`,
so cleanup runs and a run keeps its partial result). The current folder is put on ``sys.path``,
so a controller named ``module:Class`` can live there (docs/controllers.md).
"""

from __future__ import annotations

import signal
import sys

from hydroarm.errors import HydroarmError, install_stop_handlers, interrupt_handled, pending_stop

install_stop_handlers()  # before anything slow: Ctrl-C at any moment ends with exit 130
try:
    import argparse
    import importlib

    from hydroarm import __version__
except KeyboardInterrupt as _exc:
    print("hydroarm: interrupted", file=sys.stderr)
    sys.exit(128 + getattr(_exc, "signum", signal.SIGINT))

COMMANDS = ("check_urdf", "scenarios", "run", "compare", "report", "play", "rig", "study", "identify", "tune")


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
    install_stop_handlers()  # SIGINT and SIGTERM stop a command (cleanup runs, partial results saved)
    interrupt_handled()  # (a signal that stopped an earlier main() in this process is not pending)
    command = "hydroarm"
    from hydroarm.commands._common import add_cwd_to_path

    add_cwd_to_path()  # a module:Class controller name may live in the current folder
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        command = f"hydroarm {args.command}" if getattr(args, "command", None) else command
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        return int(args.func(args) or 0)
    except HydroarmError as exc:
        print(f"{command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM as Interrupted: exit 128 + the signal
        return _interrupted(command, getattr(exc, "signum", signal.SIGINT))
    except Exception:
        signum = pending_stop()
        if signum is None:  # a programming error: keep its traceback
            raise
        # the interrupt was swallowed by a library (an import guarded by ``except BaseException``)
        # and came back as another error: it is still Ctrl-C / SIGTERM
        return _interrupted(command, signum)


def _interrupted(command: str, signum: int) -> int:
    interrupt_handled()
    print(f"{command}: {'interrupted' if signum == signal.SIGINT else 'terminated'}", file=sys.stderr)
    return 128 + int(signum)


if __name__ == "__main__":
    sys.exit(main())
