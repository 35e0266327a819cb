"""``UdpRig``: the rig interface over the virtual rig's UDP protocol (:mod:`hydroarm.rig.protocol`).

The controller sees what it would see on the bench: encoder counts turned into angles with the
rig's announced scale (INFO), velocities estimated from them, ADC-quantised pressures, and the
network in between. ``open()`` sends HELLO until INFO arrives (bounded by ``connect_timeout``)
and waits for the first STATE.

The rig streams one STATE per period on its own clock, at an arbitrary phase of the loop's
period. :meth:`UdpRig.read_before` (the loop's read) drains the socket (at most 256 datagrams per
pass) and keeps the newest STATE; if none is new since the last read it polls the non-blocking
socket (``busy``; else it waits in ``select``) until one arrives or until ``read_margin``
(0.3 [ms]) before the loop's next deadline, which leaves the controller and the write their
time. Only a period in which no new state arrived at all is a stale read (``fresh = False``, the
previous sample again). ``read()`` outside the loop waits up to ``read_wait`` (0.3 [ms]).

Before its first period the loop asks :meth:`UdpRig.sample_phase`: the rig's states are watched
for ``align_periods`` (20) periods and the loop's deadlines are put ``align_after`` (0.2 [ms])
after their median arrival phase, as a hardware-timed DAQ's sample clock would pace it. A state
then waits for the loop, not the loop for the state, and one that comes up to
``T − read_margin`` late is still read in its period; at an arbitrary phase, arrivals that jitter
around the moment the read gives up would be read one period late (stale).
Sequence gaps count lost states, older ones count reordered states. ``write()`` sends a
COMMAND; ``safe_stop()`` sends 0 V and BYE.

The socket is connected to the rig's address, so a rig that has gone away surfaces on Linux as
``ConnectionRefusedError`` (from the ICMP port-unreachable reply), turned into a
:class:`~hydroarm.errors.RigError`. Addresses are loopback only.
"""

from __future__ import annotations

import select
import socket
import time

import numpy as np

from hydroarm.control.interface import Measurement
from hydroarm.errors import RigError
from hydroarm.rig import protocol as P
from hydroarm.rig.base import Rig
from hydroarm.rig.encoder import EncoderScale
from hydroarm.rig.velocity import VelocityEstimator

__all__ = ["UdpRig"]

_DRAIN = 256  # most datagrams read per read()


def check_loopback(host: str) -> None:
    from hydroarm.rig.config import _is_loopback

    if not _is_loopback(host):
        raise RigError(f"the virtual rig is served on loopback only (127.0.0.0/8, ::1, localhost), got {host!r}")


def arrival_phase(arrivals, period: float) -> tuple[float, float]:
    """The median arrival phase of samples sent once a ``period`` [s]: a time (on the arrivals'
    clock) at which one typically arrives, and the interquartile spread [s] of the phases.
    Phases are taken around the first arrival's, so a phase near the period's wrap-around is not
    split in two."""
    a = np.asarray(arrivals, dtype=np.float64)
    r = (a - a[0] + 0.5 * period) % period - 0.5 * period
    p25, p50, p75 = np.percentile(r, [25, 50, 75])
    return float(a[0] + p50), float(p75 - p25)


