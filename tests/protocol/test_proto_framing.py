"""Framing: the CRC's catalogue check value, COBS boundaries, and damaged streams (hypothesis) on the
host Deframer and the firmware Deframer alike."""

from __future__ import annotations

import random

import pytest
from capskin.protocol import Deframer, FramingError, frame, unframe
from capskin.protocol.framing import cobs_decode, cobs_encode, crc16_xmodem
from capskin.protocol.keys import MAX_FRAME, MAX_PAYLOAD
from hypothesis import given, settings
from hypothesis import strategies as st
from proto_util import fw_wire


def test_crc_is_crc16_xmodem():
    assert crc16_xmodem(b"123456789") == 0x31C3
    assert fw_wire().crc16(b"123456789", 9) == 0x31C3


@pytest.mark.parametrize("n", [0, 1, 253, 254, 255, 507, 508, 509])
def test_cobs_boundaries(n):
    for data in (bytes([1]) * n, bytes(n), bytes((i % 255) + 1 for i in range(n))):
        enc = cobs_encode(data)
        assert 0 not in enc
        assert len(enc) <= n + n // 254 + 1
        assert cobs_decode(enc) == data
    assert cobs_encode(b"\x01" * 254) == b"\xff" + b"\x01" * 254  # no trailing code after a full block


def test_cobs_decode_errors():
    with pytest.raises(FramingError, match="past the end"):
        cobs_decode(b"\x05\x01")
    with pytest.raises(FramingError, match="zero"):
        cobs_decode(b"\x03\x00\x01")


def test_frame_limits():
    with pytest.raises(FramingError, match="payload of 0 bytes"):
        frame(b"")
    with pytest.raises(FramingError, match=f"1..{MAX_PAYLOAD}"):
        frame(b"\x01" * (MAX_PAYLOAD + 1))
    assert len(frame(b"\x01" * MAX_PAYLOAD)) == MAX_FRAME  # the worst case fits exactly
    assert Deframer().feed(frame(b"\x01" * MAX_PAYLOAD)) == [b"\x01" * MAX_PAYLOAD]


@given(st.binary(max_size=600))
def test_cobs_round_trip(data):
    enc = cobs_encode(data)
    assert 0 not in enc
    assert cobs_decode(enc) == data


@given(st.binary(min_size=1, max_size=600))
def test_firmware_frame_equals_host_frame(payload):
    w = fw_wire()
    out = bytearray(w._cobs_max(len(payload) + 2))
    n = w._frame(payload, len(payload), out)
    assert bytes(out[:n]) == frame(payload)
    assert unframe(frame(payload)[:-1]) == payload


payloads = st.lists(st.binary(min_size=1, max_size=300), min_size=1, max_size=8)
damage = st.lists(
    st.tuples(
        st.sampled_from(["flip", "truncate", "insert", "drop_delim", "zero"]),
        st.integers(0, 10_000),
        st.binary(min_size=1, max_size=20),
    ),
    max_size=4,
)


def damaged_stream(frames: list[bytes], hits: dict[int, tuple[str, int, bytes]]) -> tuple[bytes, list[bool]]:
    """Apply at most one damage per frame; return the stream and which frames are intact."""
    segs = []
    for i, f in enumerate(frames):
        if i not in hits:
            segs.append(f)
            continue
        kind, pos, junk = hits[i]
        pos %= len(f)
        b = bytearray(f)
        if kind == "flip":
            b[pos] ^= junk[0] or 0x01
        elif kind == "truncate":
            b = b[: pos % (len(f) - 1)] + b"\x00"
        elif kind == "insert":
            b[pos:pos] = junk
        elif kind == "drop_delim":
            b = b[:-1]
        else:
            b[pos:pos] = b"\x00"
        segs.append(bytes(b))
    intact = []
    for i in range(len(frames)):
        ok = i not in hits and (i == 0 or segs[i - 1].endswith(b"\x00"))
        intact.append(ok)
    return b"".join(segs), intact


def is_subsequence(needles: list[bytes], hay: list[bytes]) -> bool:
    it = iter(hay)
    return all(any(n == h for h in it) for n in needles)


