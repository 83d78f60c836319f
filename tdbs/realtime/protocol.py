"""The wire protocol between a controller and an arm (or ``tdbs serve-plant``): UDP datagrams,
binary, little-endian, versioned, each closed by a CRC-32 (docs/realtime.md gives every byte,
so that a microcontroller's firmware can speak it).

A datagram is a 28-byte header, a payload whose length the header gives, and the CRC-32
(IEEE 802.3, as :func:`zlib.crc32`) of the header and payload::

    header  = magic "TDBS", version, type, flags, seq, time [s], payload length, n, s, m
    payload = HELLO: period [s]
              MEASUREMENT: applied seq, late count, round trip [s], q [rad], q̇ [rad/s],
                           X [m], Ẋ [m/s]
              COMMAND: u [V]
              BYE: nothing

:func:`decode` checks everything a truncated, fuzzed or foreign datagram breaks (length,
magic, version, type, sizes, CRC, finite numbers) and raises :class:`ProtocolError`; a
receiver counts it and reads on.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

import numpy as np

__all__ = ["VERSION", "MAGIC", "HELLO", "MEASUREMENT", "COMMAND", "BYE", "HEADER",
           "WATCHDOG", "LATE", "BEHIND", "STOP", "REFUSED", "NO_SEQ", "Message", "ProtocolError",
           "encode", "decode", "hello", "measurement", "command", "bye", "MAX_DATAGRAM"]

MAGIC = b"TDBS"
VERSION = 1
#: message types
HELLO, MEASUREMENT, COMMAND, BYE = 1, 2, 3, 4
TYPES = {HELLO: "hello", MEASUREMENT: "measurement", COMMAND: "command", BYE: "bye"}
#: header: magic, version, type, flags, seq, time [s], payload length [bytes], n, s, m, 3 pad
HEADER = struct.Struct("<4sBBHIdHBBB3x")
CRC = struct.Struct("<I")
#: measurement flags (the plant's status)
WATCHDOG = 1 << 0      # the watchdog tripped: the plant applies zero voltage
LATE = 1 << 1          # no command for the last period arrived in time: the older one held
BEHIND = 1 << 2        # the plant sent this sample late (behind real time)
#: command flag: apply zero voltage now and keep it (the session ends)
STOP = 1 << 0
#: bye flag: the plant refused the session (another joint count, task size or period)
REFUSED = 1 << 0
#: "no command applied yet" in a measurement's applied seq
NO_SEQ = 0xFFFFFFFF
#: the largest datagram a receiver reads [bytes]
MAX_DATAGRAM = 2048
_MEASUREMENT_HEAD = struct.Struct("<IId")      # applied seq, late count, round trip [s]
_HELLO = struct.Struct("<d")                   # period [s]


class ProtocolError(ValueError):
    """A datagram that is not a valid message of this protocol (the reason says why)."""


@dataclass
class Message:
    """One decoded datagram. ``time``: the sender's time [s] (a measurement: the plant's
    time of the sample); the arrays are the payload's, in SI units."""

    kind: int
    seq: int
    time: float
    flags: int = 0
    n: int = 0
    s: int = 0
    m: int = 0
    period: float | None = None                       # HELLO
    applied_seq: int | None = None                    # MEASUREMENT
    late_count: int = 0
    round_trip: float = math.nan                      # MEASUREMENT [s]
    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    x: np.ndarray | None = None
    dx: np.ndarray | None = None
    u: np.ndarray | None = None                       # COMMAND


def payload_length(kind: int, n: int, s: int, m: int) -> int:
    """The payload length [bytes] of a message of ``kind`` for n joints and task sizes s, m."""
    if kind == HELLO:
        return _HELLO.size
    if kind == MEASUREMENT:
        return _MEASUREMENT_HEAD.size + 8 * (2 * n + s + m)
    if kind == COMMAND:
        return 8 * n
    if kind == BYE:
        return 0
    raise ProtocolError(f"unknown message type {kind}")


def encode(kind: int, seq: int, time: float, payload: bytes = b"", *, flags: int = 0,
           n: int = 0, s: int = 0, m: int = 0) -> bytes:
    """A datagram: header, ``payload`` and the CRC-32 of both."""
    head = HEADER.pack(MAGIC, VERSION, kind, flags, seq & 0xFFFFFFFF, float(time),
                       len(payload), n, s, m)
    body = head + payload
    return body + CRC.pack(zlib.crc32(body))


