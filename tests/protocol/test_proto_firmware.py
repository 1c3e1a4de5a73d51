"""firmware/wire.py on real MicroPython: the sample path and the per-byte receive path allocate
nothing (heap locked), and packed frames equal the host encoder's bytes."""

from __future__ import annotations

import random

import cbor2
from capskin.protocol import Sample, encode_frame, frame
from capskin.protocol.keys import MAX_FRAME

HEAP_LOCKED = r"""
import micropython, gc, binascii
from array import array
import wire

def pack_many(packer, n_frames, raw, base, prox, flags, joints):
    total = 0
    micropython.heap_lock()
    try:
        for i in range(n_frames):
            raw[i & 3] = (raw[i & 3] + 7919) & 0x0FFFFFFF  # values and lengths change frame to frame
            prox[0] = i % 1001
            mv = packer.pack(i, i * 10000, raw, base, prox, flags, joints)
            total += len(mv)
    finally:
        micropython.heap_unlock()
    return total

def feed_locked(deframer, gen):
    micropython.heap_lock()
    try:
        for p in gen:
            pass
    finally:
        micropython.heap_unlock()

for n_ch, n_j in ((4, 0), (16, 0), (4, 6)):
    packer = wire.SamplePacker(n_ch, n_j)
    raw = array("i", [38391010 + k for k in range(n_ch)])
    base = array("i", [38391000] * n_ch)
    prox = array("i", [0] * n_ch)
    flags = array("i", [4] * n_ch)
    joints = array("i", [-1570796 + k for k in range(n_j)]) if n_j else None
    gc.collect()
    print("packed", n_ch, n_j, pack_many(packer, 1000, raw, base, prox, flags, joints))

# receive path: 4000 bytes of damaged frames and garbage through a locked heap
bad = bytearray(binascii.unhexlify(BAD_HEX))
d = wire.Deframer(256)
gen = d.feed(bad, len(bad))
feed_locked(d, gen)
print("rx", d.ok, d.bad_crc, d.bad_cobs, d.oversize)
"""


def _bad_stream() -> bytes:
    """COBS errors, oversize runs and CRC failures, 8 times over (about 4 kB)."""
    wrong_crc = bytearray(frame(bytes(range(1, 200))))
    wrong_crc[3] ^= 0x40
    return (b"\x05\x11\x22\x00" + b"\x01" * 300 + b"\x00" + bytes(wrong_crc)) * 8


def test_sample_path_and_receive_path_do_not_allocate(micropython):
    code = HEAP_LOCKED.replace("BAD_HEX", repr(_bad_stream().hex()))
    lines = micropython.run(code, timeout=120).text.split("\n")
    assert [ln.split()[:3] for ln in lines if ln.startswith("packed")] == [
        ["packed", "4", "0"],
        ["packed", "16", "0"],
        ["packed", "4", "6"],
    ]
    assert all(int(ln.split()[3]) > 1000 * 30 for ln in lines if ln.startswith("packed"))
    rx = next(ln for ln in lines if ln.startswith("rx")).split()
    assert rx == ["rx", "0", "8", "8", "8"]  # ok, bad_crc, bad_cobs, oversize (max_frame 256)


def test_packer_bytes_equal_host_on_micropython(micropython):
    rng = random.Random(7)
    cases = []
    for _ in range(60):
        n = rng.choice([1, 4, 8, 30])
        nj = rng.choice([0, 0, 6])
        s = Sample(
            rng.randrange(1 << 16),
            rng.randrange(1 << 30),
            tuple(rng.choice([0, 23, 24, 255, 256, 65535, 65536, (1 << 28) - 1]) for _ in range(n)),
            tuple(rng.randrange(1 << 28) for _ in range(n)),
            tuple(rng.randrange(1001) for _ in range(n)),
            tuple(rng.randrange(512) for _ in range(n)),
            tuple(rng.randrange(-3141593, 3141593) for _ in range(nj)) if nj else None,
        )
        cases.append(
            (n, nj, s.seq, s.t_us, s.raw, s.base, s.prox, s.flags, s.joints_urad, encode_frame(s).hex())
        )
    code = (
        "import wire, binascii\n"
        f"cases = {cases!r}\n"
        "for n, nj, seq, t, raw, base, prox, flags, joints, want in cases:\n"
        "    mv = wire.SamplePacker(n, nj).pack(seq, t, raw, base, prox, flags, joints)\n"
        "    assert binascii.hexlify(bytes(mv)).decode() == want, (n, nj)\n"
        "# floats, bools and tags in unknown keys are skipped; in known keys refused\n"
        f"p = binascii.unhexlify({cbor2.dumps({0: 1, 1: 19, 2: 1, 40: 1.5, 41: 1e300, 100: True}).hex()!r})\n"
        "assert wire.decode_message(p) == (19, {2: 1}), wire.decode_message(p)\n"
        "try:\n"
        "    wire.decode_message(binascii.unhexlify('a300010113' + '02f93e00'))\n"
        "    raise AssertionError('float seq accepted')\n"
        "except ValueError as e:\n"
        "    print('refused', e)\n"
        "print('cases', len(cases))\n"
    )
    out = micropython.run(code, timeout=120).text
    assert "cases 60" in out
    assert "refused message type 19: key 2 has the wrong type" in out


def test_deframer_keeps_only_intact_frames_on_micropython(micropython):
    good = [frame(bytes([i + 1]) * (i * 40 + 1)) for i in range(6)]
    stream = good[0] + good[1][:5] + good[2] + b"\x13\x37" + good[3] + good[4] + good[5]
    code = (
        "import wire, binascii\n"
        f"s = binascii.unhexlify({stream.hex()!r})\n"
        f"d = wire.Deframer({MAX_FRAME})\n"
        "out = []\n"
        "for i in range(0, len(s), 17):\n"
        "    piece = s[i:i + 17]\n"
        "    out += [bytes(p) for p in d.feed(piece, len(piece))]\n"
        "print([len(p) for p in out], d.ok, d.bad_crc + d.bad_cobs + d.oversize)\n"
    )
    out = micropython.run(code).text.strip()
    # frame 1 is cut (it swallows frame 2 up to the delimiter), garbage swallows frame 3
    assert out == "[1, 161, 201] 3 2"
