#!/usr/bin/env python3
"""Firmware benchmark: per-sample time and RAM on real MicroPython, chip-limited sample rates, and the
measurements behind the beyond-the-paper defaults (freeze_ff, debounce, hysteresis_ff).

    .venv/bin/python tools/bench_firmware.py [--samples 2000]

Every figure is compared with a baseline in the same run: the O(n) naive window recomputation for
time, and the feature switched off for the feature tables.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "host")]

from capskin.paths import import_firmware_module  # noqa: E402
from support.micropython import MicroPython  # noqa: E402

MP_TIMING = """
import time, gc, standstill, wire, fdc2214_sim, main
from array import array
N = {samples}
class Ser:
    def write(self, b): pass
    def readinto(self, b): return None

def naive_step(ring, pos, raw, n):
    # baseline: the paper's eqs. (7)-(8) recomputed over the whole window each sample (integers)
    ring[pos] = raw
    a = ring[0]
    s1 = 0
    for v in ring:
        s1 += (v - a) >> 11
    s2 = 0
    m = s1 // n
    for v in ring:
        d = ((v - a) >> 11) - m
        s2 += d * d
    return s2 < 1000000

trackers = [standstill.Channel() for _ in range(4)]
packer = wire.SamplePacker(4)
raw = array('i', [12500000] * 4)
base = array('i', [0] * 4); prox = array('i', [0] * 4); flags = array('i', [0] * 4)
def feed(x):
    return (x * 1103 + 12345) & 0x3FFFF
x = 1
for i in range(200):
    x = feed(x)
    for c in range(4):
        trackers[c].step(12500000 + (x & 0x3FF))

def run_tracker(k):
    x = 7
    t0 = time.ticks_ms()
    for i in range(k):
        x = feed(x)
        for c in range(4):
            t = trackers[c]
            flags[c] = t.step(12500000 + ((x >> c) & 0x3FF), 0)
            base[c] = t.base
            prox[c] = t.prox
    return time.ticks_diff(time.ticks_ms(), t0)

def run_pack(k):
    t0 = time.ticks_ms()
    for i in range(k):
        packer.pack(i, i * 10000, raw, base, prox, flags)
    return time.ticks_diff(time.ticks_ms(), t0)

rings = [array('i', [12500000] * 100) for _ in range(4)]
def run_naive(k):
    x = 7
    t0 = time.ticks_ms()
    for i in range(k):
        x = feed(x)
        for c in range(4):
            naive_step(rings[c], i % 100, 12500000 + ((x >> c) & 0x3FF), 100)
    return time.ticks_diff(time.ticks_ms(), t0)

clk = fdc2214_sim.SimClock()
chip = fdc2214_sim.FDC2214Sim(clk)
for c in range(4):
    chip.set_capacitance_pf(c, 68.0)
app = main.App(bus=chip, serial=Ser(), clock=clk)
def run_app(k):
    t0 = time.ticks_ms()
    for i in range(k):
        clk.advance_us(10000)
        app.step()
    return time.ticks_diff(time.ticks_ms(), t0)
run_app(200)

print("tracker", run_tracker(N))
print("pack", run_pack(N))
print("naive", run_naive(N))
print("app", run_app(N))
gc.collect()
f0 = gc.mem_free()
keep = [standstill.Channel() for _ in range(16)]
for t in keep:
    t.step(12500000)
