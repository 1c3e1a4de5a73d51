"""The batch decoder (protocol.batch) against the per-frame path (Deframer + codec.decode): on any
stream, valid or damaged, in any read sizes, the same messages in the same order, the same errors
and the same counters; and the common sample really takes the array path."""

from __future__ import annotations

import cbor2
import numpy as np
from capskin.protocol import Ack, Deframer, Hello, ProtocolError, Sample, decode, encode, frame
from capskin.protocol.batch import BatchDecoder, Other, SampleBlock
from capskin.protocol.framing import cobs_encode
from capskin.protocol.keys import MAX_FRAME, MAX_PAYLOAD
from hypothesis import given, settings
from hypothesis import strategies as st
from test_proto_codec import messages, samples
from test_proto_hostile import hostile_values

HEADS = {1: 0x18, 2: 0x19, 4: 0x1A, 8: 0x1B}
# each field's edge (seq, prox, flags 16 bits; raw, base 28; t_us 30; joints 64) and one past it
EDGES = [0xFFFF, 0x10000, 2**28 - 1, 2**28, 2**30 - 1, 2**30, 2**63 - 1, 2**63, 2**64 - 1, -1, -(2**63)]
EDGES += [-(2**63) - 1, -(2**64)]
values = st.one_of(hostile_values, st.sampled_from(EDGES))


def _outcome(payload: bytes) -> tuple:
    try:
        return (payload, "message", decode(payload))
    except ProtocolError as exc:
        return (payload, type(exc).__name__, str(exc))


def per_frame(chunks: list[bytes], max_frame: int) -> tuple[list[tuple], object]:
    d = Deframer(max_frame)
    return [_outcome(p) for c in chunks for p in d.feed(c)], d.stats


def batched(chunks: list[bytes], max_frame: int) -> tuple[list[tuple], object]:
    """The batch path's outcomes; the session's decoder (`reuse=True`: scratch kept from one feed
    to the next, each feed's blocks used before the next) gives the same ones."""
    got = []
    for reuse in (False, True):
        d = BatchDecoder(max_frame, reuse=reuse)
        out: list[tuple] = []
        for c in chunks:
            for item in d.feed(c):
                if isinstance(item, SampleBlock):
                    out.extend((item.payload(i), "message", item.sample(i)) for i in range(len(item)))
                else:
                    out.append(_outcome(item.payload))
        got.append((out, d.stats))
    assert got[1] == got[0]
    return got[0]


@st.composite
def hostile_samples(draw):
    """A sample map with one field replaced, dropped, added or duplicated; canonical or not."""
    m = cbor2.loads(encode(draw(samples(max_channels=5))))
    how = draw(st.sampled_from(["replace", "drop", "extra", "element", "duplicate", "trailing"]))
    key = draw(st.sampled_from(sorted(m)))
    if how == "replace":
        m[key] = draw(values)
    elif how == "drop":
        del m[key]
    elif how == "extra":
        m[draw(st.integers(9, 40))] = draw(values)
    elif how == "element" and isinstance(m[key], list) and m[key]:
        m[key][draw(st.integers(0, len(m[key]) - 1))] = draw(values)
    if how == "duplicate":  # a definite map head that counts one entry more, the key written twice
        body = b"".join(cbor2.dumps(k) + cbor2.dumps(v) for k, v in sorted(m.items()))
        extra = cbor2.dumps(key) + cbor2.dumps(m[key])
        return bytes([0xA0 + len(m) + 1]) + body + extra
    payload = cbor2.dumps(m, canonical=draw(st.booleans()))
    if how == "trailing":
        payload += draw(st.sampled_from([b"\x00", b"\x01", b"\xa0"]))
    return payload


@st.composite
def non_shortest_samples(draw):
    """A valid sample whose seq or t_us head is longer than needed (cbor2 reads it as the same value)."""
    s = draw(samples(max_channels=4))
    key = draw(st.sampled_from([2, 3]))
    value = s.seq if key == 2 else s.t_us
    size = draw(st.sampled_from([1, 2, 4, 8]))
    if value >= 1 << (8 * size):
        size = 8
    m = cbor2.loads(encode(s))
    head = bytes([HEADS[size]]) + value.to_bytes(size, "big")
    items = b"".join(cbor2.dumps(k) + (head if k == key else cbor2.dumps(v)) for k, v in sorted(m.items()))
    return bytes([0xA0 + len(m)]) + items


payloads = st.one_of(
    messages.map(encode),
    samples(max_channels=64).map(encode),
    hostile_samples(),
    non_shortest_samples(),
    st.binary(min_size=1, max_size=40),
).filter(lambda p: len(p) <= MAX_PAYLOAD)  # a 10**5000 bignum does not fit a frame


@st.composite
def wire_frame(draw):
    """One frame on the wire: intact, or damaged (a byte changed, cut short, junk, no delimiter)."""
    payload = draw(payloads)
    wire = bytearray(frame(payload))
    damage = draw(st.sampled_from(["none", "none", "none", "flip", "cut", "junk", "zeros"]))
    if damage == "flip":
        i = draw(st.integers(0, len(wire) - 1))
        wire[i] = draw(st.integers(0, 255))
    elif damage == "cut":
        wire = wire[: draw(st.integers(0, len(wire) - 1))]
    elif damage == "junk":
        wire = bytearray(draw(st.binary(max_size=300)))
    elif damage == "zeros":
        wire = b"\x00" * draw(st.integers(1, 3)) + wire
    return bytes(wire)


