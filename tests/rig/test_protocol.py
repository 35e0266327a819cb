"""The UDP protocol: layouts, sizes, round trips, and what is rejected."""

import struct

import numpy as np
import pytest

from hydroarm.rig import protocol as P


def test_sizes_and_little_endian_header():
    sizes = (P.SIZES[P.HELLO], P.SIZES[P.INFO], P.SIZES[P.COMMAND], P.SIZES[P.STATE], P.SIZES[P.BYE])
    assert sizes == (12, 112, 36, 120, 12)
    data = P.encode_command(0x01020304, [1.0, -2.0, 3.5])
    assert data[:4] == b"HYRG" and data[4] == P.VERSION == 2 and data[5] == P.COMMAND
    assert data[8:12] == bytes([4, 3, 2, 1])  # little-endian seq
    assert struct.unpack("<3d", data[12:]) == (1.0, -2.0, 3.5)


def test_round_trips():
    kind, flags, seq, (ack, t, counts, p, applied) = P.decode(
        P.encode_state(7, P.FLAG_HOLD_EXPIRED, 5, 1.25, [-3, 2**40, 0], np.arange(6) * 1e5, [0.0, 1.5, -2.0]))
    assert (kind, flags, seq, ack, t) == (P.STATE, P.FLAG_HOLD_EXPIRED, 7, 5, 1.25)
    assert counts.tolist() == [-3, 2**40, 0] and p.tolist() == (np.arange(6) * 1e5).tolist()
    assert applied.tolist() == [0.0, 1.5, -2.0]
    kind, _, seq, (rate, cpr, zero, hold, ident, name) = P.decode(
        P.encode_info(3, 1000.0, (20000,) * 3, (2.0, 2.0, 0.2), 0.05, b"0123456789abcdef", "paper-exp-sine-5kg"))
    assert (kind, seq, rate, cpr, zero, hold) == (P.INFO, 3, 1000.0, (20000,) * 3, (2.0, 2.0, 0.2), 0.05)
    assert (ident, name) == (b"0123456789abcdef", "paper-exp-sine-5kg")
    assert P.decode(P.encode_hello(1))[0] == P.HELLO and P.decode(P.encode_bye(2))[:3] == (P.BYE, 0, 2)
    assert P.decode(P.encode_command(2**32 + 5, [0, 0, 0]))[2] == 5  # seq wraps


@pytest.mark.parametrize("data, message", [
    (b"HYR", "shorter than"),
    (b"XXXX" + P.encode_hello(1)[4:], "bad magic"),
    (P.encode_hello(1)[:4] + bytes([1]) + P.encode_hello(1)[5:], "version 1"),
    (P.encode_hello(1)[:5] + bytes([9]) + P.encode_hello(1)[6:], "unknown datagram type 9"),
    (P.encode_command(1, [0, 0, 0])[:-1], "35 bytes, expected 36"),
])
def test_rejects(data, message):
    with pytest.raises(P.ProtocolError, match=message):
        P.decode(data)


def test_sequence_order_wraps():
    assert P.seq_newer(1, 0) and not P.seq_newer(0, 1) and not P.seq_newer(5, 5)
    assert P.seq_newer(2, 0xFFFFFFFE)  # across the wrap
