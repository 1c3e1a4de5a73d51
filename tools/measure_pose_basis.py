#!/usr/bin/env python3
"""Which pose basis: degree, tensor terms, direction terms, measured on generated pose curves.

Usage: .venv/bin/python tools/measure_pose_basis.py [--seeds 12] [--cycles 3]

Curves from tests/support/pose_curves.py (swings +-0.05..+-pi anywhere in -pi..pi, bumps of width
0.1-1 rad up to 3 pF, noise 0.01-0.05 pF). Families: `one` (1 joint), `two`/`three` (2-3 joints
with a bump of two joints together), and `direction` (1-3 joints, up and down sweeps differing by
15 % of the pose swing). Each curve runs `cycles` sweeps with the swing changing by up to 3 % per
cycle (a real arm never repeats its path exactly); the PoseModelBank runs with the defaults
(arbitration on) plus the basis under test. Scored after the first cycle where the bank says the
reference is usable: RMS of ref - truth, the 99th percentile of truth - ref (reads low: false
proximity/contact), and the share of samples with |c - ref| > 0.5 pF (max_offset: false proximity).
Median and worst over seeds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from capskin.model import ModelConfig, PoseModelBank  # noqa: E402
from support.pose_curves import random_spec  # noqa: E402

BASES = {
    "deg 4": {},
    "deg 4, additive": {"max_interaction": 1},
    "deg 3": {"degree": 3},
    "deg 6, additive": {"degree": 6, "max_interaction": 1},
    "deg 6, pairs": {"degree": 6, "max_interaction": 2},
}
DIRECTION = {
    "deg 4": {},
    "deg 4 + velocity": {"velocity_terms": True},
    "deg 4 + sign": {"direction_terms": True, "direction_relax_rad": 0.0},
    "deg 4 + direction 0.1": {"direction_terms": True},
}


def run(spec, cfg: ModelConfig, cycles: int, seed: int) -> tuple[float, float, float]:
    rng = np.random.default_rng(seed + 1)
    q = spec.path(float(cycles), rng)
    truth = spec.truth_pf(q)
    c = truth + rng.normal(0, spec.noise_pf, truth.size)
    bank = PoseModelBank(1, spec.n_joints, cfg)
    t = np.arange(q.shape[0]) * 0.01
    ref, ok = np.empty(truth.size), np.zeros(truth.size, dtype=bool)
    for i in range(q.shape[0]):
        s = bank.update([c[i]], q[i], t_s=float(t[i]))
        ref[i], ok[i] = s.ref_pf[0], s.ok[0]
    after = ok & (np.arange(truth.size) >= truth.size // cycles)
    if not after.any():
        return float("nan"), float("nan"), float("nan")
    err = ref[after] - truth[after]
    return (
        float(np.sqrt(np.mean(err**2))),
        float(np.percentile(-err, 99)),
        float(np.mean(np.abs(c[after] - ref[after]) > 0.5)),
    )


def family(name: str, rng: np.random.Generator):
    if name == "one":
        return random_spec(rng, 1, wobble=0.03)
    if name == "two":
        return random_spec(rng, 2, coupled=True, wobble=0.03)
    if name == "three":
        return random_spec(rng, 3, coupled=True, wobble=0.03)
    return random_spec(rng, int(rng.integers(1, 4)), direction_frac=0.15, relax_rad=0.1, wobble=0.03)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--cycles", type=int, default=3)
    args = ap.parse_args()
    t0 = time.perf_counter()
    print(
        "| family | basis | terms (3 joints) | ref RMS median / worst (pF) |"
        " reads low p99 median / worst (pF) | |c-ref| > 0.5 median / worst |"
    )
    print("|---|---|---|---|---|---|")
    for fam, table in (("one", BASES), ("two", BASES), ("three", BASES), ("direction", DIRECTION)):
        for label, kw in table.items():
            cfg = ModelConfig(**kw)
            out = np.array(
                [run(family(fam, np.random.default_rng(s)), cfg, args.cycles, s) for s in range(args.seeds)]
            )
            terms = PoseModelBank(1, 3, cfg).n_terms
            med, worst = np.nanmedian(out, axis=0), np.nanmax(out, axis=0)
            print(
                f"| {fam} | {label} | {terms} | {med[0]:.3f} / {worst[0]:.3f} |"
                f" {med[1]:.3f} / {worst[1]:.3f} | {med[2]:.3f} / {worst[2]:.3f} |"
            )
    print(f"\n{args.seeds} seeds per family, {args.cycles} cycles; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