def hello(period: float, n: int, s: int, m: int, time: float = 0.0) -> bytes:
    """The client's request for a session at ``period`` [s] for n joints, task sizes s, m."""
    return encode(HELLO, 0, time, _HELLO.pack(period), n=n, s=s, m=m)


def measurement(seq: int, t: float, q, dq, x, dx, *, applied_seq: int = NO_SEQ,
                late_count: int = 0, round_trip: float = math.nan, flags: int = 0) -> bytes:
    """A plant's sample ``seq`` at its time ``t`` [s]; ``late_count``: the periods of the
    session so far (before this sample) whose command did not come in time."""
    n, s, m = len(q), len(x), len(dx)
    payload = (_MEASUREMENT_HEAD.pack(applied_seq & 0xFFFFFFFF, late_count & 0xFFFFFFFF,
                                      round_trip)
               + np.concatenate([q, dq, x, dx]).astype("<f8").tobytes())
    return encode(MEASUREMENT, seq, t, payload, flags=flags, n=n, s=s, m=m)


def command(seq: int, u, time: float = 0.0, flags: int = 0) -> bytes:
    """The voltages ``u`` [V] answering measurement ``seq``."""
    u = np.asarray(u, dtype="<f8")
    return encode(COMMAND, seq, time, u.tobytes(), flags=flags, n=u.size)


def bye(time: float = 0.0, flags: int = 0) -> bytes:
    """The end of a session (either side); ``flags``: REFUSED for a refused HELLO."""
    return encode(BYE, 0, time, flags=flags)


def decode(data: bytes, n: int | None = None) -> Message:
    """The message in ``data``; :class:`ProtocolError` if it is not one (truncated, another
    version, a bad CRC, sizes that do not add up, non-finite numbers, another joint count
    than ``n``)."""
    if len(data) < HEADER.size + CRC.size:
        raise ProtocolError(f"{len(data)} bytes: shorter than a header and CRC")
    (magic, version, kind, flags, seq, time, length, nj, s, m) = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ProtocolError(f"magic {magic!r} is not {MAGIC!r}")
    if version != VERSION:
        raise ProtocolError(f"protocol version {version}, this end speaks {VERSION}")
    if kind not in TYPES:
        raise ProtocolError(f"unknown message type {kind}")
    if len(data) != HEADER.size + length + CRC.size:
        raise ProtocolError(f"{len(data)} bytes, the header announces "
                            f"{HEADER.size + length + CRC.size}")
    if length != payload_length(kind, nj, s, m):
        raise ProtocolError(f"a {TYPES[kind]} of n={nj}, s={s}, m={m} has "
                            f"{payload_length(kind, nj, s, m)} payload bytes, not {length}")
    (crc,) = CRC.unpack_from(data, len(data) - CRC.size)
    if zlib.crc32(memoryview(data)[:-CRC.size]) != crc:
        raise ProtocolError("CRC-32 mismatch (a damaged datagram)")
    if n is not None and kind in (MEASUREMENT, COMMAND) and nj != n:
        raise ProtocolError(f"{nj} joints, this end has {n}")
    if not math.isfinite(time):
        raise ProtocolError("the time is not finite")
    msg = Message(kind, seq, time, flags, nj, s, m)
    body = memoryview(data)[HEADER.size:HEADER.size + length]
    if kind == HELLO:
        (msg.period,) = _HELLO.unpack(body)
        if not (msg.period > 0 and math.isfinite(msg.period)):
            raise ProtocolError(f"the period {msg.period} s is not > 0 and finite")
    elif kind == MEASUREMENT:
        msg.applied_seq, msg.late_count, msg.round_trip = _MEASUREMENT_HEAD.unpack_from(body)
        values = np.frombuffer(body, dtype="<f8", offset=_MEASUREMENT_HEAD.size).astype(float)
        if not np.isfinite(values).all():
            raise ProtocolError("a measurement with non-finite values")
        msg.q, msg.dq = values[:nj], values[nj:2 * nj]
        msg.x, msg.dx = values[2 * nj:2 * nj + s], values[2 * nj + s:]
    elif kind == COMMAND:
        msg.u = np.frombuffer(body, dtype="<f8").astype(float)
        if not np.all(np.isfinite(msg.u)):
            raise ProtocolError("a command with non-finite voltages")
    return msg
