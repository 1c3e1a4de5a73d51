"""Message codec (protocol/SPEC.md, layer 2-3): typed message <-> deterministic CBOR payload.

Envelope: key 0 = protocol major (a literal 1), key 1 = message type; the rest as in each class's
FIELDS. Unknown keys are ignored (extension point); another major version is refused by name.
What SPEC forbids is refused with ProtocolError: duplicate map keys, a key of the wrong major type
(`v` as 1.0 or true), an integer outside its field's range (any integer beyond CBOR's 64-bit
forms can only be a bignum tag). Error texts never format a huge value (`_show`).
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


U64_MAX = (1 << 64) - 1  # CBOR's largest unsigned head; beyond it only a bignum tag
I64_MIN = -(1 << 64)  # CBOR's most negative head (major 1, argument 2^64 - 1)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _show(value: Any) -> str:
    """A short, always-safe description of a received value (repr of a 5000-digit int raises)."""
    if _is_int(value):
        return str(value) if value.bit_length() <= 64 else f"an integer of {value.bit_length()} bits"
    if isinstance(value, (bool, float)) or value is None:
        return repr(value)
    if isinstance(value, (str, bytes)):
        return repr(value[:40]) + ("..." if len(value) > 40 else "")
    return f"a {type(value).__name__}"


def _uint(value: Any, largest: int | None, where: str) -> int:
    if not _is_int(value) or value < 0:
        raise ProtocolError(f"{where}: expected an unsigned integer, got {_show(value)}")
    top = U64_MAX if largest is None else largest
    if value > top:
        raise ProtocolError(f"{where}: {_show(value)} exceeds {top}")
    return value


def _int(value: Any, where: str) -> int:
    if not _is_int(value) or not I64_MIN <= value <= U64_MAX:
        raise ProtocolError(f"{where}: expected an integer of at most 64 bits, got {_show(value)}")
    return value


def _field(kind: str, value: Any, largest: int | None, where: str) -> Any:
    if kind == "u":
        return _uint(value, largest, where)
    if kind == "i":
        return _int(value, where)
    if kind == "s":
        if not isinstance(value, str):
            raise ProtocolError(f"{where}: expected text, got {_show(value)}")
        return value
    if kind == "d":
        if not isinstance(value, dict):
            raise ProtocolError(f"{where}: expected a map of unsigned integer keys to integers")
        for k, v in value.items():
            if not (_is_int(k) and 0 <= k <= U64_MAX and _is_int(v)):
                what = f"key {_show(k)}: {_show(v)}"
                raise ProtocolError(f"{where}: expected a map of unsigned integer keys to integers ({what})")
        return {k: _int(v, f"{where}[{k}]") for k, v in value.items()}
    if not isinstance(value, list):
        raise ProtocolError(f"{where}: expected an array, got {_show(value)}")
    if kind == "U":
        return tuple(_uint(v, largest, f"{where}[{i}]") for i, v in enumerate(value))
    if kind == "I":
        return tuple(_int(v, f"{where}[{i}]") for i, v in enumerate(value))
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
    except Exception as exc:  # noqa: BLE001 - cbor2's semantic tags raise what their parsers raise
        raise ProtocolError(f"not valid CBOR: {_safe_text(exc)}") from exc
    if fp.tell() != len(payload):
        raise ProtocolError(f"{len(payload) - fp.tell()} bytes after the CBOR message")
    return obj


def _safe_text(exc: BaseException) -> str:
    try:
        return str(exc)[:200]
    except Exception:  # noqa: BLE001 - an exception whose text cannot be made
        return type(exc).__name__


def _head(b: bytes, p: int) -> tuple[int, int, int]:
    """(major type, argument, end of head) of the CBOR item at b[p]; -1 argument = indefinite."""
    ib = b[p]
    ai = ib & 0x1F
    if ai < 24:
        return ib >> 5, ai, p + 1
    if ai < 28:
        size = 1 << (ai - 24)
        return ib >> 5, int.from_bytes(b[p + 1 : p + 1 + size], "big"), p + 1 + size
    return ib >> 5, -1, p + 1


def _skip(b: bytes, p: int, depth: int = 0) -> int:
    """End of the (already well-formed, cbor2 decoded it) item at b[p]; raises on a duplicate map key."""
    major, arg, p = _head(b, p)
    if depth > 16:
        raise ProtocolError("CBOR nested more than 16 deep")
    if arg < 0:
        raise ProtocolError("indefinite-length CBOR is not deterministic CBOR")
    if major in (2, 3):
        return p + arg
    if major == 4:
        for _ in range(arg):
            p = _skip(b, p, depth + 1)
        return p
    if major == 5:
        seen = set()
        for _ in range(arg):
            start = p
            p = _skip(b, p, depth + 1)
            key = cbor2.loads(bytes(b[start:p]))  # decoded: a non-shortest form is the same key
            if not isinstance(key, (int, str)):
                key = bytes(b[start:p])
            if key in seen:
                raise ProtocolError(f"duplicate map key {_show(key)}")
            seen.add(key)
            p = _skip(b, p, depth + 1)
        return p
    if major == 6:
        return _skip(b, p, depth + 1)
    return p  # 0, 1 and 7: the head is the item


def _map_len(b: bytes) -> int:
    """The entry count the top-level map head declares (-1: not a definite map)."""
    major, arg, _ = _head(b, 0)
    return arg if major == 5 else -1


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
        and (
            joints is None
            or (
                type(joints) is list
                and all(type(v) is int for v in joints)
                and (not joints or (min(joints) >= I64_MIN and max(joints) <= U64_MAX))
            )
        )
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
    data = bytes(payload)
    m = _loads(data)
    if not isinstance(m, dict):
        raise ProtocolError(f"message is {_show(m)}, not a CBOR map")
    if _map_len(data) != len(m):
        _skip(data, 0)  # names the duplicate key
        raise ProtocolError("duplicate map keys")
    version = m.get(int(Key.V))
    if version is None:
        raise VersionError(
            f"no protocol major version (key 0) in the envelope; this host speaks {PROTOCOL_MAJOR}"
        )
    if type(version) is not int or version != PROTOCOL_MAJOR:
        raise VersionError(
            f"protocol major version {_show(version)} not supported (this host speaks {PROTOCOL_MAJOR})"
        )
    type_id = m.get(int(Key.TYPE))
    cls = MESSAGE_CLASSES.get(type_id) if type(type_id) is int else None
    if cls is None:
        raise ProtocolError(f"unknown message type {_show(type_id)}")
    if type_id != MsgType.SAMPLE:
        _skip(data, 0)  # nested maps (channels, params): no duplicate keys; samples have none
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
