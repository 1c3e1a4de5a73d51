"""The attachment rmw_zenoh puts on every message (pure).

rmw_zenoh (zenoh 1.x, `attachment_helpers.cpp`) writes with Zenoh's serializer, in order: the
string "sequence_number", an int64; "source_timestamp", an int64 (ns); "source_gid", a 16-byte
buffer (strings and buffers length-prefixed, LEB128). Its subscriptions read the sequence number
and the publisher's gid from it, so capskin's ROS 2 messages carry one in the rmw_zenoh layout.
"""

from __future__ import annotations

import hashlib

from zenoh.ext import Int64, z_serialize

GID_SIZE = 16  # RMW_GID_STORAGE_SIZE


def gid_for(session_id: str, key: str) -> bytes:
    """A stable 16-byte publisher id from the session's id and the key it publishes on."""
    return hashlib.blake2b(f"{session_id}/{key}".encode(), digest_size=GID_SIZE).digest()


def encode(sequence_number: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    if len(gid) != GID_SIZE:
        raise ValueError(f"gid has {len(gid)} bytes, rmw_zenoh's has {GID_SIZE}")
    items = (
        "sequence_number",
        Int64(sequence_number),
        "source_timestamp",
        Int64(source_timestamp_ns),
        "source_gid",
        bytes(gid),
    )
    return z_serialize(items).to_bytes()


def decode(data: bytes) -> tuple[int, int, bytes] | None:
    """(sequence number, source timestamp ns, gid), or None when it is not rmw_zenoh's layout.

    Parsed here in Python (LEB128 lengths, int64 little-endian): Zenoh's own deserializer aborts
    the process on some malformed input instead of raising."""
    pos = 0
    out: list[object] = []
    for kind in ("str", "i64", "str", "i64", "str", "buf"):
        if kind == "i64":
            if pos + 8 > len(data):
                return None
            out.append(int.from_bytes(data[pos : pos + 8], "little", signed=True))
            pos += 8
            continue
        n, shift = 0, 0
        while True:
            if pos >= len(data) or shift > 63:
                return None
            b = data[pos]
            pos += 1
            n |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                break
        if pos + n > len(data):
            return None
        chunk = bytes(data[pos : pos + n])
        pos += n
        if kind == "str":
            try:
                out.append(chunk.decode("utf-8"))
            except UnicodeDecodeError:
                return None
        else:
            out.append(chunk)
    k1, seq, k2, ts, k3, gid = out
    if pos != len(data) or (k1, k2, k3) != ("sequence_number", "source_timestamp", "source_gid"):
        return None
    if not isinstance(gid, bytes) or len(gid) != GID_SIZE:
        return None
    return int(seq), int(ts), gid  # type: ignore[arg-type]
