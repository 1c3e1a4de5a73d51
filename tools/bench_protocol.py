#!/usr/bin/env python3
"""Protocol benchmark: host decode throughput of sample frames and firmware encode time per frame.

Prints figures, asserts nothing. Host, at 4 and 64 channels, every path fed the same stream in the
same reads: the baseline is a naive loop (split on 0x00, pure-Python COBS, CRC-16/XMODEM via
binascii, cbor2.loads, no validation); then the per-frame Deframer + codec.decode, and the batch
decoder (protocol.batch, frames into numpy arrays). The goal line checks the batch decoder >= 2x the
naive loop at both sizes. Firmware: SamplePacker.pack() on real MicroPython (the wasm port; ticks
are ms-granular there, so many frames are timed together) vs CPython.
"""

from __future__ import annotations

import argparse
import binascii
import random
import sys
import time
from pathlib import Path

import cbor2

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from capskin.protocol import Deframer, Sample, decode, encode, frame  # noqa: E402
from capskin.protocol.batch import BatchDecoder  # noqa: E402

READ_B = 4096  # bytes per read, as a serial port hands them over
GOAL_X = 2.0


def make_samples(n_channels: int, n: int) -> list[Sample]:
    rng = random.Random(n_channels)
    out = []
    for i in range(n):
        raw = tuple(38_000_000 + rng.randrange(500_000) for _ in range(n_channels))
        out.append(Sample(i & 0xFFFF, i * 10_000, raw, raw, tuple([0] * n_channels), tuple([4] * n_channels)))
    return out


def best_rate(fn, n_items: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n_items / best


def naive_cobs_decode(data: bytes) -> bytes:
    """Textbook COBS decode, block by block (slices, not bytes): the fair pure-Python one."""
    out = bytearray()
    pos, n = 0, len(data)
    while pos < n:
        code = data[pos]
        end = pos + code
        if code == 0 or end > n:
            raise ValueError("bad COBS")
        out += data[pos + 1 : end]
        pos = end
        if code != 0xFF and pos < n:
            out.append(0)
    return bytes(out)


def naive_loop(stream: bytes) -> int:
    """The baseline: split each read on 0x00, COBS, CRC, cbor2.loads; returns the messages decoded."""
    pending = b""
    n = 0
    for i in range(0, len(stream), READ_B):
        parts = (pending + stream[i : i + READ_B]).split(b"\x00")
        pending = parts.pop()
        for enc in parts:
            if not enc:
                continue
            try:
                body = naive_cobs_decode(enc)
            except ValueError:
                continue
            if len(body) < 3 or binascii.crc_hqx(body[:-2], 0) != int.from_bytes(body[-2:], "big"):
                continue
            cbor2.loads(body[:-2])
            n += 1
    return n


def deframe_decode(stream: bytes) -> int:
    d = Deframer()
    n = 0
    for i in range(0, len(stream), READ_B):
        for p in d.feed(stream[i : i + READ_B]):
            decode(p)
            n += 1
    return n


def batch_decode(stream: bytes) -> int:
    d = BatchDecoder()
    n = 0
    for i in range(0, len(stream), READ_B):
        for item in d.feed(stream[i : i + READ_B]):
            n += len(item) if hasattr(item, "seq") else 1
    return n


def host_table(n_frames: int, repeats: int) -> list[tuple[str, int, int, float]]:
    rows = []
    for n_ch in (4, 64):
        payloads = [encode(s) for s in make_samples(n_ch, n_frames)]
        stream = b"".join(frame(p) for p in payloads)
        size = len(stream) // n_frames
        BatchDecoder().feed(stream[:READ_B])  # load the compiled kernel outside the timing
        paths = (
            ("naive loop (base)", naive_loop),
            ("deframe+decode", deframe_decode),
            ("batch decoder", batch_decode),
        )
        for name, fn in paths:
            got = fn(stream)
            if got != n_frames:
                raise SystemExit(f"{name} decoded {got} of {n_frames} frames")
            rate = best_rate(lambda fn=fn, stream=stream: fn(stream), n_frames, repeats)
            rows.append((name, n_ch, size, rate))
    return rows


FIRMWARE_BENCH = r"""
import time
from array import array
import wire
for n_ch in (4, 16, 64):
    p = wire.SamplePacker(n_ch)
    raw = array("i", [38000000 + 977 * k for k in range(n_ch)])
    base = array("i", [38000000] * n_ch)
    prox = array("i", [0] * n_ch)
    flags = array("i", [4] * n_ch)
    n = N_FRAMES // n_ch * 4
    t0 = time.ticks_ms()
    for i in range(n):
        p.pack(i, i * 10000, raw, base, prox, flags)
    dt = time.ticks_diff(time.ticks_ms(), t0)
    print("fw", n_ch, n, dt)
"""


def firmware_rows(n_frames: int) -> list[tuple[str, int, int, float]]:
    from support.micropython import CPython, MicroPython

    rows = []
    code = FIRMWARE_BENCH.replace("N_FRAMES", str(n_frames))
    code_cpy = code.replace("time.ticks_ms()", "int(time.perf_counter() * 1000)").replace(
        "time.ticks_diff(int(time.perf_counter() * 1000), t0)", "int(time.perf_counter() * 1000) - t0"
    )
    mp = MicroPython()
    try:
        for label, runner, src in (
            ("MicroPython 1.27 wasm", mp, code),
            ("CPython 3.11", CPython(), code_cpy),
        ):
            for line in runner.run(src, timeout=600).text.split("\n"):
                if line.startswith("fw "):
                    _, n_ch, n, dt_ms = line.split()
                    rows.append((label, int(n_ch), int(n), int(dt_ms) * 1000 / int(n)))
    finally:
        mp.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=5000, help="sample frames per host measurement")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument(
        "--fw-frames", type=int, default=2000, help="frames packed per firmware timing (4 ch)"
    )
    parser.add_argument("--host-only", action="store_true", help="skip the firmware timings")
    args = parser.parse_args(argv)

    print(f"host decode of sample frames ({args.frames} frames in {READ_B} B reads, best of {args.repeats})")
    print(f"{'path':<18} {'channels':>8} {'frame B':>8} {'frames/s':>12} {'us/frame':>9} {'vs naive':>9}")
    baseline: dict[int, float] = {}
    batch_x: dict[int, float] = {}
    for name, n_ch, size, rate in host_table(args.frames, args.repeats):
        baseline.setdefault(n_ch, rate)
        x = rate / baseline[n_ch]
        if name == "batch decoder":
            batch_x[n_ch] = x
        print(f"{name:<18} {n_ch:>8} {size:>8} {rate:>12,.0f} {1e6 / rate:>9.1f} {x:>8.2f}x")
    for n_ch, x in batch_x.items():
        verdict = "met" if x >= GOAL_X else "NOT met"
        print(f"goal: batch decoder >= {GOAL_X:.0f}x the naive loop at {n_ch} channels: {x:.2f}x, {verdict}")

    if args.host_only:
        return 0
    print()
    print("firmware SamplePacker.pack() (COBS + CRC-16/XMODEM + CBOR, no allocation)")
    print(f"{'interpreter':<22} {'channels':>8} {'frames':>7} {'us/frame':>9}")
    for label, n_ch, n, us in firmware_rows(args.fw_frames):
        print(f"{label:<22} {n_ch:>8} {n:>7} {us:>9.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
