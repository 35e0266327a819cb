"""The project's exception tree.

Every error a user can cause derives from :class:`HydroarmError` and from the builtin that fits,
so callers may catch either. The CLI turns a ``HydroarmError`` into one line on stderr and exit
code 2; anything else is a programming error and keeps its traceback.
"""

from __future__ import annotations


class HydroarmError(Exception):
    """Base of all errors hydroarm raises on bad input or a failed run."""


class ParameterError(HydroarmError, ValueError):
    """A physical or controller parameter is out of its valid range."""


class UrdfError(HydroarmError, ValueError):
    """A URDF file is missing, malformed or does not describe a supported arm."""


class ReachabilityError(HydroarmError, ValueError):
    """A task-space point cannot be reached within the joint limits."""


class ScenarioError(HydroarmError, ValueError):
    """A scenario or rig configuration names a bad field or value."""


class MachineError(HydroarmError, ValueError):
    """An arm and its hydraulics do not fit together (an actuator cannot reach a joint limit)."""


class MeasurementError(HydroarmError, ValueError):
    """A measurement given to a controller is not finite or has the wrong shape."""


class SimulationDiverged(HydroarmError, RuntimeError):
    """A simulation left the physical envelope (NaN, infinite, or past a bound)."""


class RigError(HydroarmError, RuntimeError):
    """The rig (real or virtual) failed: lost connection, driver missing, safety stop."""


class Interrupted(KeyboardInterrupt):
    """A run stopped by SIGINT (Ctrl-C) or SIGTERM. A ``KeyboardInterrupt`` (not a
    ``HydroarmError``): code that stops on Ctrl-C stops on it. ``signum`` is the signal
    (exit code 128 + signum); ``result``, where set, holds the samples up to the stop
    (status ``"interrupted"``)."""

    def __init__(self, message: str = "interrupted (SIGINT)", signum: int = 2) -> None:
        super().__init__(message)
        self.signum = signum
        self.result = None

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "interrupted"

    def __reduce__(self):  # picklable across a process pool (the result stays behind)
        return (type(self), (str(self), self.signum))


_pending: int | None = None  # a stop signal received and not yet handled (see install_stop_handlers)
_resent = 0  # signals the retry thread sent that the handler has not seen yet
_lock = None


def install_stop_handlers() -> None:
    """Make SIGINT and SIGTERM raise :class:`Interrupted` in the main thread (a no-op elsewhere),
    so ``finally`` blocks and atexit handlers run and a run saves its partial result.

    An exception raised while the main thread is inside a ctypes callback is dropped by ctypes
    (numba's cache loader runs in such callbacks during the first seconds of a run, while the
    compiled kernels load): so the signal is sent again every :data:`STOP_RETRY` seconds until
    the code that caught the interrupt calls :func:`interrupt_handled`. SIGINT stays ignored
    where the process inherited it ignored (a shell's background job), as Python does."""
    import signal
    import sys
    import threading

    global _lock
    if threading.current_thread() is not threading.main_thread():
        return
    _lock = threading.RLock()
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signal.signal(signal.SIGINT, _stop_handler)
    signal.signal(signal.SIGTERM, _stop_handler)
    hook = sys.unraisablehook

    def unraisable(info):  # the dropped Interrupted: it is raised again by the retry
        if not isinstance(info.exc_value, Interrupted):
            hook(info)

    sys.unraisablehook = unraisable


#: [s] between repeats of a stop signal that has not been handled yet
STOP_RETRY = 0.2


def _stop_handler(signum, frame):
    import signal
    import threading

    global _pending, _resent
    with _lock:
        if _resent > 0:
            _resent -= 1
            if _pending is None:  # a repeat that arrived after the interrupt was handled
                return
        first = _pending is None
        _pending = signum
    if first:
        threading.Thread(target=_retry, args=(signum,), daemon=True, name="hydroarm-stop-retry").start()
    name = "interrupted (SIGINT)" if signum == signal.SIGINT else "terminated (SIGTERM)"
    raise Interrupted(name, signum=signum)


def _retry(signum: int) -> None:
    import os
    import time

    global _resent
    while True:
        time.sleep(STOP_RETRY)
        with _lock:
            if _pending is None:
                return
            _resent += 1
            os.kill(os.getpid(), signum)


def interrupt_handled() -> None:
    """The interrupt raised by a stop signal has been caught: stop repeating the signal."""
    global _pending
    _pending = None  # one assignment: no lock, so a signal handled meanwhile cannot deadlock here


def pending_stop() -> int | None:
    """The stop signal received and not yet handled, else None. A library that catches every
    ``BaseException`` around an import (trimesh does, to defer a missing optional dependency)
    turns the :class:`Interrupted` into an unrelated error a moment later: the CLI asks this
    to tell such an error from a real one."""
    return _pending
