"""SIGINT and SIGTERM during a rig run: both must end in the safe state.

- :class:`StopSignals` (used by the loop) turns SIGINT and SIGTERM into a flag the loop polls
  once per period, so a stop never lands between a read and a write; the previous handlers are
  restored on exit.
- :func:`terminate_as_exit` (used around a whole run) makes SIGTERM raise ``SystemExit(143)``
  instead of killing the process outright, so ``with rig:`` blocks unwind and write the safe
  command (SIGINT already raises ``KeyboardInterrupt``).

Handlers can only be installed from the main thread; elsewhere both are no-ops (the caller then
stops the loop through its ``stop_event``).
"""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["StopSignals", "terminate_as_exit"]

_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


class StopSignals:
    """Context manager: SIGINT/SIGTERM set :attr:`received` (the signal's name) instead of raising."""

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled and _main_thread()
        self.received: str | None = None
        self._previous: dict = {}

    def _handler(self, signum, frame) -> None:
        if self.received is None:
            self.received = _NAMES.get(signum, f"signal {signum}")

    def __enter__(self) -> StopSignals:
        if self.enabled:
            for sig in _NAMES:
                self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for sig, old in self._previous.items():
            signal.signal(sig, old)
        self._previous.clear()


@contextlib.contextmanager
def terminate_as_exit():
    """SIGTERM raises ``SystemExit(143)`` inside the block (restored after)."""
    if not _main_thread():
        yield
        return

    def _raise(signum, frame):
        raise SystemExit(128 + signum)

    old = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)
