"""Serial framing (protocol/SPEC.md, layer 1): COBS with a 0x00 delimiter around payload + CRC-16/XMODEM.

Pure functions and a stream Deframer with counters; no I/O. The firmware side is firmware/wire.py.
"""

from __future__ import annotations

import binascii
from dataclasses import dataclass

from capskin.protocol.keys import MAX_FRAME, MAX_PAYLOAD

CRC_NAME = "CRC-16/XMODEM"  # poly 0x1021, init 0, no reflection, xorout 0, check("123456789") = 0x31C3


class FramingError(ValueError):
    """A frame could not be built or decoded; the message says why."""


def crc16_xmodem(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/XMODEM; binascii.crc_hqx with init 0 is exactly this catalogue CRC."""
    return binascii.crc_hqx(data, 0)


def cobs_encode(data: bytes | bytearray | memoryview) -> bytes:
    """COBS (Cheshire and Baker 1999) without the delimiter; a run of 254 at the very end adds no code."""
    out = bytearray()
    data = bytes(data)
    pos = 0
    n = len(data)
    while True:
        zero = data.find(0, pos, pos + 254)
        if zero == -1:
            chunk = data[pos : pos + 254]
            if len(chunk) == 254:
                out.append(0xFF)
                out += chunk
                pos += 254
                if pos == n:
                    return bytes(out)
                continue
            out.append(len(chunk) + 1)
            out += chunk
            return bytes(out)
        out.append(zero - pos + 1)
        out += data[pos:zero]
        pos = zero + 1


def cobs_decode(data: bytes | bytearray | memoryview) -> bytes:
    """Inverse of cobs_encode; raises FramingError on a zero byte or a block running past the end."""
    data = bytes(data)
    out = bytearray()
    pos = 0
    n = len(data)
    while pos < n:
        code = data[pos]
        if code == 0:
            raise FramingError("COBS: zero byte inside a frame")
        end = pos + code
        if end > n:
            raise FramingError("COBS: block runs past the end of the frame")
        block = data[pos + 1 : end]
        if 0 in block:
            raise FramingError("COBS: zero byte inside a frame")
        out += block
        pos = end
        if code != 0xFF and pos < n:
            out.append(0)
    return bytes(out)


def frame(payload: bytes | bytearray | memoryview) -> bytes:
    """One wire frame: COBS(payload + CRC big-endian) + 0x00."""
    if not 0 < len(payload) <= MAX_PAYLOAD:
        raise FramingError(f"payload of {len(payload)} bytes: must be 1..{MAX_PAYLOAD}")
    body = bytes(payload) + crc16_xmodem(payload).to_bytes(2, "big")
    return cobs_encode(body) + b"\x00"


def unframe(encoded: bytes | bytearray | memoryview) -> bytes:
    """The payload of one frame's encoded bytes (delimiter excluded); raises FramingError."""
    body = cobs_decode(encoded)
    if len(body) < 3:
        raise FramingError(f"frame of {len(body)} bytes is too short for payload and CRC")
    payload, crc = body[:-2], int.from_bytes(body[-2:], "big")
    if crc16_xmodem(payload) != crc:
        raise FramingError(
            f"{CRC_NAME} mismatch: frame says 0x{crc:04X}, payload gives 0x{crc16_xmodem(payload):04X}"
        )
    return payload


@dataclass
class DeframerStats:
    """Counters of a Deframer: intact frames and each kind of damage (frames skipped)."""

    ok: int = 0
    bad_crc: int = 0
    bad_cobs: int = 0
    oversize: int = 0
    bytes_in: int = 0

    @property
    def damaged(self) -> int:
        return self.bad_crc + self.bad_cobs + self.oversize


class Deframer:
    """Splits a byte stream at 0x00 into payloads of intact frames; counts and skips damaged ones.

    A damaged frame costs only itself: decoding resumes after the next delimiter. Memory is bounded
    by max_frame (bytes on the wire, delimiter included).
    """

    def __init__(self, max_frame: int = MAX_FRAME) -> None:
        self.max_frame = max_frame
        self.stats = DeframerStats()
        self._pending = bytearray()
        self._overflow = False

    def feed(self, data: bytes | bytearray | memoryview) -> list[bytes]:
        """Payloads of the frames completed by data, in order."""
        stats = self.stats
        stats.bytes_in += len(data)
        out: list[bytes] = []
        limit = self.max_frame - 1
        data = bytes(data)
        pos = 0
        while True:
            zero = data.find(0, pos)
            if zero == -1:
                if not self._overflow:
                    self._pending += data[pos:]
                    if len(self._pending) > limit:
                        self._pending.clear()
                        self._overflow = True
                return out
            if self._overflow:
                stats.oversize += 1
                self._overflow = False
                self._pending.clear()
                pos = zero + 1
                continue
            if self._pending:
                encoded = bytes(self._pending) + data[pos:zero]
                self._pending.clear()
            else:
                encoded = data[pos:zero]
            pos = zero + 1
            if not encoded:
                continue  # back-to-back delimiters: an empty frame, not damage
            if len(encoded) > limit:
                stats.oversize += 1
                continue
            try:
                body = cobs_decode(encoded)
            except FramingError:
                stats.bad_cobs += 1
                continue
            if len(body) < 3 or crc16_xmodem(body[:-2]) != int.from_bytes(body[-2:], "big"):
                stats.bad_crc += 1
                continue
            stats.ok += 1
            out.append(body[:-2])
