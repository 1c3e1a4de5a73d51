#!/usr/bin/env python3
"""Protocol benchmark: host decode throughput of sample frames and firmware encode time per frame.

Prints figures, asserts nothing. Host: cbor2 decode alone (the baseline) vs the typed decode vs the
full deframe + decode path, at 4 and 64 channels. Firmware: SamplePacker.pack() on real MicroPython
(the wasm port; ticks are ms-granular there, so many frames are timed together) vs CPython.
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from pathlib import Path

import cbor2

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from capskin.protocol import Deframer, Sample, decode, encode, frame  # noqa: E402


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


def host_table(n_frames: int, repeats: int) -> list[tuple[str, int, int, float]]:
    rows = []
    for n_ch in (4, 64):
        payloads = [encode(s) for s in make_samples(n_ch, n_frames)]
        stream = b"".join(frame(p) for p in payloads)
        size = len(stream) // n_frames

        def cbor_only(payloads=payloads):
            for p in payloads:
                cbor2.loads(p)

        def typed(payloads=payloads):
            for p in payloads:
                decode(p)

        def full(stream=stream):
            d = Deframer()
            for i in range(0, len(stream), 4096):  # serial-sized reads
                for p in d.feed(stream[i : i + 4096]):
                    decode(p)

        for name, fn in (("cbor2.loads only", cbor_only), ("codec.decode", typed), ("deframe+decode", full)):
            rows.append((name, n_ch, size, best_rate(fn, n_frames, repeats)))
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
    args = parser.parse_args(argv)

    print(f"host decode of sample frames ({args.frames} frames, best of {args.repeats})")
    print(f"{'path':<18} {'channels':>8} {'frame B':>8} {'frames/s':>12} {'us/frame':>9} {'vs cbor2':>9}")
    baseline: dict[int, float] = {}
    for name, n_ch, size, rate in host_table(args.frames, args.repeats):
        baseline.setdefault(n_ch, rate)
        print(
            f"{name:<18} {n_ch:>8} {size:>8} {rate:>12,.0f} {1e6 / rate:>9.1f} {rate / baseline[n_ch]:>8.2f}x"
        )

    print()
    print("firmware SamplePacker.pack() (COBS + CRC-16/XMODEM + CBOR, no allocation)")
    print(f"{'interpreter':<22} {'channels':>8} {'frames':>7} {'us/frame':>9}")
    for label, n_ch, n, us in firmware_rows(args.fw_frames):
        print(f"{label:<22} {n_ch:>8} {n:>7} {us:>9.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
