#!/usr/bin/env python3
"""Cost per frame of the pose model bank vs history length and vs sensors, against refitting.

Usage: .venv/bin/python tools/bench_model.py [--max-history 1e6] [--quick]

Measurement only: every goal line says met or NOT met, from this run's figures.

Default history goes to 1e5 (about 20 s in all); --max-history 1e6 runs the bank through a million
samples (about 4 minutes in all on this shared machine, so it stays a flag). Each history mark is
timed against a second bank held near 1e3 samples, interleaved, so machine load cancels out.

The baseline is `capskin.model.paper_direct.DirectPaperModel`: the paper read literally, refitting
from the whole raw history every sample. Its history is pre-filled (building it sample by sample
costs O(n^2)) and it is only timed up to 1e4 samples (it grows linearly; beyond that one frame
takes seconds). Two vectorised refits over the same features are timed too (issue 14): a numpy
`lstsq` over the whole history each frame (no Python loop; the speed-up goal is checked against it),
and the normal equations over the whole history (Phi^T Phi + the bank's ridge, Phi^T c) solved each
frame with `np.linalg.solve` (shown for comparison). BLAS runs on one thread (set before numpy
loads, unless the environment says otherwise): every contender gets one core.

The 1024-sensor worst case: one group per sensor, every sensor arbitrating (a step of 2 beta on
every sensor at once after warm-up opens 1024 splits: the all-trigger frame), timed over the frames
that follow while all splits are open, against normal frames of the same bank before the step;
the frame at i_e^+ where all 1024 candidates restart (`GrowingFits.reset`) is shown too, and the
median of the frames between (the gap, where the trigger's deferred frozen G is written).
Sensors that trigger on one frame share a window again (the group count is printed), so the goal
line takes the worse of those frames and of the one-group-each frames of the sensor sweep.
Goals (issues 5, 14): bank >= 100x the lstsq refit at 1e4 history; flat within 20 % from 1e3 to 1e6;
1024 sensors x 2 joints x degree 4 >= 1000 frames/s with every sensor arbitrating; the all-trigger
frame <= 3x a normal frame.
"""

from __future__ import annotations

import argparse
import os
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core for every contender: BLAS threads thrash a shared machine

import numpy as np  # noqa: E402
from capskin.model import ModelConfig, PoseModelBank  # noqa: E402
from capskin.model.bank import EVENT_TRIGGER  # noqa: E402
from capskin.model.paper_direct import DirectPaperModel  # noqa: E402

N_JOINTS = 2
CFG = ModelConfig(degree=4)


def pose(i: int) -> np.ndarray:
    return np.array([2.5 * np.sin(0.0021 * i), 2.0 * np.cos(0.0013 * i)])


def settle(bank: PoseModelBank, rng: np.random.Generator) -> None:
    """Learn the benchmark path's whole pose range first (200 frames spread over its cycle): the fit
    range follows the poses seen and grows ~20 times per joint during a first sweep (each growth an
    exact change of basis, timed on its own by `growth_cost`); the tables time the steady state."""
    for i in range(0, 5000, 25):
        bank.update(68 + rng.normal(0, 0.01, bank.n_sensors), pose(i))


def growth_cost(k: int, rng: np.random.Generator) -> float:
    """Seconds of one frame whose pose leaves the fit range (the range grows), k sensors one group each."""
    bank = PoseModelBank(k, N_JOINTS, CFG)
    bank.fits._regroup(np.arange(k), by_mask=False)
    for i in range(0, 400):
        bank.update(68 + rng.normal(0, 0.01, k), 0.1 * pose(i))  # a small range first
    times = []
    for far in (0.5, 1.0, 2.0, 4.0):  # each leaves the range learnt so far
        c = 68 + rng.normal(0, 0.01, k)
        t0 = time.perf_counter()
        bank.update(c, far * pose(1000))
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def time_bank(bank: PoseModelBank, start: int, frames: int, rng: np.random.Generator) -> float:
    """Seconds per `update`; samples and poses are made before the clock starts (only the bank is timed)."""
    c = 68 + rng.normal(0, 0.01, (frames, bank.n_sensors))
    q = [pose(start + j) for j in range(frames)]
    t0 = time.perf_counter()
    for j in range(frames):
        bank.update(c[j], q[j])
    return (time.perf_counter() - t0) / frames


