"""Hostile payloads with a valid frame: what SPEC forbids (duplicate keys, wrong major types,
integers out of range, bignums) is refused by both decoders with their error type, never anything else,
and an error text never formats a huge number."""

from __future__ import annotations

import cbor2
import pytest
from capskin.protocol import Ping, ProtocolError, Sample, Stop, VersionError, decode, encode
from hypothesis import given, settings
from hypothesis import strategies as st
from proto_util import fw_wire
from test_proto_codec import messages

HUGE = 10**5000  # formatting this with str() raises (Python's 4300-digit limit)
hostile_values = st.one_of(
    st.integers(-(2**70), 2**70),
    st.sampled_from([HUGE, -HUGE, 2**64, -(2**64) - 1, 1.0, 0.0, float("nan"), True, False, None]),
    st.text(max_size=5),
    st.binary(max_size=5),
    st.lists(st.integers(-(2**66), 2**66), max_size=3),
    st.dictionaries(st.integers(0, 30), st.integers(-(2**66), 2**66), max_size=3),
)


def _check_host(payload: bytes) -> None:
    try:
        decode(payload)
    except ProtocolError as exc:
        assert len(str(exc)) < 400


def _check_fw(payload: bytes) -> None:
    try:
        fw_wire().decode_message(payload)
    except (ValueError, UnicodeError) as exc:
        assert len(str(exc)) < 400


@settings(max_examples=400, deadline=None)
@given(messages, st.data())
def test_any_field_replaced_by_a_hostile_value_is_refused_or_in_range(msg, data):
    m = cbor2.loads(encode(msg))
    key = data.draw(st.sampled_from(sorted(m)), label="key")
    m[key] = data.draw(hostile_values, label="value")
    payload = cbor2.dumps(m)
    _check_host(payload)
    _check_fw(payload)
    try:
        out = decode(payload)
    except ProtocolError:
        return
    for value in vars(out).values():  # what passes is within CBOR's 64-bit integer range
        items = value if isinstance(value, tuple) else (value,)
        for v in items:
            if isinstance(v, int):
                assert -(2**64) <= v < 2**64


def test_a_bignum_in_a_sample_is_refused_with_a_short_text():
    m = cbor2.loads(encode(Sample(1, 2, (3,), (4,), (5,), (6,))))
    for key in (2, 3, 4, 8):
        bad = dict(m)
        bad[key] = HUGE if key in (2, 3) else [HUGE]
        with pytest.raises(ProtocolError) as err:
            decode(cbor2.dumps(bad))
        assert len(str(err.value)) < 200


def _dup_map(pairs: list[tuple[int, int]]) -> bytes:
    """A CBOR map written by hand, so a key may repeat (cbor2 cannot encode that)."""
    return bytes([0xA0 | len(pairs)]) + b"".join(cbor2.dumps(k) + cbor2.dumps(v) for k, v in pairs)


def test_duplicate_map_keys_are_refused_by_both_decoders():
    ping_then_stop = _dup_map([(0, 1), (1, int(Ping.TYPE)), (1, int(Stop.TYPE)), (2, 7)])
    with pytest.raises(ProtocolError, match="duplicate"):
        decode(ping_then_stop)
    with pytest.raises(ValueError, match="duplicate"):
        fw_wire().decode_message(ping_then_stop)
    head = _dup_map([(0, 1), (1, 16), (2, 3)])  # set_params seq 3 ...
    params_dup = bytes([0xA4]) + head[1:] + cbor2.dumps(23) + _dup_map([(1, 5), (1, 6)])  # ... {1: 5, 1: 6}
    assert decode(bytes([0xA4]) + head[1:] + cbor2.dumps(23) + _dup_map([(1, 5), (2, 6)]))  # the sound twin
    with pytest.raises(ProtocolError, match="duplicate map key 1"):
        decode(params_dup)
    with pytest.raises(ValueError, match="duplicate"):
        fw_wire().decode_message(params_dup)


@pytest.mark.parametrize("version", [1.0, True])
def test_version_must_be_the_integer_literal(version):
    m = cbor2.loads(encode(Ping(1)))
    m[0] = version
    payload = cbor2.dumps(m)
    with pytest.raises(VersionError):
        decode(payload)
    with pytest.raises(ValueError, match="not supported"):
        fw_wire().decode_message(payload)


@pytest.mark.parametrize("type_id", [16.0, True, [19], {1: 2}])
def test_message_type_must_be_an_integer(type_id):
    m = cbor2.loads(encode(Ping(1)))
    m[1] = type_id
    payload = cbor2.dumps(m)
    with pytest.raises(ProtocolError, match="unknown message type"):
        decode(payload)
    with pytest.raises(ValueError, match="unknown message type"):
        fw_wire().decode_message(payload)
