"""What a basis can represent at best on a scenario family: noise-free least squares, in sample.

For each seed of the family, the true pose-dependent reference (pose curves, world, other links
and the direction effect; without blocks, drift, noise or hands) is fitted by numpy `lstsq` on all
of the run's samples, and the RMS residual is taken after the first sweep. No online model can do
better with that basis, so a goal below these figures cannot be met by tuning the fit: it needs a
different basis. The last columns are an online estimate for local cells (the mean of the earlier
samples in the pose's cell of the given width, direction sign in the key) and the share of samples
whose cell already held 3 samples. "d2+hats" is a local additive basis (issue 12 item 2): hat
functions over each joint angle and each link's absolute angle plus a degree-2 polynomial and the
direction state ("terms": how many columns the worst electrode needed).

    .venv/bin/python tools/measure_pose_capacity.py --family moving --seeds 20
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import sys

import numpy as np
from capskin.model.basis import legendre_table
from capskin.sim import families
from capskin.sim.physics import record
from capskin.sim.physics_world import Block

BASES = (("d4", 4, False), ("d4+dir", 4, True), ("d6+dir", 6, True), ("d8+dir", 8, True))
# additive local bases: hat functions this far apart over each joint angle and each link's absolute
# angle (the cumulative sums, what the family's bumps and the world follow), with d2 for the rest
HATS_RAD = (0.1, 0.05)
CELLS_RAD = (0.02, 0.05)
RELAX_RAD = 0.15


def poly(q: np.ndarray, degree: int) -> np.ndarray:
    """Total-degree Legendre products over the poses' own range (lstsq does not depend on it)."""
    lo, hi = q.min(0), q.max(0)
    u = 2 * (q - lo) / np.maximum(hi - lo, 1e-9) - 1
    tabs = [legendre_table(u[:, j], degree) for j in range(q.shape[1])]
    cols = [
        np.prod([tabs[j][:, e[j]] for j in range(q.shape[1])], axis=0)
        for e in itertools.product(range(degree + 1), repeat=q.shape[1])
        if sum(e) <= degree
    ]
    return np.column_stack(cols)


def hats(q: np.ndarray, spacing_rad: float) -> np.ndarray:
    """Piecewise-linear (hat) functions `spacing_rad` apart over the range each angle covers, for
    every joint angle and every cumulative sum of the joint angles (a link's absolute angle)."""
    angles = [q[:, j] for j in range(q.shape[1])]
    angles += [q[:, : j + 1].sum(axis=1) for j in range(1, q.shape[1])]
    cols = []
    for a in angles:
        lo, hi = float(a.min()), float(a.max())
        knots = np.arange(lo, hi + spacing_rad, spacing_rad)
        if len(knots) < 2:
            continue
        cols.append(np.clip(1 - np.abs(a[:, None] - knots[None, :]) / spacing_rad, 0, None))
    return np.column_stack(cols) if cols else np.zeros((len(q), 0))


def play(q: np.ndarray, relax_rad: float) -> np.ndarray:
    """Direction state per joint and sample (a play operator on the sampled angles)."""
    s, cur = np.zeros_like(q), np.zeros(q.shape[1])
    for i in range(1, len(q)):
        dq = q[i] - q[i - 1]
        d = np.sign(dq)
        cur = np.where(dq != 0, d + (cur - d) * np.exp(-np.abs(dq) / relax_rad), cur)
        s[i] = cur
    return s


def local_online(q: np.ndarray, s_dir: np.ndarray, y: np.ndarray, after: np.ndarray, h: float):
    """RMS of (y - mean of the earlier samples in its cell) where the cell held >= 3, and the share."""
    keys = np.concatenate([np.floor(q / h).astype(np.int64), (s_dir > 0).astype(np.int64)], axis=1)
    sums: dict[tuple[int, ...], list[float]] = {}
    err, covered = [], 0
    for i, key in enumerate(map(tuple, keys)):
        e = sums.setdefault(key, [0.0, 0.0])
        if after[i] and e[1] >= 3:
            covered += 1
            err.append(y[i] - e[0] / e[1])
        e[0] += y[i]
        e[1] += 1
    rms = math.sqrt(float(np.mean(np.square(err)))) if err else math.nan
    return rms, covered / max(int(after.sum()), 1)


def seed_figures(family: str, seed: int) -> dict[str, float]:
    """Worst electrode of the seed, per column."""
    draw, src = families.draw(family, seed)
    tr = record(src)
    t, q = tr.t_s, tr.angles_rad
    pose_only = dataclasses.replace(src, world=tuple(o for o in src.world if not isinstance(o, Block)))
    y_all = pose_only.pose_pf(t, q) + pose_only.direction_pf(t)
    after = t >= draw.first_sweep_s
    s_dir = play(q, RELAX_RAD)
    out: dict[str, float] = {}
    for k in range(y_all.shape[1]):
        y = y_all[:, k]
        for name, degree, direction in BASES:
            x = poly(q, degree)
            if direction:
                x = np.column_stack([x, s_dir])
            theta = np.linalg.lstsq(x, y, rcond=None)[0]
            r = float(np.sqrt(np.mean((y - x @ theta)[after] ** 2)))
            out[name] = max(out.get(name, 0.0), r)
        for h in HATS_RAD:
            x = np.column_stack([poly(q, 2), hats(q, h), s_dir])
            theta = np.linalg.lstsq(x, y, rcond=None)[0]
            r = float(np.sqrt(np.mean((y - x @ theta)[after] ** 2)))
            out[f"d2+hats {h}+dir"] = max(out.get(f"d2+hats {h}+dir", 0.0), r)
            out[f"terms hats {h}"] = max(out.get(f"terms hats {h}", 0.0), float(x.shape[1]))
        for h in CELLS_RAD:
            rms, share = local_online(q, s_dir, y, after, h)
            out[f"cells {h}"] = max(out.get(f"cells {h}", 0.0), rms)
            out[f"covered {h}"] = min(out.get(f"covered {h}", 1.0), share)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", default="moving", choices=families.names())
    ap.add_argument("--seeds", type=int, default=20)
    a = ap.parse_args(argv)
    rows = [seed_figures(a.family, s) for s in range(a.seeds)]
    cols = list(rows[0])
    print(f"{a.family}, seeds 0-{a.seeds - 1}: worst electrode per seed (pF, share for 'covered')")
    print("| | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for stat, fn in (("median", np.median), ("p95", lambda v: np.percentile(v, 95)), ("worst", np.max)):
        vals = []
        for c in cols:
            v = np.array([r[c] for r in rows])
            if c.startswith("covered"):
                v = -v if stat != "median" else v  # worst share is the smallest
                x = fn(v)
                x = -x if stat != "median" else x
            else:
                x = fn(v)
            vals.append(f"{x:.3f}")
        print(f"| {stat} | " + " | ".join(vals) + " |")
    for c in cols:
        if not c.startswith(("covered", "terms")):
            v = np.array([r[c] for r in rows])
            print(f"{c}: seeds at or below 0.05 pF: {int(np.sum(v <= 0.05))}/{len(v)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
