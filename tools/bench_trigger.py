#!/usr/bin/env python3
"""The all-trigger frame against normal frames, repeated on one bank (issue 14's third goal).

Usage: .venv/bin/python tools/bench_trigger.py [--repeats 15] [--sensors 1024]

Measurement only. `tools/bench_model.py` times one all-trigger frame per run (a fresh bank each
time, median of 3 runs): on a shared VM one frame moves by tens of percent with the load. Here one
bank (one group per sensor, the benchmark's worst case, its path's pose range learnt) is taken to
the frame before the step once, its state kept (the arena's four buffers and the fits' counters),
and each repeat restores it, runs 30 normal frames (the median of the last 15 is the baseline:
the state back in cache after the restore), the step on every sensor at once (the all-trigger
frame), then the frames of the gap after it (epsilon - 1 of them, where the deferred frozen G is
written; their median). The ratio is taken per repeat, so machine load that lasts a repeat
cancels; min and median over repeats.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
from capskin.model import PoseModelBank  # noqa: E402
from capskin.model.bank import EVENT_TRIGGER  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_model import CFG, N_JOINTS, pose, settle  # noqa: E402

N_NORMAL = 30  # normal frames before the step in each repeat; the last half are the baseline


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--sensors", type=int, default=1024)
    args = ap.parse_args()
    k, rng = args.sensors, np.random.default_rng(0)
    bank = PoseModelBank(k, N_JOINTS, CFG)
    bank.fits._regroup(np.arange(k), by_mask=False)  # fresh bank: exact, every group holds no data
    settle(bank, rng)
    warm = max(400, 4 * bank.n_min)
    for i in range(warm):
        bank.update(68 + rng.normal(0, 0.01, k), pose(i))
    fits = bank.fits
    kept = [b.copy() for b in bank._arena.buffers]
    counters = ("_ring_pos", "_dirty", "_ng", "_tick", "_cursor", "_identity")
    kept_fits = {name: getattr(fits, name) for name in counters}
    kept_i = bank.i
    normal_c = 68 + rng.normal(0, 0.01, (N_NORMAL, k))
    step_c = 68 + 2 * CFG.beta_pf + rng.normal(0, 0.01, (CFG.epsilon, k))
    t_normal, t_trig, t_gap = [], [], []
    for rep in range(args.repeats + 1):  # the first loads the trigger's kernels (numba's cache): not kept
        for buf, saved in zip(bank._arena.buffers, kept, strict=True):
            np.copyto(buf, saved)
        for name, value in kept_fits.items():
            setattr(fits, name, value)
        bank.i = kept_i
        if hasattr(bank, "_pend"):
            bank._pend = None  # (nothing is pending before the step)
        normal = []
        for j in range(N_NORMAL):
            t0 = time.perf_counter()
            bank.update(normal_c[j], pose(warm + j))
            normal.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        st = bank.update(step_c[0], pose(warm + N_NORMAL))
        t_trig.append(time.perf_counter() - t0)
        if not np.all(st.event == EVENT_TRIGGER):
            print("not every sensor triggered: the benchmark's set-up is broken", file=sys.stderr)
            return 1
        gap = []
        for j in range(1, CFG.epsilon):
            t0 = time.perf_counter()
            bank.update(step_c[j], pose(warm + N_NORMAL + j))
            gap.append(time.perf_counter() - t0)
        if rep == 0:
            t_trig.pop()
            continue
        t_normal.append(float(np.median(normal[N_NORMAL // 2 :])))  # the state back in cache
        t_gap.append(float(np.median(gap)))
    normal, trig, gap = (np.array(x) for x in (t_normal, t_trig, t_gap))
    ratio, gap_ratio = trig / normal, gap / normal
    print(f"{k} sensors, 2 joints, degree 4, one group per sensor; {args.repeats} repeats from one state")
    print(f"{'frame':>24} {'median us':>10} {'min us':>8} {'x normal, median':>17} {'min':>6}")
    print(f"{'normal':>24} {np.median(normal) * 1e6:10.0f} {normal.min() * 1e6:8.0f} {1.0:17.2f} {1.0:6.2f}")
    for label, t, x in (("all trigger at once", trig, ratio), ("a frame in the gap", gap, gap_ratio)):
        med, low = np.median(t) * 1e6, t.min() * 1e6
        print(f"{label:>24} {med:10.0f} {low:8.0f} {np.median(x):17.2f} {x.min():6.2f}")
    x = float(np.median(ratio))
    print(f"all-trigger frame: {x:.2f}x a normal frame, median of repeats (target <= 3x): {_met(x <= 3)}")
    return 0


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


if __name__ == "__main__":
    sys.exit(main())
