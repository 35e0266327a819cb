"""The rig interface: one small abstract base that the bench, the virtual rig and the simulator
implement, so the same loop and controllers run on all three.

A :class:`Rig` is opened, read and written once per control period, and always left in its safe
state (valves at their safe command, 0 [V]: a critically-centred spool then holds the actuators).
Used as a context manager, ``with rig:`` opens it and, on every way out — normal exit, an
exception, ``KeyboardInterrupt`` (SIGINT), ``SystemExit`` (SIGTERM, see
:func:`hydroarm.rig.signals.terminate_as_exit`) — calls :meth:`Rig.close`, which writes the
safe command first.

``clock`` says who keeps time: ``"wall"`` (the loop paces itself on ``time.perf_counter``),
``"rig"`` (``read()`` blocks until the rig's next hardware sample: NI-DAQmx hardware-timed single
point) or ``"simulated"`` (the rig's time advances by one period per read/write cycle, so the loop
may run faster than real time).
"""

from __future__ import annotations

import abc

import numpy as np

from hydroarm.control.interface import Measurement

__all__ = ["SAFE_COMMAND", "Rig"]

SAFE_COMMAND = np.zeros(3)
"""The valves' safe command [V]: 0 V, spool centred."""
SAFE_COMMAND.setflags(write=False)


class Rig(abc.ABC):
    """A bench behind ``open / read / write / safe_stop / close``.

    Subclasses set ``name`` and ``clock`` and implement :meth:`open`, :meth:`read`,
    :meth:`_write` and :meth:`_close`. After each :meth:`read`, :attr:`fresh` tells whether it
    brought a new sample (False: the previous one again; the loop's watchdog counts these).
    """

    name: str = "rig"
    clock: str = "wall"  # "wall" | "rig" | "simulated"

    def __init__(self) -> None:
        self.fresh = False
        self.is_open = False
        self.safe = True  # the last command written is the safe command
        self.safe_stop_error: str | None = None

    # ---- to implement ---------------------------------------------------------------------
    @abc.abstractmethod
    def open(self) -> None:
        """Connect to the bench and start its I/O with the valves at the safe command."""

    @abc.abstractmethod
    def read(self) -> Measurement:
        """The newest measurement: time stamp [s], joint angles [rad], velocities [rad/s]
        (estimated unless measured), chamber pressures [Pa]. Sets :attr:`fresh`."""

    @abc.abstractmethod
    def _write(self, volts: np.ndarray) -> None:
        """Send three valve commands [V] (already finite, shape (3,))."""

    @abc.abstractmethod
    def _close(self) -> None:
        """Release the bench's resources (the safe command has been written)."""

    # ---- shared behaviour -----------------------------------------------------------------
    def read_before(self, deadline: float, busy: bool = True) -> Measurement:
        """:meth:`read`, for a loop whose next deadline is ``deadline`` (``time.perf_counter``):
        a rig whose samples arrive on their own clock (the virtual rig) waits for this period's
        sample until shortly before it, by polling (``busy``) or in the kernel. By default the
        same as :meth:`read`."""
        return self.read()

    def sample_phase(self, period: float) -> float | None:
        """When this rig's samples arrive on their own clock: a ``time.perf_counter`` time at which
        one typically arrives (the loop sets its deadlines just after it); None (the default):
        the loop picks its own phase."""
        return None

    def write(self, volts) -> None:
        """Command the three valves [V] (controller units; each rig maps them to its outputs)."""
        u = np.asarray(volts, dtype=np.float64)
        if u.shape != (3,) or not np.isfinite(u).all():
            from hydroarm.errors import RigError

            raise RigError(f"{self.name}: valve command must be 3 finite volts, got {u!r}")
        self._write(u)
        self.safe = not u.any()

    def safe_stop(self) -> bool:
        """Write the safe command (0 V). Never raises: a failure is kept in
        :attr:`safe_stop_error` and False returned (the bench may already be gone)."""
        if not self.is_open:
            return self.safe
        try:
            self._write(SAFE_COMMAND.copy())
        except Exception as exc:  # noqa: BLE001 - stopping must not raise over the original error
            self.safe_stop_error = f"{type(exc).__name__}: {exc}"
            return False
        self.safe = True
        return True

    def close(self) -> None:
        """Safe command, then release the bench. Idempotent."""
        if not self.is_open:
            return
        try:
            self.safe_stop()
        finally:
            self.is_open = False
            self._close()

    def stats(self) -> dict:
        """Rig-specific counters for the loop report (packets lost, timing mode, …)."""
        return {}

    def __enter__(self) -> Rig:
        if not self.is_open:
            self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, clock={self.clock!r}, open={self.is_open})"
