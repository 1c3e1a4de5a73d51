"""Codec: arbitrary valid messages round-trip (hypothesis) on the host, and firmware/wire.py encodes
and decodes them to the same bytes; envelope rules (version, unknown keys)."""

from __future__ import annotations

import cbor2
import pytest
from capskin.protocol import (
    Ack,
    ChannelConfig,
    Fault,
    Hello,
    Joints,
    Nack,
    Ping,
    ProtocolError,
    Recalibrate,
    ReferenceUpdate,
    RequestHello,
    Sample,
    SetMotionMode,
    SetParams,
    Stop,
    VersionError,
    decode,
    encode,
    encode_frame,
)
from hypothesis import example, given, settings
from hypothesis import strategies as st
from proto_util import cddl_for, cddl_rule, fw_wire

u = st.integers(0, 2**31)
u16 = st.integers(0, 0xFFFF)
t_us = st.integers(0, 2**30 - 1)
count = st.integers(0, 2**28 - 1)
urad = st.integers(-(2**30) + 1, 2**30 - 1)
text = st.text(max_size=12)
params = st.dictionaries(st.integers(0, 40), st.integers(-(2**31), 2**31), max_size=10)


@st.composite
def samples(draw, max_channels=16):
    n = draw(st.integers(0, max_channels))
    arr = lambda elem: st.lists(elem, min_size=n, max_size=n).map(tuple)  # noqa: E731
    joints = draw(st.none() | st.lists(urad, min_size=1, max_size=8).map(tuple))  # a packer has 0 or n joints
    return Sample(
        draw(u16), draw(t_us), draw(arr(count)), draw(arr(count)), draw(arr(u16)), draw(arr(u16)), joints
    )


channels = st.builds(ChannelConfig, text, u, u, u, st.sampled_from([1, 2])).map(lambda c: c)
messages = st.one_of(
    st.builds(
        Hello,
        text,
        text,
        u16,
        u16,
        st.lists(channels, max_size=4).map(tuple),
        u,
        params,
        u,
        u,
        st.none() | u,
    ),
    samples(),
    st.builds(ReferenceUpdate, u, count, count, u, t_us),
    st.builds(Fault, u, u, st.none() | text, st.none() | u),
    st.builds(Joints, t_us, st.lists(urad, max_size=8).map(tuple), u),
    st.builds(Ack, u16, u, st.none() | t_us),
    st.builds(Nack, u16, u, u, st.none() | text),
    st.builds(SetParams, u16, params),
    st.builds(SetMotionMode, u16, u),
    st.builds(Recalibrate, u16, st.none() | u),
    st.builds(Ping, u16),
    st.builds(RequestHello, u16),
    st.builds(Stop, u16),
)


@settings(max_examples=300, deadline=None)
@given(messages)
def test_round_trip(msg):
    payload = encode(msg)
    assert decode(payload) == msg
    assert encode(decode(payload)) == payload
    assert payload == cbor2.dumps(cbor2.loads(payload), canonical=True)  # deterministic CBOR


@settings(max_examples=150, deadline=None)
@given(messages)
def test_cddl_accepts_every_encoded_message(msg):
    cddl_for(cddl_rule(type(msg).TYPE.name.lower())).validate_cbor(encode(msg))


@settings(max_examples=200, deadline=None)
@given(messages)
def test_firmware_codec_matches_host(msg):
    w = fw_wire()
    payload = encode(msg)
    msg_type, body = w.decode_message(payload)
    assert msg_type == type(msg).TYPE
    assert w.encode_frame(msg_type, body) == encode_frame(msg)


@settings(max_examples=200, deadline=None)
@given(samples(max_channels=64))
def test_firmware_packer_matches_host(sample):
    packer = fw_wire().SamplePacker(len(sample.raw), len(sample.joints_urad or ()))
    mv = packer.pack(
        sample.seq, sample.t_us, sample.raw, sample.base, sample.prox, sample.flags, sample.joints_urad
    )
    assert bytes(mv) == encode_frame(sample)


def test_packer_wraps_seq_and_time_and_rejects_out_of_range():
    w = fw_wire()
    packer = w.SamplePacker(1)
    got = bytes(packer.pack(0x10005, (1 << 30) + 7, [1], [2], [3], [4]))
    assert got == encode_frame(Sample(5, 7, (1,), (2,), (3,), (4,)))
    with pytest.raises(ValueError, match="out of range"):
        packer.pack(0, 0, [-1], [0], [0], [0])
    with pytest.raises(ValueError, match="out of range"):
        packer.pack(0, 0, [0], [0], [0x10000], [0])
    with pytest.raises(ValueError, match="joints missing"):
        w.SamplePacker(1, 2).pack(0, 0, [0], [0], [0], [0])


def test_unknown_keys_are_ignored():
    m = cbor2.loads(encode(Ping(3))) | {99: [1, 2], 1000: {"x": 1.5}}
    assert decode(cbor2.dumps(m, canonical=True)) == Ping(3)
    assert fw_wire().decode_message(cbor2.dumps(m, canonical=True)) == (19, {2: 3})


@pytest.mark.parametrize("version", [0, 2, 255])
def test_other_major_versions_are_refused_by_name(version):
    payload = cbor2.dumps({0: version, 1: 19, 2: 1})
    with pytest.raises(VersionError, match=f"version {version} not supported \\(this host speaks 1\\)"):
        decode(payload)
    with pytest.raises(ValueError, match=f"version {version} not supported \\(this firmware speaks 1\\)"):
        fw_wire().decode_message(payload)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
@example(bytes.fromhex("a1a000"))  # a map as a map key: once a TypeError in the firmware decoder
def test_decoders_fail_cleanly_on_any_bytes(data):
    try:
        decode(data)
    except ProtocolError:
        pass
    try:
        fw_wire().decode_message(data)
    except (ValueError, UnicodeError):
        pass


def test_payload_size_limit():
    with pytest.raises(ProtocolError, match="max_payload"):
        encode(Fault(1, 1, detail="x" * 3000))
