#!/usr/bin/env python3
"""Cost of saving and restoring the pose model (capskin.model.state_file) against a frame's update.

Usage: .venv/bin/python tools/bench_model_state.py [--repeats 3]

The daemon saves on its own loop (at `[model] save_interval_s` and at shutdown), so a save holds
the frames arriving meanwhile (the board's serial buffer keeps them). Per bank size: the state
file's bytes, the time to take `state()` and write the file atomically (fsync'd), to read it and
`load_state`, and, as the baseline from the same run, one frame's `update`; best of the repeats.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from capskin.model import ModelConfig, PoseModelBank
from capskin.model.state_file import BoardState, fingerprint, read_state_file, write_state_file

SIZES = [(4, 2, 4), (64, 2, 4), (1024, 2, 4), (16, 6, 4)]  # sensors, joints, degree
LEARN_FRAMES = 300


def learnt(k: int, nj: int, degree: int) -> tuple[PoseModelBank, float]:
    bank = PoseModelBank(k, nj, ModelConfig(degree=degree))
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for i in range(LEARN_FRAMES):
        q = 2.0 * np.sin(0.01 * i * (1 + np.arange(nj)))
        bank.update(68 + 0.3 * np.sin(q).sum() + rng.normal(0, 0.01, k), q)
    return bank, (time.perf_counter() - t0) / LEARN_FRAMES


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print("pose model state file: save (state() + atomic write) and restore (read + load_state)")
    print(f"baseline: one frame's update of the same bank, same run; best of {args.repeats}")
    head = f"{'sensors':>7} {'joints':>6} {'terms':>5} {'file MB':>8} {'update us':>9}"
    print(head + f" {'save ms':>8} {'= frames':>8} {'restore ms':>10} {'= frames':>8}")
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "model.npz"
        for k, nj, degree in SIZES:
            bank, update_s = learnt(k, nj, degree)
            fp = fingerprint(bank, [f"s{i}" for i in range(k)], [f"j{i}" for i in range(nj)])
            save_s = restore_s = float("inf")
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                write_state_file(path, {"b0": BoardState(fp, bank.state())})
                save_s = min(save_s, time.perf_counter() - t0)
                fresh = PoseModelBank(k, nj, ModelConfig(degree=degree))
                t0 = time.perf_counter()
                fresh.load_state(read_state_file(path)["b0"].state)
                restore_s = min(restore_s, time.perf_counter() - t0)
            mb = path.stat().st_size / 1e6
            row = f"{k:>7} {nj:>6} {bank.n_terms:>5} {mb:>8.2f} {update_s * 1e6:>9.1f}"
            print(
                row + f" {save_s * 1e3:>8.1f} {save_s / update_s:>8.0f} {restore_s * 1e3:>10.1f}"
                f" {restore_s / update_s:>8.0f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