class UdpRig(Rig):
    """A virtual rig at ``host:port`` (see the module docstring)."""

    name = "udp"
    clock = "wall"

    def __init__(self, host: str = "127.0.0.1", port: int = 15700, *, connect_timeout: float = 5.0,
                 read_wait: float = 3e-4, read_margin: float = 3e-4, align_after: float | None = 2e-4,
                 align_periods: int = 20, velocity_cutoff_hz: float = 40.0) -> None:
        super().__init__()
        check_loopback(host)
        self.address = ("127.0.0.1" if host == "localhost" else host, int(port))
        self.connect_timeout = float(connect_timeout)
        self.read_wait = float(read_wait)
        self.read_margin = float(read_margin)
        self.align_after = None if align_after is None else float(align_after)
        self.align_periods = int(align_periods)
        self.phase_stats: dict = {}
        self.velocity_cutoff_hz = float(velocity_cutoff_hz)
        self.sock: socket.socket | None = None
        self.info = None
        self._reset_counters()

    @classmethod
    def from_section(cls, s) -> UdpRig:
        """From a rig TOML's ``[udp]`` section (:class:`~hydroarm.rig.config.UdpSection`)."""
        return cls(s.host, s.port, connect_timeout=s.connect_timeout_s, read_wait=s.read_wait_ms * 1e-3,
                   read_margin=s.read_margin_ms * 1e-3,
                   align_after=s.align_after_ms * 1e-3 if s.align_deadlines else None,
                   velocity_cutoff_hz=s.velocity_cutoff_hz)

    def _reset_counters(self) -> None:
        self.seq = 0
        self.last_state_seq = None
        self.states = 0
        self.lost = 0
        self.reordered = 0
        self.bad = 0
        self.stale = 0
        self.hold_expired = 0
        self.rig_overruns = 0
        self.last_flags = 0
        self.last_applied = np.zeros(3)
        self.info = None
        self._m = None

    # ---- connection ---------------------------------------------------------------------------
    def open(self) -> None:
        self._reset_counters()
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(("127.0.0.1", 0))
            s.connect(self.address)
            s.setblocking(False)
        except OSError as exc:
            s.close()
            raise RigError(f"cannot open a UDP socket to {self._where()}: {exc}") from None
        self.sock = s
        self.is_open = True
        try:
            self._handshake()
        except BaseException:
            self.is_open = False
            self.sock.close()
            self.sock = None
            raise
        self.safe = True

    def _where(self) -> str:
        return f"{self.address[0]}:{self.address[1]}"

    def _handshake(self) -> None:
        deadline = time.monotonic() + self.connect_timeout
        next_hello = 0.0
        while time.monotonic() < deadline:
            now = time.monotonic()
            if now >= next_hello and self.info is None:
                self._send(P.encode_hello(self._next_seq()), during="HELLO")
                next_hello = now + 0.1
            for kind, flags, seq, body in self._recv_all(wait=0.02, quiet=True):
                if kind == P.INFO and self.info is None:
                    rate, cpr, zero, hold, identity, name = body
                    self.info = {"rate_hz": rate, "counts_per_rev": tuple(cpr), "zero_rad": tuple(zero),
                                 "hold_s": hold, "scenario_id": identity, "scenario": name}
                    self.encoders = EncoderScale(tuple(cpr), (1, 1, 1), tuple(zero))
                elif kind == P.STATE and self.info is not None:
                    self._accept_state(flags, seq, body)
            if self.info is not None and self._m is not None:
                return
        raise RigError(f"no virtual rig answers on {self._where()} within {self.connect_timeout:g} [s] "
                       f"(start one with: hydroarm rig virtual --port {self.address[1]})")

    def _next_seq(self) -> int:
        self.seq = (self.seq + 1) & 0xFFFFFFFF
        return self.seq

    def _send(self, data: bytes, during: str) -> None:
        try:
            self.sock.send(data)
        except ConnectionRefusedError:
            raise RigError(f"the virtual rig at {self._where()} is gone (connection refused during {during})") from None
        except BlockingIOError:
            pass  # the send buffer is full: this datagram is lost, like on a congested link
        except OSError as exc:
            raise RigError(f"UDP send to {self._where()} failed during {during}: {exc}") from None

    def _recv_all(self, wait: float = 0.0, quiet: bool = False):
        """Decoded datagrams now available, after waiting up to ``wait`` [s] in ``select`` for
        the first (the handshake's wait, outside the loop)."""
        out = self._drain(quiet)
        if not out and wait > 0.0:
            r, _, _ = select.select([self.sock], [], [], wait)
            if r:
                out = self._drain(quiet)
        return out

    def _drain(self, quiet: bool = False):
        """The datagrams waiting now, decoded (at most ``_DRAIN``); never blocks."""
        out = []
        s = self.sock
        for _ in range(_DRAIN):
            try:
                data = s.recv(256)
            except BlockingIOError:
                break
            except ConnectionRefusedError:
                if quiet:
                    break
                raise RigError(f"the virtual rig at {self._where()} is gone (connection refused)") from None
            try:
                out.append(P.decode(data))
            except P.ProtocolError:
                self.bad += 1
        return out

    def _take_states(self) -> bool:
        """Accept the states waiting now; True if one of them is new."""
        fresh = False
        for kind, flags, seq, body in self._drain():
            if kind == P.STATE:
                fresh |= self._accept_state(flags, seq, body)
        return fresh

    # ---- the Rig interface --------------------------------------------------------------------
    def _accept_state(self, flags, seq, body) -> bool:
        if self.last_state_seq is not None:
            if not P.seq_newer(seq, self.last_state_seq):
                self.reordered += 1
                return False
            self.lost += ((seq - self.last_state_seq) & 0xFFFFFFFF) - 1
        self.last_state_seq = seq
        ack, t, counts, p, applied = body
        self.states += 1
        self.last_flags = flags
        self.last_applied = applied
        self.hold_expired += bool(flags & P.FLAG_HOLD_EXPIRED)
        self.rig_overruns += bool(flags & P.FLAG_OVERRUN)
        q = self.encoders.angle(counts)
        if self._m is None:
            self._vel = VelocityEstimator(self.velocity_cutoff_hz)
        qd = self._vel.update(t, q)
        self._m = Measurement(t, q, qd, p, qd_measured=False)
        return True

    def read(self) -> Measurement:
        """The newest state, waiting up to ``read_wait`` for a new one (outside the paced loop)."""
        return self.read_before(time.perf_counter() + self.read_wait + self.read_margin)

    def read_before(self, deadline: float, busy: bool = True) -> Measurement:
        """The newest state; if none is new, wait for it until ``read_margin`` before ``deadline``
        (``time.perf_counter``), polling the socket (``busy``) or in ``select``. ``fresh`` is
        False only if no new state arrived by then."""
        if not self.is_open:
            raise RigError("udp rig: read() before open()")
        fresh = self._take_states()
        if not fresh:
            until = deadline - self.read_margin
            if busy:
                clock = time.perf_counter
                while not fresh and clock() < until:
                    fresh = self._take_states()
            else:
                while not fresh and (left := until - time.perf_counter()) > 0.0:
                    r, _, _ = select.select([self.sock], [], [], left)
                    fresh = self._take_states() if r else False
        self.fresh = fresh
        self.stale += not fresh
        return self._m

    def sample_phase(self, period: float) -> float | None:
        """Watch the states for ``align_periods`` periods (polling, bounded) and return a
        ``time.perf_counter`` time ``align_after`` past their median arrival phase; None if
        alignment is off or fewer than 5 states came."""
        if self.align_after is None or not self.is_open:
            return None
        clock = time.perf_counter
        self._take_states()  # what queued up before: its arrival times are not the rig's phase
        arrivals = []
        end = clock() + self.align_periods * period
        while clock() < end:
            if self._take_states():
                arrivals.append(clock())
        if len(arrivals) < 5:
            self.phase_stats = {"phase_aligned": False, "phase_states_seen": len(arrivals)}
            return None
        when, spread = arrival_phase(arrivals, period)
        self.phase_stats = {"phase_aligned": True, "phase_states_seen": len(arrivals),
                            "phase_spread_us": round(spread * 1e6, 1),
                            "deadline_after_arrival_us": round(self.align_after * 1e6, 1)}
        return when + self.align_after

    def _write(self, u: np.ndarray) -> None:
        if not self.is_open:
            raise RigError("udp rig: write() before open()")
        self._send(P.encode_command(self._next_seq(), u), during="COMMAND")

    def safe_stop(self) -> bool:
        ok = super().safe_stop()
        if self.is_open:
            try:
                self._send(P.encode_bye(self._next_seq()), during="BYE")
            except RigError as exc:  # the rig is gone: the 0 V sent before is not known to have arrived
                self.safe_stop_error = str(exc)
                self.safe = False
                ok = False
        return ok

    def _close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def stats(self) -> dict:
        return {"states_received": self.states, "states_lost": self.lost, "states_reordered": self.reordered,
                "bad_datagrams": self.bad, "stale_reads": self.stale, "rig_hold_expired": self.hold_expired,
                "rig_overruns": self.rig_overruns, **self.phase_stats}
