"""The virtual rig's UDP protocol (version 2): five datagram types, little-endian ``struct`` layouts.

Every datagram starts with the same 12-byte header::

    offset size type  field
    0      4    4s    magic  b"HYRG"
    4      1    B     version (2)
    5      1    B     type: 1 HELLO, 2 INFO, 3 COMMAND, 4 STATE, 5 BYE
    6      2    H     flags (STATE only, else 0): bit 0 HOLD_EXPIRED, bit 1 SAFE_BY_BYE, bit 2 OVERRUN
    8      4    I     seq: the sender's sequence number (wraps at 2**32)

followed by the type's body:

==========  ===========  ==========================================================================
type        direction    body (after the header)
==========  ===========  ==========================================================================
HELLO   1   client → rig none. The rig answers INFO and streams STATE to the sender from then on
                         (one client at a time: the last HELLO wins).
INFO    2   rig → client ``<d3I3dd16s32s``: rate [Hz]; counts per revolution ×3; joint angle at
                         count 0 [rad] ×3; hold time [s]; scenario identity (16 bytes,
                         :func:`scenario_identity`); scenario name (UTF-8, zero-padded). 112 bytes.
COMMAND 3   client → rig ``<3d``: valve commands u1, u2, u3 [V] (controller units, ±15 V).
                         36 bytes. Commands older than the newest one applied (by seq) are ignored.
STATE   4   rig → client ``<Id3q6d3d``: ack (seq of the last command applied); t [s] (the rig's
                         sample time); encoder counts ×3 (int64); chamber pressures P1_1, P2_1,
                         P1_2, P2_2, P1_3, P2_3 [Pa] (ADC-quantised); command applied in the
                         period [V] ×3. 120 bytes in all. One per rig period.
BYE     5   client → rig none. The rig applies the safe command (0 V) at once and stops streaming.
==========  ===========  ==========================================================================

The rig holds the newest command for ``hold`` seconds (default 0.05) and then applies the safe
command by itself (flag HOLD_EXPIRED) until a new command arrives. Datagrams with a wrong magic,
version, type or size are dropped and counted. Both ends bind to loopback only.

The scenario identity in INFO lets a client refuse a rig that simulates another arm, plant or
payload schedule than the scenario it runs (version 2; version 1 had no identity).
"""

from __future__ import annotations

import hashlib
import json
import struct

import numpy as np

__all__ = ["BYE", "COMMAND", "FLAG_HOLD_EXPIRED", "FLAG_OVERRUN", "FLAG_SAFE_BY_BYE", "HELLO", "INFO", "MAGIC",
           "STATE", "VERSION", "decode", "encode_command", "encode_hello", "encode_info", "encode_state",
           "encode_bye", "scenario_identity"]

MAGIC = b"HYRG"
VERSION = 2
HELLO, INFO, COMMAND, STATE, BYE = 1, 2, 3, 4, 5
FLAG_HOLD_EXPIRED, FLAG_SAFE_BY_BYE, FLAG_OVERRUN = 1, 2, 4

HEADER = struct.Struct("<4sBBHI")
_INFO = struct.Struct("<4sBBHId3I3dd16s32s")
#: Scenario sections that define what a virtual rig simulates (the arm, its hydraulics, the payload).
IDENTITY_SECTIONS = ("arm", "plant", "payload")
_COMMAND = struct.Struct("<4sBBHI3d")
_STATE = struct.Struct("<4sBBHIId3q6d3d")
SIZES = {HELLO: HEADER.size, INFO: _INFO.size, COMMAND: _COMMAND.size, STATE: _STATE.size, BYE: HEADER.size}
_SEQ = 0xFFFFFFFF


class ProtocolError(ValueError):
    """A datagram that is not of this protocol version (magic, version, type or size)."""


def encode_hello(seq: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, HELLO, 0, seq & _SEQ)


def encode_bye(seq: int) -> bytes:
    return HEADER.pack(MAGIC, VERSION, BYE, 0, seq & _SEQ)


def scenario_identity(scenario) -> bytes:
    """16 bytes (SHA-256, truncated) of the scenario's :data:`IDENTITY_SECTIONS`: equal for two
    scenarios whose rigs simulate the same arm, plant and payload schedule."""
    from hydroarm.schema import to_dict

    data = to_dict(scenario)
    text = json.dumps({k: data.get(k) for k in IDENTITY_SECTIONS}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).digest()[:16]


def encode_info(seq: int, rate_hz: float, counts_per_rev, zero_rad, hold_s: float, scenario_id: bytes = b"",
                scenario_name: str = "") -> bytes:
    name = scenario_name.encode("utf-8")[:32]
    return _INFO.pack(MAGIC, VERSION, INFO, 0, seq & _SEQ, float(rate_hz), *map(int, counts_per_rev),
                      *map(float, zero_rad), float(hold_s), bytes(scenario_id)[:16], name)


def encode_command(seq: int, u) -> bytes:
    u0, u1, u2 = (float(x) for x in u)
    return _COMMAND.pack(MAGIC, VERSION, COMMAND, 0, seq & _SEQ, u0, u1, u2)


def encode_state(seq: int, flags: int, ack: int, t: float, counts, pressures, applied) -> bytes:
    return _STATE.pack(MAGIC, VERSION, STATE, flags, seq & _SEQ, ack & _SEQ, float(t), *map(int, counts),
                       *map(float, pressures), *map(float, applied))


def decode(data: bytes) -> tuple[int, int, int, tuple]:
    """(type, flags, seq, body fields) of a datagram; raises :class:`ProtocolError`."""
    if len(data) < HEADER.size:
        raise ProtocolError(f"datagram of {len(data)} bytes is shorter than the {HEADER.size}-byte header")
    magic, version, kind, flags, seq = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ProtocolError(f"bad magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise ProtocolError(f"protocol version {version}, expected {VERSION}")
    size = SIZES.get(kind)
    if size is None:
        raise ProtocolError(f"unknown datagram type {kind}")
    if len(data) != size:
        raise ProtocolError(f"type {kind} datagram of {len(data)} bytes, expected {size}")
    if kind == INFO:
        f = _INFO.unpack(data)[5:]
        body = (f[0], f[1:4], f[4:7], f[7], f[8], f[9].rstrip(b"\0").decode("utf-8", "replace"))
    elif kind == COMMAND:
        body = (np.array(_COMMAND.unpack(data)[5:8]),)
    elif kind == STATE:
        f = _STATE.unpack(data)[5:]
        body = (f[0], f[1], np.array(f[2:5], dtype=np.int64), np.array(f[5:11]), np.array(f[11:14]))
    else:
        body = ()
    return kind, flags, seq, body


def seq_newer(a: int, b: int) -> bool:
    """True when sequence number ``a`` comes after ``b`` (modulo 2**32)."""
    return 0 < ((a - b) & _SEQ) < 0x80000000
