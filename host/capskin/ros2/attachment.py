"""The attachment rmw_zenoh puts on every message (pure).

rmw_zenoh (zenoh 1.x, `attachment_helpers.cpp`) writes with Zenoh's serializer, in order: the
string "sequence_number", an int64; "source_timestamp", an int64 (ns); "source_gid", a 16-byte
buffer (strings and buffers length-prefixed, LEB128). Its subscriptions read the sequence number
and the publisher's gid from it, so capskin's ROS 2 messages carry one in the rmw_zenoh layout.
"""

from __future__ import annotations

import hashlib

from zenoh import ZBytes
from zenoh.ext import Int64, ZDeserializeError, z_deserialize, z_serialize

GID_SIZE = 16  # RMW_GID_STORAGE_SIZE
_LAYOUT = tuple[str, Int64, str, Int64, str, bytes]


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
    """(sequence number, source timestamp ns, gid), or None when it is not rmw_zenoh's layout."""
    try:
        k1, seq, k2, ts, k3, gid = z_deserialize(_LAYOUT, ZBytes(data))
    except (ZDeserializeError, ValueError, TypeError):
        return None
    if (k1, k2, k3) != ("sequence_number", "source_timestamp", "source_gid") or len(gid) != GID_SIZE:
        return None
    return int(seq), int(ts), bytes(gid)
