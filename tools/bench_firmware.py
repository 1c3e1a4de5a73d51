#!/usr/bin/env python3
"""Firmware benchmark: per-sample time and RAM on real MicroPython, chip-limited sample rates, and the
measurements behind the beyond-the-paper defaults (freeze_ff, absorb, absorb_pct, debounce,
hysteresis_ff, stuck_timeout) on the simulator's own hand (with tremor), block and drift.

    .venv/bin/python tools/bench_firmware.py [--samples 2000]

Every figure is compared with a baseline in the same run: the O(n) naive window recomputation for
time, and the paper's rule (freeze 0) or the feature switched off for the feature tables.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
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

class Naive:
    # Fair naive baseline: the same per-sample detection (eqs. 3-4 against the reference, in
    # counts), and eqs. (7)-(9) recomputed over the whole window only when a sample enters it (every
    # k-th, as the tracker's decimated window), O(n) there instead of O(1).

    def __init__(self, n, k, base):
        self.ring = array('i', [base] * n)
        self.n, self.k, self.pos, self.skip = n, k, 0, 0
        self.base, self.k_touch, self.k_max, self.k_alpha = base, 2500, 1250, 1000000
        self.prox = 0
        self.contact = False

    def step(self, raw):
        dc = self.base - raw
        if dc <= 0:
            self.prox = 0
        elif dc >= self.k_max:
            self.prox = 1000
        else:
            self.prox = dc * 1000 // self.k_max
        self.contact = dc > self.k_touch
        if self.skip:
            self.skip -= 1
            return
        self.skip = self.k - 1
        ring = self.ring
        ring[self.pos] = raw
        self.pos = (self.pos + 1) % self.n
        a = ring[0]
        s1 = 0
        for v in ring:
            s1 += (v - a) >> 11
        m = s1 // self.n
        s2 = 0
        for v in ring:
            d = ((v - a) >> 11) - m
            s2 += d * d
        if s2 < self.k_alpha * self.n:
            self.base = a + (m << 11)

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

naives = [Naive(100, trackers[0].wstep, 12500000) for _ in range(4)]
def run_naive(k):
    x = 7
    t0 = time.ticks_ms()
    for i in range(k):
        x = feed(x)
        for c in range(4):
            naives[c].step(12500000 + ((x >> c) & 0x3FF))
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

import usb_serial
class Sink:
    def write(self, b):
        return len(b)
class NoInput:
    def readinto(self, b):
        return None
app_usb = main.App(bus=chip, serial=usb_serial.USBSerial(NoInput(), Sink()), clock=clk)
def run_app_usb(k):
    t0 = time.ticks_ms()
    for i in range(k):
        clk.advance_us(10000)
        app_usb.step()
    return time.ticks_diff(time.ticks_ms(), t0)
run_app_usb(200)

print("wstep", trackers[0].wstep)
print("tracker", run_tracker(N))
print("pack", run_pack(N))
print("naive", run_naive(N))
print("app", run_app(N))
print("app_usb", run_app_usb(N))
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
    per = {k: r[k] * 1000.0 / samples for k in ("tracker", "pack", "naive", "app", "app_usb")}
    print(f"## Per 4-channel sample on MicroPython 1.27 (wasm, {samples} samples, ms clock)\n")
    print("| path | us per 4-channel sample | vs naive |")
    print("|---|---|---|")
    print(
        f"| standstill.step x4 (O(1) window) | {per['tracker']:.1f} | {per['tracker'] / per['naive']:.2f}x |"
    )
    print(
        f"| naive baseline x4: detection every sample, eqs. (7)-(9) over the window on entry "
        f"(every {r['wstep']}th) | {per['naive']:.1f} | 1.00x |"
    )
    print(f"| wire.SamplePacker.pack (4 channels) | {per['pack']:.1f} | |")
    print(f"| App.step: fdc2214.py over the sim's I2C + update + pack + write | {per['app']:.1f} | |")
    print(f"| App.step with usb_serial.USBSerial (poll + write) | {per['app_usb']:.1f} | |")
    print(
        "\nMeasured here: the rows above (MicroPython 1.27 on WebAssembly under Node, not a board: "
        "a board's µs differ by its clock and emitter), and RAM below (gc.mem_free). "
        "Computed, not measured: the sample-rate table (the simulated chip's datasheet timing)."
    )
    print(f"\nRAM: {r['ram_channel']} bytes per channel (n=100), {r['ram_channel_n20']} (n=20); ")
    print(f"whole App with 4 channels: {r['ram_app']} bytes.\n")


def bench_rates() -> None:
    sim = import_firmware_module("fdc2214_sim")
    fdc = import_firmware_module("fdc2214")
    print(
        "## Sample rate the datasheet timing allows (computed, not measured; fREF 40 MHz, 4 / 2 channels)\n"
    )
    print("| RCOUNT | SETTLECOUNT | us per channel | 4-ch Hz | 2-ch Hz | 100 Hz x4 by the datasheet |")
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


def _base_pf(ch, base):
    """Reference counts -> pF (nan where there is none yet)."""
    out = np.full(len(base), np.nan)
    for b in np.unique(base[base > 0]):
        out[base == b] = ch.c_pf(int(b))
    return out


PERIODS_S = (0.15, 0.01)  # the paper's (and the scenarios') period, and the firmware's default 100 Hz
SEEDS = (0, 1, 2)


@dataclass
class Held:
    """One electrode of a simulator source, with when the held level is settled."""

    name: str
    t_s: np.ndarray
    c_pf: np.ndarray
    ref_pf: np.ndarray
    human_pf: np.ndarray
    t_on_s: float  # the change starts
    t_settled_s: float  # the level is reached (hand at its distance, block set down)
    t_off_s: float  # the hand leaves (inf: the object stays)


def _traces(seed: int, period_s: float) -> list[Held]:
    """The simulator's own hand (tremor 0.4 mm: 8-12 Hz plus a 0.7 Hz sway), block and drift."""
    from capskin.sim.physics import SkinSource, record
    from capskin.sim.physics_paths import JointPath, hold_near
    from capskin.sim.physics_world import Drift, two_link_one_joint
    from capskin.sim.scenarios_base import aluminium_block, paper_world

    def src(name, k, hands=(), world=(), drift=None, tremor_mm=0.4, duration_s=100.0):
        s = SkinSource(
            name,
            two_link_one_joint(),
            [*paper_world(), *world],
            [JointPath.hold(0.0)],
            list(hands),
            drift=drift or Drift(),
            seed=seed,
            period_s=period_s,
            duration_s=duration_s,
            tremor_mm=tremor_mm,
        )
        run = record(s)
        return run.t_s, run.c_pf[:, k], run.ref_pf[:, k], run.human_pf[:, k]

    out = []
    hold = hold_near("link2", 30.0, 5.0, 6.0, 60.0)  # as hand_hold: 6 mm from Link2, 60 s
    for name, tremor in (("hand 6 mm, tremor", 0.4), ("hand 6 mm, no tremor", 0.0)):
        out.append(Held(name, *src(name, 1, hands=[hold], tremor_mm=tremor), 30.0, 35.0, 95.0))
    block = aluminium_block(75.0, 30.0, 8.2)  # as fig12b: under Link1, carried in over 8.2 s
    out.append(Held("block (fig12b)", *src("block", 0, world=[block]), 30.0, 38.2, np.inf))
    drift = Drift(total_pf=2.0, tau_s=150.0, rate_pf_per_s=0.002)  # as drift_large
    out.append(Held("drift (drift_large)", *src("drift", 0, drift=drift, duration_s=120.0), 0.0, 0.0, np.inf))
    return out