def _chunks(stream: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(stream) + 1) for c in cuts})
    bounds = [0, *points, len(stream)]
    return [stream[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


@settings(max_examples=400, deadline=None)
@given(
    st.lists(wire_frame(), max_size=25),
    st.lists(st.integers(0, 10**6), max_size=12),
    st.lists(st.integers(0, 10**6), max_size=12),
    st.sampled_from([MAX_FRAME, 300, 40]),
)
def test_batch_decode_equals_per_frame_decode(frames, cuts_a, cuts_b, max_frame):
    stream = b"".join(frames)
    want, want_stats = per_frame(_chunks(stream, cuts_a), max_frame)
    got, got_stats = batched(_chunks(stream, cuts_b), max_frame)
    assert got == want
    assert got_stats == want_stats


@settings(max_examples=100, deadline=None)
@given(st.lists(samples(max_channels=64), min_size=1, max_size=20))
def test_valid_samples_come_back_as_arrays_in_blocks_of_one_layout(batch):
    stream = b"".join(frame(encode(s)) for s in batch)
    items = BatchDecoder().feed(stream)
    assert all(isinstance(item, SampleBlock) for item in items)
    assert [item.sample(i) for item in items for i in range(len(item))] == batch
    layouts = [(len(s.raw), None if s.joints_urad is None else len(s.joints_urad)) for s in batch]
    runs = [layouts[0]] + [b for a, b in zip(layouts[:-1], layouts[1:], strict=True) if a != b]
    assert len(items) == len(runs)
    for item in items:
        assert item.raw.dtype == np.int64 and item.raw.shape == (len(item), item.base.shape[1])


def test_other_messages_and_damage_keep_their_place_in_the_stream():
    s = Sample(7, 70, (1, 2), (3, 4), (0, 0), (4, 4), None)
    hello = Hello("1", "b", 1, 2, (), 10_000, {}, 2060)
    stream = (
        frame(encode(s))
        + frame(encode(hello))
        + b"\x05\x01\x00"  # COBS block running past its end
        + frame(encode(s))
        + frame(encode(Ack(1, 16)))
        + b"\x00\x00"
    )
    d = BatchDecoder()
    items = d.feed(stream[:5]) + d.feed(stream[5:])
    kinds = [type(it).__name__ if isinstance(it, Other) else "block" for it in items]
    assert kinds == ["block", "Other", "block", "Other"]
    assert items[1].decode() == hello and items[3].decode() == Ack(1, 16)
    assert items[2].payload(0) == encode(s)
    assert (d.stats.ok, d.stats.bad_cobs, d.stats.bad_crc, d.stats.oversize) == (4, 1, 0, 0)


def test_a_frame_longer_than_max_frame_is_counted_once_across_reads():
    big = cobs_encode(bytes(range(1, 200)) * 3) + b"\x00"
    ok = frame(encode(Sample(1, 1, (5,), (5,), (0,), (4,), (-3,))))
    d = BatchDecoder(max_frame=100)
    items = [it for i in range(0, len(big), 30) for it in d.feed(big[i : i + 30])] + d.feed(ok)
    assert d.stats.oversize == 1 and d.stats.ok == 1
    assert items[0].joints_urad.tolist() == [[-3]]


@settings(max_examples=40, deadline=None)
@given(samples(max_channels=4), st.integers(0, 3))
def test_a_sample_field_at_or_past_its_edge_is_decoded_or_refused_as_decode_does(s, index):
    if not s.raw or s.joints_urad is None:  # every field present, so every edge lands somewhere
        s = Sample(s.seq, s.t_us, (1, 2), (3, 4), (5, 6), (7, 8), (1, 2))
    for key in range(2, 9):
        for edge in EDGES:
            m = cbor2.loads(encode(s))
            if isinstance(m[key], list):
                m[key][index % len(m[key])] = edge
            else:
                m[key] = edge
            stream = frame(cbor2.dumps(m, canonical=True))
            assert batched([stream], MAX_FRAME) == per_frame([stream], MAX_FRAME), (key, edge)


def test_the_kernel_parses_the_sample_layout_of_keys_toml():
    """The kernel has the sample's keys and limits built in: a change to the table must show here."""
    from capskin.protocol.keys import Key

    fields = [(attr, int(key), kind, required, top) for attr, key, kind, required, top in Sample.FIELDS]
    assert fields == [
        ("seq", 2, "u", True, 0xFFFF),
        ("t_us", 3, "u", True, (1 << 30) - 1),
        ("raw", 4, "U", True, (1 << 28) - 1),
        ("base", 5, "U", True, (1 << 28) - 1),
        ("prox", 6, "U", True, 0xFFFF),
        ("flags", 7, "U", True, 0xFFFF),
        ("joints_urad", 8, "I", False, None),
    ]
    assert (int(Key.V), int(Key.TYPE)) == (0, 1)