def first_call_s() -> float:
    """Seconds for a fresh bank's first frames through a trigger and the candidates' start in this
    process: loading the compiled kernels from numba's on-disk cache (compiling them if the cache
    is cold)."""
    t0 = time.perf_counter()
    bank = PoseModelBank(2, N_JOINTS, CFG)
    for i in range(3 * bank.n_min):
        bank.update([68.0, 68.0], pose(i))
    for i in range(CFG.epsilon + 2):
        bank.update([70.0, 70.0], pose(3 * bank.n_min + i))
    return time.perf_counter() - t0


def before_after(rng: np.random.Generator, frames: int) -> dict[tuple[int, bool], tuple[float, float]]:
    """us per frame of the numpy path (kernel="numpy", before issue 14's kernel) and the compiled
    path, interleaved in blocks, at 1 and 1024 sensors, shared groups and one group each."""
    out = {}
    for k in (1, 1024):
        for singletons in (False, True):
            banks = [PoseModelBank(k, N_JOINTS, CFG, kernel=kern) for kern in ("numpy", "compiled")]
            times: list[list[float]] = [[], []]
            for b in banks:
                if singletons:
                    b.fits._regroup(np.arange(k), by_mask=False)
                settle(b, rng)
            for block in range(5):
                for j, b in enumerate(banks):
                    times[j].append(time_bank(b, 100 + block * frames, frames, rng))
            out[(k, singletons)] = (float(np.median(times[0])), float(np.median(times[1])))
    return out


def history_sweep(max_history: int, rng: np.random.Generator) -> dict[int, tuple[float, float]]:
    """One bank (1 sensor) run continuously; at each history mark its cost is timed in blocks
    interleaved with a second bank held near 1e3 samples (same-run baseline: machine load hits
    both alike). Returns median us per frame (long history, baseline) per mark."""
    bank, base = PoseModelBank(1, N_JOINTS, CFG), PoseModelBank(1, N_JOINTS, CFG)
    settle(bank, rng)
    settle(base, rng)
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
        for _ in range(15):  # 15 blocks of 100: a load spike on the shared machine moves one block
            long_t.append(time_bank(bank, done, 100, rng))
            base_t.append(time_bank(base, done_base, 100, rng))
            done, done_base = done + 100, done_base + 100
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


def _features(bank: PoseModelBank, start: int, n: int) -> np.ndarray:
    """(n, P) pose features of frames start..start+n-1, as the bank computes them."""
    return np.array([bank.basis.features(bank.basis.scale(pose(start + i))[0]) for i in range(n)])


def lstsq_cost(history: int, rng: np.random.Generator, frames: int = 40) -> float:
    """Refit by numpy lstsq over the whole history (features precomputed, vectorised) each frame."""
    bank = PoseModelBank(1, N_JOINTS, CFG)
    phi = _features(bank, 0, history + frames)
    c = 68 + rng.normal(0, 0.01, history + frames)
    t0 = time.perf_counter()
    for j in range(frames):
        n = history + j + 1
        np.linalg.lstsq(phi[:n], c[:n], rcond=None)
    return (time.perf_counter() - t0) / frames


def normal_equations_cost(history: int, rng: np.random.Generator, frames: int = 20) -> float:
    """Refit by the normal equations over the whole history each frame (Phi^T Phi + ridge, Phi^T c,
    np.linalg.solve), vectorised."""
    bank = PoseModelBank(1, N_JOINTS, CFG)
    phi = _features(bank, 0, history + frames)
    c = 68 + rng.normal(0, 0.01, history + frames)
    ridge = CFG.ridge * np.eye(phi.shape[1])
    t0 = time.perf_counter()
    for j in range(frames):
        n = history + j + 1
        np.linalg.solve(phi[:n].T @ phi[:n] + ridge, phi[:n].T @ c[:n])
    return (time.perf_counter() - t0) / frames