@dataclass
class Outcome:
    absorbed: bool
    t_degraded_s: float  # after the level settled; nan = never
    t_absorbed_s: float
    max_err_pf: float  # drift: reference vs the truth after the first 5 s
    end_pct: float = np.nan  # the reference's rise at the end of the hold, % of the level's rise


def _period_us(tr: Held) -> int:
    return int(round(float(tr.t_s[1] - tr.t_s[0]) * 1e6))


def _outcome(tr: Held, params: dict[str, int], ss) -> Outcome:
    ch = ss.Channel(**{"period_us": _period_us(tr), **params})  # as main.App: the window step k
    out = _run(ch, tr.c_pf)
    base = _base_pf(ch, out[:, 0])
    t = tr.t_s
    if tr.name.startswith("drift"):
        ok = t >= 5.0
        err = float(np.nanmax(np.abs(base[ok] - tr.ref_pf[ok])))
        deg = np.nonzero(out[:, 2] & ss.DEGRADED)[0]
        t_deg = float(t[deg[0]]) if deg.size else np.nan
        return Outcome(err < 0.05, t_deg, np.nan, err)
    before = t < tr.t_on_s
    ref0 = float(np.nanmedian(base[before][-100:]))
    during = (t >= tr.t_on_s) & (t < tr.t_off_s)
    level = tr.ref_pf + tr.human_pf
    rise = float(np.median(level[(t >= tr.t_settled_s) & during])) - ref0
    took = np.nonzero(during & (base - ref0 > rise / 2))[0]
    deg = np.nonzero(during & (out[:, 2] & ss.DEGRADED > 0))[0]
    t_abs = float(t[took[0]]) - tr.t_settled_s if took.size else np.nan
    t_deg = float(t[deg[0]]) - tr.t_settled_s if deg.size else np.nan
    end = int(np.nonzero(during)[0][-1])
    return Outcome(bool(took.size), t_deg, t_abs, np.nan, 100.0 * (base[end] - ref0) / rise)