@settings(max_examples=150, deadline=None)
@given(payloads, damage, st.integers(1, 64))
def test_damaged_stream_host_and_firmware(data, hits_list, chunk):
    frames = [frame(p) for p in data]
    hits = {h[1] % len(frames): h for h in hits_list}
    stream, intact = damaged_stream(frames, hits)
    want = [p for p, ok in zip(data, intact, strict=True) if ok]

    host = Deframer()
    got = []
    for i in range(0, len(stream), chunk):  # arbitrary read sizes
        got += host.feed(stream[i : i + chunk])
    assert is_subsequence(want, got)
    for p in got:  # what comes out passed its CRC: re-framing it gives a frame that was on the wire
        assert frame(p)[:-1] in stream
    assert host.stats.ok == len(got)

    fw = fw_wire().Deframer(MAX_FRAME)
    fw_got = []
    for i in range(0, len(stream), chunk):
        piece = stream[i : i + chunk]
        fw_got += [bytes(p) for p in fw.feed(piece, len(piece))]
    assert fw_got == got
    assert (fw.bad_crc, fw.bad_cobs, fw.oversize) == (
        host.stats.bad_crc,
        host.stats.bad_cobs,
        host.stats.oversize,
    )


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=3000))
def test_garbage_never_crashes(junk):
    host = Deframer()
    got = host.feed(junk)
    assert all(len(p) >= 1 for p in got)
    assert host.stats.ok == len(got)
    fw = fw_wire().Deframer(MAX_FRAME)
    assert [bytes(p) for p in fw.feed(junk, len(junk))] == got
    assert (fw.bad_crc, fw.bad_cobs, fw.oversize) == (
        host.stats.bad_crc,
        host.stats.bad_cobs,
        host.stats.oversize,
    )


def test_oversize_is_skipped_and_the_next_frame_recovered():
    big = b"\x01" * (MAX_FRAME + 10)  # no delimiter for longer than any frame
    good = frame(b"\xa1\x00\x01")
    host = Deframer()
    assert host.feed(big[:1000]) == []
    assert host.feed(big[1000:] + b"\x00" + good) == [b"\xa1\x00\x01"]
    assert host.stats.oversize == 1
    assert len(host._pending) == 0


def test_firmware_deframer_matches_host_on_micropython(micropython):
    """The same damaged streams through firmware/wire.py on real MicroPython give the host's result."""
    rng = random.Random(3)
    cases = []
    for _ in range(40):
        data = [
            bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
            for _ in range(rng.randrange(1, 6))
        ]
        hits = {
            rng.randrange(len(data)): (
                rng.choice(["flip", "truncate", "insert", "drop_delim", "zero"]),
                rng.randrange(1000),
                bytes([rng.randrange(256)]) * 3,
            )
        }
        stream, _ = damaged_stream([frame(p) for p in data], hits)
        host = Deframer()
        got = host.feed(stream)
        s = host.stats
        cases.append((stream.hex(), [p.hex() for p in got], [s.bad_crc, s.bad_cobs, s.oversize]))
    code = (
        "import wire, binascii\n"
        f"cases = {cases!r}\n"
        "for stream, want, counts in cases:\n"
        "    b = binascii.unhexlify(stream)\n"
        f"    d = wire.Deframer({MAX_FRAME})\n"
        "    got = [binascii.hexlify(bytes(p)).decode() for p in d.feed(b, len(b))]\n"
        "    assert got == want, (got, want)\n"
        "    assert [d.bad_crc, d.bad_cobs, d.oversize] == counts, counts\n"
        "print('cases', len(cases))\n"
    )
    assert micropython.run(code, timeout=120).text.strip() == "cases 40"


def test_spec_worked_example():
    """The hand-derived frame in SPEC.md: nothing here comes from the encoder under test."""
    from capskin.protocol import Ping, encode_frame

    want = bytes.fromhex("02a308010113020 1ad1800".replace(" ", ""))
    assert encode_frame(Ping(1)) == want
    assert fw_wire().encode_frame(19, {2: 1}) == want
