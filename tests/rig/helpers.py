"""Shared pieces of the rig tests: the experiment scenario, controllers, the virtual rig process."""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time

import numpy as np
from hydroarm.control import Command, Controller

EXP = "paper-exp-sine-noload"  # Sec. 5 Case 1: the experiment sine, encoders, no velocity sensor


def rig_command(*args: str) -> list[str]:
    """``hydroarm rig ARGS`` as a subprocess argv: through the CLI once ``rig`` is wired into it,
    else through the command module's own entry point."""
    from hydroarm import cli

    if "rig" in cli.COMMANDS:
        return [sys.executable, "-m", "hydroarm.cli", "rig", *args]
    return [sys.executable, "-m", "hydroarm.commands.rig", *args]


class VirtualRigProcess:
    """``hydroarm rig virtual --port 0 …`` in a subprocess, bounded by ``--duration``."""

    def __init__(self, *extra: str, duration: float = 30.0, scenario: str = EXP, timeout: float = 60.0) -> None:
        argv = rig_command("virtual", "--port", "0", "--scenario", scenario, "--duration", str(duration), *extra)
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        r, _, _ = select.select([self.proc.stdout], [], [], timeout)
        line = self.proc.stdout.readline() if r else ""
        m = re.search(r"udp://127\.0\.0\.1:(\d+)", line)
        if not m:
            self.proc.kill()
            out, err = self.proc.communicate(timeout=10)
            raise RuntimeError(f"virtual rig did not start: {line!r} {out!r} {err!r}")
        self.port = int(m.group(1))
        self.banner = line

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait(timeout=10)

    def stop(self) -> str:
        """SIGINT (a clean stop), then the rest of its output."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            out, _ = self.proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate(timeout=10)
        return out

    def __enter__(self) -> VirtualRigProcess:
        return self

    def __exit__(self, *exc) -> None:
        if self.proc.poll() is None:
            self.stop()


class ConstantCommand(Controller):
    """Open loop: the same valve command every period."""

    name = "test-constant"

    def __init__(self, dt: float, u) -> None:
        super().__init__(dt)
        self.u = np.asarray(u, dtype=float)

    def reset(self) -> None:
        pass

    def update(self, t, measurement, reference):
        return Command(self.u)


class FailingController(Controller):
    """Raises a programming error at a given time (the loop must still stop safely)."""

    name = "test-failing"

    def __init__(self, dt: float, t_fail: float) -> None:
        super().__init__(dt)
        self.t_fail = t_fail

    def reset(self) -> None:
        pass

    def update(self, t, measurement, reference):
        if t >= self.t_fail:
            raise ZeroDivisionError("controller bug")
        return Command(np.zeros(3))


def wait_for(predicate, timeout: float, step: float = 0.01) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return predicate()


def loose_limits(**changes):
    """Safety limits for tests of the loop's mechanics on a shared, loaded 2-core machine: a
    watchdog of 1 s, and velocity / tracking bounds a stall of tens of ms cannot trip (the tests
    of those limits set their own)."""
    from dataclasses import replace

    from hydroarm.rig import SafetyLimits

    loose = {"watchdog_periods": 1000, "late_periods": 1000, "velocity": np.full(3, 10.0),
             "tracking_error": np.radians(np.full(3, 45.0))}
    return replace(SafetyLimits.default(), **{**loose, **changes})


os.environ.setdefault("PYTHONUNBUFFERED", "1")
