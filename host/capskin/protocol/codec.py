"""Message codec (protocol/SPEC.md, layer 2-3): typed message <-> deterministic CBOR payload.

Envelope: key 0 = protocol major (a literal 1), key 1 = message type; the rest as in each class's
FIELDS. Unknown keys are ignored (extension point); another major version is refused by name.
"""

from __future__ import annotations

import io
from typing import Any

import cbor2

from capskin.protocol.framing import frame
from capskin.protocol.keys import MAX_PAYLOAD, PROTOCOL_MAJOR, Key, MsgType
from capskin.protocol.messages import MESSAGE_CLASSES, ChannelConfig, Field, Message, Sample


class ProtocolError(ValueError):
    """A payload is not a valid v1 message; the text names the problem."""


class VersionError(ProtocolError):
    """The payload speaks another protocol major version."""


def _wire_value(kind: str, value: Any) -> Any:
    if kind == "C":
        return [_wire_map(ch, ChannelConfig.FIELDS) for ch in value]
    if kind in "UI":
        return list(value)
    if kind == "d":
        return {int(k): int(v) for k, v in value.items()}
    return value


def _wire_map(obj: Any, fields: tuple[Field, ...]) -> dict[int, Any]:
    out: dict[int, Any] = {}
    for attr, key, kind, _required, _max in fields:
        value = getattr(obj, attr)
        if value is not None:
            out[int(key)] = _wire_value(kind, value)
    return out


def encode(msg: Message) -> bytes:
    """Deterministic CBOR (RFC 8949 s4.2.1) payload of msg, envelope included."""
    body = _wire_map(msg, type(msg).FIELDS)
    body[Key.V] = PROTOCOL_MAJOR
    body[Key.TYPE] = int(type(msg).TYPE)
    payload = cbor2.dumps({int(k): v for k, v in body.items()}, canonical=True)
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError(f"{type(msg).__name__} is {len(payload)} bytes, max_payload is {MAX_PAYLOAD}")
    return payload


def encode_frame(msg: Message) -> bytes:
    """encode() then framing.frame(): the bytes to write to the link."""
    return frame(encode(msg))


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _uint(value: Any, largest: int | None, where: str) -> int:
    if not _is_int(value) or value < 0:
        raise ProtocolError(f"{where}: expected an unsigned integer, got {value!r}")
    if largest is not None and value > largest:
        raise ProtocolError(f"{where}: {value} exceeds {largest}")
    return value


def _field(kind: str, value: Any, largest: int | None, where: str) -> Any:
    if kind == "u":
        return _uint(value, largest, where)
    if kind == "i":
        if not _is_int(value):
            raise ProtocolError(f"{where}: expected an integer, got {value!r}")
        return value
    if kind == "s":
        if not isinstance(value, str):
            raise ProtocolError(f"{where}: expected text, got {value!r}")
        return value
    if kind == "d":
        if not isinstance(value, dict) or not all(
            _is_int(k) and k >= 0 and _is_int(v) for k, v in value.items()
        ):
            raise ProtocolError(f"{where}: expected a map of unsigned integer keys to integers")
        return dict(value)
    if not isinstance(value, list):
        raise ProtocolError(f"{where}: expected an array, got {value!r}")
    if kind == "U":
        return tuple(_uint(v, largest, f"{where}[{i}]") for i, v in enumerate(value))
    if kind == "I":
        if not all(_is_int(v) for v in value):
            raise ProtocolError(f"{where}: expected an array of integers")
        return tuple(value)
    return tuple(_from_map(ChannelConfig, v, f"{where}[{i}]") for i, v in enumerate(value))


def _from_map(cls: type, m: Any, where: str) -> Any:
    if not isinstance(m, dict):
        raise ProtocolError(f"{where}: expected a map")
    kwargs = {}
    for attr, key, kind, required, largest in cls.FIELDS:
        if int(key) in m:
            kwargs[attr] = _field(kind, m[int(key)], largest, f"{where} {attr} (key {int(key)})")
        elif required:
            raise ProtocolError(f"{where}: {attr} (key {int(key)}) missing")
    return cls(**kwargs)


def _loads(payload: bytes) -> Any:
    fp = io.BytesIO(payload)
    try:
        obj = cbor2.CBORDecoder(fp).decode()
    except (cbor2.CBORError, ValueError, TypeError, RecursionError) as exc:
        raise ProtocolError(f"not valid CBOR: {exc}") from exc
    if fp.tell() != len(payload):
        raise ProtocolError(f"{len(payload) - fp.tell()} bytes after the CBOR message")
    return obj


_RAW_MAX = (1 << 28) - 1


def _ints_in(values: Any, largest: int) -> bool:
    return (
        type(values) is list
        and all(type(v) is int for v in values)
        and (not values or (min(values) >= 0 and max(values) <= largest))
    )


def _fast_sample(m: dict) -> Sample | None:
    """The common sample, checked in bulk (the per-field path is ~10x slower); None = take that path."""
    try:
        seq, t_us, raw, base, prox, flags = m[2], m[3], m[4], m[5], m[6], m[7]
    except KeyError:
        return None
    joints = m.get(8)
    n = len(raw) if type(raw) is list else -1
    if not (
        type(seq) is int
        and 0 <= seq <= 0xFFFF
        and type(t_us) is int
        and 0 <= t_us < (1 << 30)
        and _ints_in(raw, _RAW_MAX)
        and _ints_in(base, _RAW_MAX)
        and _ints_in(prox, 0xFFFF)
        and _ints_in(flags, 0xFFFF)
        and len(base) == len(prox) == len(flags) == n
        and (joints is None or (type(joints) is list and all(type(v) is int for v in joints)))
    ):
        return None
    return Sample(
        seq,
        t_us,
        tuple(raw),
        tuple(base),
        tuple(prox),
        tuple(flags),
        None if joints is None else tuple(joints),
    )


def decode(payload: bytes | bytearray | memoryview) -> Message:
    """The typed message of one payload; raises ProtocolError (VersionError) naming the problem."""
    m = _loads(bytes(payload))
    if not isinstance(m, dict):
        raise ProtocolError(f"message is a {type(m).__name__}, not a CBOR map")
    version = m.get(int(Key.V))
    if version is None:
        raise VersionError(
            f"no protocol major version (key 0) in the envelope; this host speaks {PROTOCOL_MAJOR}"
        )
    if version != PROTOCOL_MAJOR:
        raise VersionError(
            f"protocol major version {version!r} not supported (this host speaks {PROTOCOL_MAJOR})"
        )
    type_id = m.get(int(Key.TYPE))
    cls = MESSAGE_CLASSES.get(type_id) if _is_int(type_id) else None
    if cls is None:
        raise ProtocolError(f"unknown message type {type_id!r}")
    if type_id == MsgType.SAMPLE:
        fast = _fast_sample(m)
        if fast is not None:
            return fast
    msg = _from_map(cls, m, MsgType(type_id).name.lower())
    if type_id == MsgType.SAMPLE:
        n = len(msg.raw)
        if not (len(msg.base) == len(msg.prox) == len(msg.flags) == n):
            raise ProtocolError(
                f"sample: per-channel arrays differ in length (raw {n}, base {len(msg.base)}, "
                f"prox {len(msg.prox)}, flags {len(msg.flags)})"
            )
    return msg