def worst_case(rng: np.random.Generator, k: int, frames: int) -> dict[str, float]:
    """One group per sensor: normal frame, the all-trigger frame, then frames with every sensor
    arbitrating (seconds each), with the count of sensors that triggered and stayed arbitrating."""
    bank = PoseModelBank(k, N_JOINTS, CFG)
    bank.fits._regroup(np.arange(k), by_mask=False)  # fresh bank: exact, every group holds no data
    settle(bank, rng)
    warm = max(400, 4 * bank.n_min)
    i = 0
    for i in range(warm):
        bank.update(68 + rng.normal(0, 0.01, k), pose(i))
    normal = []
    for j in range(frames):
        c = 68 + rng.normal(0, 0.01, k)
        t0 = time.perf_counter()
        bank.update(c, pose(warm + j))
        normal.append(time.perf_counter() - t0)
    at = warm + frames
    step = 68 + 2 * CFG.beta_pf
    t0 = time.perf_counter()
    st = bank.update(step + rng.normal(0, 0.01, k), pose(at))
    trigger = time.perf_counter() - t0
    triggered = int(np.count_nonzero(st.event == EVENT_TRIGGER))
    arb, still, groups, each, started = [], k, 0, [], -1
    # timed once the candidates grow (after epsilon) and before any score can reach gamma
    for j in range(CFG.epsilon + min(frames, CFG.gamma - 5)):
        c = step + rng.normal(0, 0.01, k)
        t0 = time.perf_counter()
        st = bank.update(c, pose(at + 1 + j))
        each.append(time.perf_counter() - t0)
        if j >= CFG.epsilon:
            arb.append(each[-1])
            groups = bank.fits.n_groups
        if started < 0 and np.all(st.n_candidate > 0):  # the frame before restarted the candidates
            started = j - 1
        still = min(still, int(np.count_nonzero(st.arbitrating)))
    return {
        "normal": float(np.median(normal)),
        "trigger": trigger,
        "arbitrating": float(np.median(arb)),
        "restart": each[started] if started >= 0 else float("nan"),
        "gap": float(np.median(each[:started])) if started > 0 else float("nan"),
        "triggered": triggered,
        "still": still,
        "groups": groups,
    }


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
            settle(bank, rng)  # the path's pose range learnt (the steady state)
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
    first = first_call_s()  # also warms the kernels, so no timed frame below pays their loading
    hist = history_sweep(int(args.max_history), rng)
    direct = {h: direct_cost(h, rng) for h in (1_000, 10_000)}
    lstsq = {h: lstsq_cost(h, rng) for h in hist if h <= 100_000}
    normal_eq = {h: normal_equations_cost(h, rng) for h in hist if h <= 100_000}
    print("cost per frame vs history (1 sensor, 2 joints, degree 4); baseline: a bank near 1e3, same run")
    print("refits, us per frame and the bank's speed-up over each: DirectPaperModel (paper, literal),")
    print("numpy lstsq over the whole history, normal equations over the whole history + solve")
    print(
        f"{'history':>10} {'bank us':>10} {'baseline us':>12} {'ratio':>7} {'direct us':>10} {'x':>7}"
        f" {'lstsq us':>10} {'x':>7} {'normal-eq':>10} {'x':>7}"
    )

    def cell(v: float | None, cost: float) -> str:
        return f"{v * 1e6:10.0f} {v / cost:6.1f}x" if v else f"{'not run':>10} {'-':>7}"

    for h, (cost, base) in hist.items():
        print(
            f"{h:>10} {cost * 1e6:10.1f} {base * 1e6:12.1f} {cost / base:7.2f} {cell(direct.get(h), cost)}"
            f" {cell(lstsq.get(h), cost)} {cell(normal_eq.get(h), cost)}"
        )
    lo, hi = min(hist), max(hist)
    drift = (hist[hi][0] / hist[hi][1]) / (hist[lo][0] / hist[lo][1]) - 1
    print(
        f"bank {lo:.0e} -> {hi:.0e}: {drift * 100:+.1f} % against the same-run baseline"
        f" (target within 20 %): {_met(abs(drift) <= 0.2)}"
    )
    if 10_000 in hist:
        cost = hist[10_000][0]
        for name, ref in (("DirectPaperModel", direct), ("normal equations", normal_eq)):
            print(f"speed-up at 1e4 history vs {name}: {ref[10_000] / cost:.1f}x (for comparison)")
        ratio = lstsq[10_000] / cost
        print(f"speed-up at 1e4 history vs numpy lstsq: {ratio:.1f}x (target >= 100x): {_met(ratio >= 100)}")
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
    print(f"1024 sensors: {fps:.0f} frames/s shared, {fps_single:.0f} one group each (no split open)")
    k = 1024
    runs = [worst_case(rng, k, 20 if args.quick else 40) for _ in range(1 if args.quick else 3)]
    w = {key: float(np.median([r[key] for r in runs])) for key in runs[0]}
    print(f"\n{k} sensors, 2 joints, degree 4, one group per sensor (median of {len(runs)} runs)")
    print(f"{'frame':>24} {'us/frame':>10} {'frames/s':>10} {'x normal':>9}")
    for key, label in (
        ("normal", "normal"),
        ("trigger", "all trigger at once"),
        ("gap", "a frame in the gap"),
        ("arbitrating", "all arbitrating"),
        ("restart", "all candidates start"),
    ):
        print(f"{label:>24} {w[key] * 1e6:10.0f} {1 / w[key]:10.0f} {w[key] / w['normal']:9.2f}")
    print(f"sensors triggered on the step: {w['triggered']:.0f} of {k}; arbitrating: {w['still']:.0f}")
    print(
        f"groups while all arbitrate: {w['groups']:.0f} (sensors that trigger on one frame share a window);"
        f" one group each, no split open: {fps_single:.0f} frames/s (table above)"
    )
    fps_arb, trig_x = 1 / w["arbitrating"], w["trigger"] / w["normal"]
    worst = min(fps_arb, fps_single)  # the goal's case: every sensor arbitrating, one group each
    met = _met(worst >= 1000 and w["still"] == k)
    print(
        f"1024 sensors, every sensor arbitrating, one group each: worst of the two {worst:.0f} frames/s"
        f" (target >= 1000): {met}"
    )
    print(f"all-trigger frame: {trig_x:.1f}x a normal frame (target <= 3x): {_met(trig_x <= 3)}")
    ba = before_after(rng, 20 if args.quick else 60)
    print("\nbefore/after: numpy path (kernel='numpy') vs compiled kernel (default), same run, interleaved")
    print(f"{'sensors':>10} {'groups':>10} {'numpy us':>10} {'compiled us':>12} {'x':>7}")
    for (k, singletons), (before, after) in ba.items():
        label = "one each" if singletons else "shared"
        print(f"{k:>10} {label:>10} {before * 1e6:10.1f} {after * 1e6:12.1f} {before / after:6.1f}x")
    print(f"first frames of a fresh bank in a new process (kernels loaded from numba's cache): {first:.2f} s")
    grow = {k: growth_cost(k, rng) for k in (1, 1024)}
    print(
        "one frame whose pose leaves the fit range (it grows; ~20 per joint in a first sweep, then none): "
        + ", ".join(f"{k} sensors {t * 1e3:.2f} ms" for k, t in grow.items())
    )
    print(f"\nbenchmark time {time.perf_counter() - t_start:.0f} s")


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


if __name__ == "__main__":
    main()