gc.collect()
f1 = gc.mem_free()
print("ram_channel", (f0 - f1) // 16)
gc.collect()
f0 = gc.mem_free()
keep2 = [standstill.Channel(n=20) for _ in range(16)]
for t in keep2:
    t.step(12500000)
gc.collect()
print("ram_channel_n20", (f0 - gc.mem_free()) // 16)
gc.collect()
f0 = gc.mem_free()
app2 = main.App(bus=chip, serial=Ser(), clock=clk)
gc.collect()
print("ram_app", f0 - gc.mem_free())
"""


def bench_micropython(samples: int) -> None:
    mp = MicroPython()
    try:
        out = mp.run(MP_TIMING.format(samples=samples), timeout=600).text
    finally:
        mp.close()
    r = {line.split()[0]: int(line.split()[1]) for line in out.splitlines() if line.strip()}
    per = {k: r[k] * 1000.0 / samples for k in ("tracker", "pack", "naive", "app")}
    print(f"## Per 4-channel sample on MicroPython 1.27 (wasm, {samples} samples, ms clock)\n")
    print("| path | us per 4-channel sample | vs naive |")
    print("|---|---|---|")
    print(
        f"| standstill.step x4 (O(1) window) | {per['tracker']:.1f} | {per['tracker'] / per['naive']:.2f}x |"
    )
    print(f"| naive baseline: eqs. (7)-(8) over the window x4 | {per['naive']:.1f} | 1.00x |")
    print(f"| wire.SamplePacker.pack (4 channels) | {per['pack']:.1f} | |")
    print(f"| App.step: sim I2C reads + update + pack + write | {per['app']:.1f} | |")
    print(f"\nRAM: {r['ram_channel']} bytes per channel (n=100), {r['ram_channel_n20']} (n=20); ")
    print(f"whole App with 4 channels: {r['ram_app']} bytes.\n")


def bench_rates() -> None:
    sim = import_firmware_module("fdc2214_sim")
    fdc = import_firmware_module("fdc2214")
    print("## Sample rate the simulated chip timing allows (fREF 40 MHz, 4 / 2 channels auto-scan)\n")
    print("| RCOUNT | SETTLECOUNT | us per channel | 4-ch Hz | 2-ch Hz | meets 100 Hz x4 |")
    print("|---|---|---|---|---|---|")
    for rcount, settle in [
        (0x0100, 10),
        (0x0800, 10),
        (0x1700, 10),
        (0x1800, 10),
        (0x2089, 10),
        (0xFFFF, 100),
    ]:
        clk = sim.SimClock()
        row = []
        for channels in (4, 2):
            chip = sim.FDC2214Sim(clk, channels=channels)
            fdc.FDC2214(chip, channels=channels, rcount=rcount, settlecount=settle)
            row.append(chip.conversion_period_us())
        per_ch = row[0] / 4
        hz4, hz2 = 1e6 / row[0], 1e6 / row[1]
        meets = "yes" if hz4 >= 100 else "no"
        print(f"| 0x{rcount:04X} | {settle} | {per_ch:.0f} | {hz4:.0f} | {hz2:.0f} | {meets} |")
    print()


def _run(ch, c_pf):
    out = np.zeros((len(c_pf), 3), dtype=np.int64)
    for i, c in enumerate(c_pf):
        out[i] = ch.update(int(round(ch.count(float(c)))))
    return out


def bench_features() -> None:
    ss = import_firmware_module("standstill")
    rng = np.random.default_rng(1)
    noise = 0.005  # pF, about the chip's noise at this RCOUNT with a fabric electrode (assumed)
    print("## (a) freeze: a hand held still at +d pF for 30 s after 3 s clear (100 Hz)\n")
    print("| freeze | freeze_ff | d pF | hand became the reference | prox at the end | DEGRADED at end |")
    print("|---|---|---|---|---|---|")
    for d in (0.15, 0.3, 0.8):
        c = np.concatenate([68 + rng.normal(0, noise, 300), 68 + d + rng.normal(0, noise, 3000)])
        for freeze, ff in ((0, 100), (1, 50), (1, 100), (1, 200)):
            ch = ss.Channel(freeze=freeze, freeze_ff=ff)
            out = _run(ch, c)
            took = abs(ch.c_pf(int(out[-1, 0])) - (68 + d)) < 0.05
            took_s, degraded = "yes" if took else "no", bool(out[-1, 2] & 8)
            print(f"| {freeze} | {ff} | {d} | {took_s} | {out[-1, 1]} | {degraded} |")
    print("\nSlow drift (the reference must follow): +1 pF over 10 min, noise 5 fF\n")
    print("| freeze | freeze_ff | max lag pF | samples held | false PROXIMITY > 0.2 (samples) |")
    print("|---|---|---|---|---|")
    t = np.arange(60000)
    c = 68 + t / 60000 + rng.normal(0, noise, t.size)
    for freeze, ff in ((0, 100), (1, 25), (1, 50), (1, 100)):
        ch = ss.Channel(freeze=freeze, freeze_ff=ff)
        out = _run(ch, c)
        ok = out[:, 0] > 0
        lag = np.max(np.abs(np.array([ch.c_pf(int(b)) for b in out[ok, 0][::50]]) - c[ok][::50]))
        held = int(np.sum(out[:, 2] & 16 > 0))
        print(f"| {freeze} | {ff} | {lag:.3f} | {held} | {int(np.sum(out[:, 1] > 200))} |")
    print("\n## (b) debounce and hysteresis: c hovering at touch - 20 fF, noise 30 fF, 10^4 samples\n")
    print("| debounce | hysteresis_ff | contact onsets (false) | latency of a real touch (samples) |")
    print("|---|---|---|---|")
    for deb, hyst in ((1, 0), (2, 0), (3, 0), (5, 0), (1, 150), (3, 150), (3, 300)):
        ch = ss.Channel(debounce=deb, hysteresis_ff=hyst)
        _run(ch, 68 + rng.normal(0, noise, 200))
        base_pf = ch.c_pf(ch.base)
        hover = base_pf + 0.98 + rng.normal(0, 0.03, 10000)
        out = _run(ch, hover)
        contact = (out[:, 2] & 1) > 0
        onsets = int(np.sum(contact[1:] & ~contact[:-1]) + contact[0])
        ch2 = ss.Channel(debounce=deb, hysteresis_ff=hyst)
        _run(ch2, 68 + rng.normal(0, noise, 200))
        touch = _run(ch2, ch2.c_pf(ch2.base) + 1.3 + rng.normal(0, noise, 50))
        latency = int(np.argmax((touch[:, 2] & 1) > 0)) + 1
        print(f"| {deb} | {hyst} | {onsets} | {latency} |")
    print("\n## (c) stuck_timeout: samples from a held reference to DEGRADED (hand at +0.8 pF, 100 Hz)\n")
    print("| stuck_timeout | first DEGRADED after the hand arrived (s) |")
    print("|---|---|")
    c = np.concatenate([68 + rng.normal(0, noise, 300), 68.8 + rng.normal(0, noise, 2500)])
    for to in (0, 500, 1000, 2000):
        ch = ss.Channel(stuck_timeout=to)
        out = _run(ch, c)
        deg = np.nonzero(out[300:, 2] & 8)[0]
        print(f"| {to} | {'never' if deg.size == 0 else f'{(deg[0] + 1) / 100:.2f}'} |")
    print()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--skip-features", action="store_true")
    args = ap.parse_args()
    bench_micropython(args.samples)
    bench_rates()
    if not args.skip_features:
        bench_features()
    return 0


if __name__ == "__main__":
    sys.exit(main())
