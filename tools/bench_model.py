#!/usr/bin/env python3
"""Cost per frame of the pose model bank vs history length and vs sensors, against refitting.

Usage: .venv/bin/python tools/bench_model.py [--max-history 1e6] [--quick]

Default history goes to 1e5 (about 20 s in all); --max-history 1e6 runs the bank through a million
samples (about 4 minutes in all on this shared machine, so it stays a flag). Each history mark is
timed against a second bank held near 1e3 samples, interleaved, so machine load cancels out.

The baseline is `capskin.model.paper_direct.DirectPaperModel`: the paper read literally, refitting
from the whole raw history every sample. Its history is pre-filled (building it sample by sample
costs O(n^2)) and it is only timed up to 1e4 samples (it grows linearly; beyond that one frame
takes seconds). Targets (issue 5): bank flat in history within 20 % from 1e3 to 1e6; >= 100x faster
than refitting at 1e4; 1024 sensors, 2 joints, degree 4 at >= 1000 frames/s on one core.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from capskin.model import ModelConfig, PoseModelBank
from capskin.model.paper_direct import DirectPaperModel

N_JOINTS = 2
CFG = ModelConfig(degree=4)


def pose(i: int) -> np.ndarray:
    return np.array([2.5 * np.sin(0.0021 * i), 2.0 * np.cos(0.0013 * i)])


def time_bank(bank: PoseModelBank, start: int, frames: int, rng: np.random.Generator) -> float:
    c = 68 + rng.normal(0, 0.01, (frames, bank.n_sensors))
    t0 = time.perf_counter()
    for j in range(frames):
        bank.update(c[j], pose(start + j))
    return (time.perf_counter() - t0) / frames


def history_sweep(max_history: int, rng: np.random.Generator) -> dict[int, tuple[float, float]]:
    """One bank (1 sensor) run continuously; at each history mark its cost is timed in blocks
    interleaved with a second bank held near 1e3 samples (same-run baseline: machine load hits
    both alike). Returns median us per frame (long history, baseline) per mark."""
    bank, base = PoseModelBank(1, N_JOINTS, CFG), PoseModelBank(1, N_JOINTS, CFG)
    marks = [h for h in (1_000, 10_000, 100_000, 1_000_000) if h <= max_history]
    out, done = {}, 0
    c = 68 + rng.normal(0, 0.01, 4096)
    for i in range(1_000):
        base.update(c[i % 4096 : i % 4096 + 1], pose(i))
    done_base = 1_000
    for h in marks:
        while done < h:
            bank.update(c[done % 4096 : done % 4096 + 1], pose(done))
            done += 1
        long_t, base_t = [], []
        for _ in range(7):
            long_t.append(time_bank(bank, done, 50, rng))
            base_t.append(time_bank(base, done_base, 50, rng))
            done, done_base = done + 50, done_base + 50
        out[h] = (float(np.median(long_t)), float(np.median(base_t)))
    return out


def direct_cost(history: int, rng: np.random.Generator, frames: int = 5) -> float:
    """Refit-every-sample baseline with `history` samples already in its window."""
    m = DirectPaperModel(1, N_JOINTS, CFG)
    for i in range(history):
        u, _ = m.basis.scale(pose(i))
        m.phi.append(m.basis.features(u))
        m.bins.append(m.basis.bin_of(u))
        m.cells.append(m.basis.cell_of(u))
        m.cc.append(rng.normal(0, 0.01, 1))
    m.win[0] = list(range(history))
    m.c0[:], m.has_c0[:], m.i = 68.0, True, history
    t0 = time.perf_counter()
    for j in range(frames):
        m.update(68 + rng.normal(0, 0.01, 1), pose(history + j))
    return (time.perf_counter() - t0) / frames


def sensor_sweep(rng: np.random.Generator, frames: int) -> dict[int, tuple[float, float]]:
    """Per sensor count: cost with shared groups (sensors of one mask, none arbitrating: 1 group)
    and with one group per sensor (the worst case: every sensor's window differs)."""
    out = {}
    for k in (1, 16, 64, 256, 1024):
        costs = []
        for singletons in (False, True):
            bank = PoseModelBank(k, N_JOINTS, CFG)
            if singletons:  # fresh bank: every group id holds the same empty state, so this is exact
                bank.fits._regroup(np.arange(k), by_mask=False)
            time_bank(bank, 0, 100, rng)  # warm up past the first fits
            costs.append(time_bank(bank, 100, frames, rng))
        out[k] = (costs[0], costs[1])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-history", type=float, default=1e5)
    ap.add_argument("--quick", action="store_true", help="fewer frames per sensor count")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    t_start = time.perf_counter()
    hist = history_sweep(int(args.max_history), rng)
    direct = {h: direct_cost(h, rng) for h in (1_000, 10_000)}
    print("cost per frame vs history (1 sensor, 2 joints, degree 4); baseline: a bank near 1e3, same run")
    print(
        f"{'history':>10} {'bank us':>10} {'baseline us':>12} {'ratio':>7} {'refit us':>12} {'speed-up':>10}"
    )
    for h, (cost, base) in hist.items():
        d = direct.get(h)
        ref = f"{d * 1e6:12.0f} {d / cost:9.0f}x" if d else f"{'not run':>12} {'-':>10}"
        print(f"{h:>10} {cost * 1e6:10.1f} {base * 1e6:12.1f} {cost / base:7.2f} {ref}")
    lo, hi = min(hist), max(hist)
    drift = (hist[hi][0] / hist[hi][1]) / (hist[lo][0] / hist[lo][1]) - 1
    print(
        f"bank {lo:.0e} -> {hi:.0e}: {drift * 100:+.1f} % against the same-run baseline"
        f" (target within 20 %): {_met(abs(drift) <= 0.2)}"
    )
    if 10_000 in hist:
        ratio = direct[10_000] / hist[10_000][0]
        print(f"speed-up at 1e4 history: {ratio:.0f}x (target >= 100x): {_met(ratio >= 100)}")
    sens = sensor_sweep(rng, 60 if args.quick else 200)
    print("\ncost per frame vs sensors (2 joints, degree 4, 15 terms); shared: one group (same window),")
    print("per-sensor: one group per sensor (every window differs, e.g. all arbitrating at once)")
    print(
        f"{'sensors':>10} {'us/frame':>10} {'frames/s':>10} {'us/sensor':>10}"
        f" {'per-sensor us':>14} {'frames/s':>10}"
    )
    for k, (cost, single) in sens.items():
        print(
            f"{k:>10} {cost * 1e6:10.1f} {1 / cost:10.0f} {cost * 1e6 / k:10.2f}"
            f" {single * 1e6:14.1f} {1 / single:10.0f}"
        )
    fps, fps_single = 1 / sens[1024][0], 1 / sens[1024][1]
    print(
        f"1024 sensors: {fps:.0f} frames/s shared, {fps_single:.0f} per-sensor"
        f" (target >= 1000): {_met(fps >= 1000)}"
    )
    print(f"\nbenchmark time {time.perf_counter() - t_start:.0f} s")


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


if __name__ == "__main__":
    main()
