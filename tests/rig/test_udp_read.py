"""``UdpRig.read_before``: the loop's read of the virtual rig waits for this period's state by
polling the socket (or in ``select``), returns it as soon as it arrives, and gives up at the
deadline less the read margin with the previous sample (a stale read). A fake rig in a thread
answers on 127.0.0.1; every wait is bounded."""

import socket
import threading
import time

import numpy as np
import pytest

from hydroarm.rig import UdpRig
from hydroarm.rig import protocol as P

CPR = (20000, 16000, 12000)
ZERO = (0.5, -0.25, 0.1)


class FakeRig:
    """A server socket that answers HELLO with INFO and a first STATE, then sends what a test asks."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(5.0)
        self.port = self.sock.getsockname()[1]
        self.client = None
        self.seq = 0
        self._thread = threading.Thread(target=self._handshake, daemon=True)
        self._thread.start()

    def _handshake(self) -> None:
        data, addr = self.sock.recvfrom(256)
        assert P.decode(data)[0] == P.HELLO
        self.client = addr
        self.sock.sendto(P.encode_info(1, 1000.0, CPR, ZERO, 0.05, bytes(16), "fake"), addr)
        self.send_state(0.0, (0, 0, 0))

    def send_state(self, t: float, counts, seq: int | None = None) -> None:
        if seq is None:
            self.seq += 1
            seq = self.seq
        self.sock.sendto(P.encode_state(seq, 0, 0, t, counts, np.full(6, 5e6), np.zeros(3)), self.client)

    def close(self) -> None:
        self._thread.join(timeout=5.0)
        self.sock.close()


@pytest.fixture
def rig():
    fake = FakeRig()
    r = UdpRig(port=fake.port, connect_timeout=5.0, read_margin=2e-3)
    r.open()
    fake._thread.join(timeout=5.0)
    try:
        yield r, fake
    finally:
        r.sock.close()
        r.is_open = False
        fake.close()


def _angle(j: int, counts: int) -> float:
    return ZERO[j] + counts * 2.0 * np.pi / CPR[j]


@pytest.mark.parametrize("busy", [True, False])
def test_a_state_waiting_is_returned_at_once_the_newest_of_several(rig, busy):
    r, fake = rig
    fake.send_state(0.001, (10, 20, 30))
    fake.send_state(0.002, (11, 21, 31))
    time.sleep(0.05)  # both are in the socket before the read
    m = r.read_before(time.perf_counter() + 5.0, busy=busy)
    assert r.fresh and m.t == 0.002
    assert m.q == pytest.approx([_angle(0, 11), _angle(1, 21), _angle(2, 31)], abs=1e-12)


@pytest.mark.parametrize("busy", [True, False])
def test_the_read_waits_for_this_periods_state_and_returns_it(rig, busy):
    r, fake = rig
    sender = threading.Timer(0.03, fake.send_state, args=(0.004, (40, -50, 60)))
    sender.start()
    try:
        # a read that does not wait would return the sample of t = 0 (stale) long before the state is sent
        m = r.read_before(time.perf_counter() + 5.0, busy=busy)
    finally:
        sender.join(timeout=5.0)
    assert r.fresh and m.t == 0.004 and r.stale == 0
    assert m.q[1] == pytest.approx(_angle(1, -50), abs=1e-12)


@pytest.mark.parametrize("busy", [True, False])
def test_no_new_state_gives_the_previous_sample_at_the_deadline_less_the_margin(rig, busy):
    r, fake = rig
    before = r.read_before(time.perf_counter() + 0.01, busy=busy)  # the handshake's state, t = 0
    stale = r.stale
    deadline = time.perf_counter() + 0.05
    fake.send_state(0.009, (1, 2, 3), seq=fake.seq)  # the same sequence number: not a new state
    m = r.read_before(deadline, busy=busy)
    returned = time.perf_counter()
    assert not r.fresh and m is before and m.t == 0.0 and r.stale == stale + 1
    assert returned >= deadline - r.read_margin  # it waited until then, not less
    assert r.reordered == 1


@pytest.mark.wallclock
@pytest.mark.parametrize("busy", [True, False])
def test_the_read_gives_up_on_time(rig, busy):
    r, _ = rig
    late = []
    for _ in range(20):
        deadline = time.perf_counter() + 3e-3
        r.read_before(deadline, busy=busy)
        late.append(time.perf_counter() - (deadline - r.read_margin))
    assert min(late) >= 0.0 and np.median(late) < 2e-4, late  # within 0.2 ms of when it should give up


def test_arrival_phase_is_the_median_phase_across_the_wrap_around():
    from hydroarm.rig.udp import arrival_phase

    rng = np.random.default_rng(7)
    T = 1e-3
    for phase in (0.0, 1e-5, 4.9e-4, 9.95e-4, 3.3e-4):
        t0 = 1234.5 + phase
        k = np.sort(rng.choice(40, size=25, replace=False))  # some periods bring no state
        jitter = rng.uniform(-2e-5, 2e-5, k.size)
        jitter[3::6] += rng.uniform(1e-4, 4e-4, jitter[3::6].size)  # a few late ones
        when, spread = arrival_phase(t0 + k * T + jitter, T)
        # brute force: the phase the arrivals are closest to, on a 1 us grid of the period
        grid = np.arange(1000) * 1e-6
        d = (t0 + k * T + jitter)[:, None] - grid[None, :]
        dist = np.abs((d + T / 2) % T - T / 2)
        best = grid[np.argmin(np.median(dist, axis=0))]
        assert abs(((when - best) + T / 2) % T - T / 2) < 3e-5, (phase, when % T, best)
        assert 0.0 <= spread < 2e-4