def _span(values) -> str:
    v = [x for x in values if not np.isnan(x)]
    if not v:
        return "never"
    lo, hi = min(v), max(v)
    txt = f"{lo:.2f}" if hi - lo < 0.005 else f"{lo:.2f} to {hi:.2f}"
    return txt if len(v) == len(values) else f"{txt} ({len(v)}/{len(values)})"


# (label, params): the paper's rule first (the baseline), then the default, then one change each
SETTINGS = [
    ("paper rule", {"freeze": 0}),
    ("default", {}),
    ("freeze only", {"absorb": 0}),
    ("", {"absorb": 25}),
    ("", {"absorb": 100}),
    ("", {"absorb_pct": 105}),
    ("", {"absorb_pct": 150}),
    ("", {"freeze_ff": 50}),
    ("", {"freeze_ff": 200}),
    ("no trend", {"drift_ff": 0}),
]


def _table_absorb(ss, traces, period_s) -> None:
    names = [tr.name for tr in traces[0]]
    defaults = {k: v[0] for k, v in ss.PARAMS.items()}
    k = ss.window_step(defaults["window_step_us"], int(round(period_s * 1e6)))
    window_s = defaults["n"] * k * period_s
    print(
        f"### sample period {period_s} s (window n = {defaults['n']} entries, every k = {k}th sample"
        f" (window_step_us = {defaults['window_step_us']}): {window_s:g} s)\n"
    )
    head = "| source | setting | freeze | absorb | absorb_pct | freeze_ff | drift_ff | absorbed |"
    print(head + " DEGRADED after | absorbed after | ref at end % of rise | drift max err pF |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for j, name in enumerate(names):
        for label, change in SETTINGS:
            p = {**defaults, **change}
            res = [_outcome(tr[j], change, ss) for tr in traces]
            absorbed = sum(r.absorbed for r in res)
            yes = {0: "no", len(res): "yes"}.get(absorbed, f"{absorbed}/{len(res)}")
            err = "" if np.isnan(res[0].max_err_pf) else f"{max(r.max_err_pf for r in res):.3f}"
            pct = "" if np.isnan(res[0].end_pct) else "/".join(f"{r.end_pct:.0f}" for r in res)
            cols = " | ".join(str(p[k]) for k in ("freeze", "absorb", "absorb_pct", "freeze_ff", "drift_ff"))
            deg, took = _span([r.t_degraded_s for r in res]), _span([r.t_absorbed_s for r in res])
            print(f"| {name} | {label} | {cols} | {yes} | {deg} | {took} | {pct} | {err} |")
    print()


def bench_absorb(ss):
    """Table (a) at both periods; returns the 100 Hz traces for table (c)."""
    print(
        "## (a) freeze and absorption: the simulator's hand (tremor 0.4 mm: 8-12 Hz + 0.7 Hz sway),"
        " block and drift, seeds " + ", ".join(map(str, SEEDS)) + "\n\n"
        "Times in s after the level settled (hand 5 s after it set off, at 6 mm; block set down"
        " 8.2 s after it was picked up), min to max over the seeds; (k/3): only k seeds; negative:"
        " the reference followed the approach itself. absorbed: the reference rose by more than half"
        " the held level's rise. Drift: absorbed = followed (reference within 0.05 pF of the truth"
        " after 5 s), its max error in the last column. ref at end: the reference's rise when the hand"
        " leaves (block: at the end), % of the level's rise, per seed. Baseline: the paper's rule"
        " (freeze 0).\n"
    )
    by_period = {}
    for period_s in PERIODS_S:
        traces = [_traces(seed, period_s) for seed in SEEDS]
        by_period[period_s] = traces
        _table_absorb(ss, traces, period_s)
    return by_period[0.01]


def bench_stuck(ss, traces) -> None:
    print("## (c) stuck_timeout vs absorption at 100 Hz: first DEGRADED after the level settled (s)\n")
    print("| source | absorb | stuck_timeout | absorbed | DEGRADED after | absorbed after | ref at end % |")
    print("|---|---|---|---|---|---|---|")
    for j in (0, 1):
        for absorb in (ss.PARAMS["absorb"][0], 0):  # the default, and off
            for to in (0, 500, 1000, 2000):
                res = [_outcome(tr[j], {"stuck_timeout": to, "absorb": absorb}, ss) for tr in traces]
                deg, took = _span([r.t_degraded_s for r in res]), _span([r.t_absorbed_s for r in res])
                n_abs = sum(r.absorbed for r in res)
                pct = "/".join(f"{r.end_pct:.0f}" for r in res)
                print(
                    f"| {traces[0][j].name} | {absorb} | {to} | {n_abs}/{len(res)} | {deg} | {took} | {pct} |"
                )
    print()


def bench_debounce(ss) -> None:
    rng = np.random.default_rng(1)
    noise = 0.005  # pF, about the chip's noise at this RCOUNT with a fabric electrode (assumed)
    print("## (b) debounce and hysteresis: c hovering at touch - 20 fF, noise 30 fF, 10^4 samples\n")
    print(
        "Defaults otherwise (absorption on): the hover is far noisier than the learned floor, so it is"
        " held, never absorbed (last column: the reference moved by, pF).\n"
    )
    head = "| debounce | hysteresis_ff | contact onsets (false) | latency of a real touch (samples) |"
    print(head + " reference moved pF |")
    print("|---|---|---|---|---|")
    for deb, hyst in ((1, 0), (2, 0), (3, 0), (5, 0), (1, 150), (3, 150), (3, 300)):
        ch = ss.Channel(debounce=deb, hysteresis_ff=hyst)
        _run(ch, 68 + rng.normal(0, noise, ch._span + 200))  # the window fills: a reference
        base_pf = ch.c_pf(ch.base)
        hover = base_pf + 0.98 + rng.normal(0, 0.03, 10000)
        out = _run(ch, hover)
        moved = float(np.nanmax(np.abs(_base_pf(ch, out[:, 0]) - base_pf)))
        contact = (out[:, 2] & 1) > 0
        onsets = int(np.sum(contact[1:] & ~contact[:-1]) + contact[0])
        ch2 = ss.Channel(debounce=deb, hysteresis_ff=hyst)
        _run(ch2, 68 + rng.normal(0, noise, ch2._span + 200))  # the window fills: a reference
        touch = _run(ch2, ch2.c_pf(ch2.base) + 1.3 + rng.normal(0, noise, 50))
        latency = int(np.argmax((touch[:, 2] & 1) > 0)) + 1
        print(f"| {deb} | {hyst} | {onsets} | {latency} | {moved:.3f} |")
    print()


def bench_features() -> None:
    ss = import_firmware_module("standstill")
    traces = bench_absorb(ss)
    bench_debounce(ss)
    bench_stuck(ss, traces)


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
