"""One conformance suite for the online estimators (as river's `check_estimator`).

Each estimator gets a thin adapter with one small protocol: `update(frame) -> Verdict` (the frame
mapped to the estimator's own call) and `reset()` (the estimator's own), plus `invalid(frame)`: per
sensor, whether the frame gives the estimator nothing it can judge (a capacitance that is not a
number, infinite or beyond any real one; joint angles that are not finite). `check_estimator` runs:

* bounded: no input (NaN, +-inf, 1e300, in capacitances, angles or time) raises, and every bounded
  output stays in its range (proximity in 0..1, references finite);
* deterministic: two instances fed the same frames give identical outputs;
* reset: after `reset()`, an instance gives exactly what a new one gives on the same frames;
* never clear while unsure: no sensor is "clear" on a frame it cannot judge, nor, for an estimator
  that learns, on the first frame a new instance sees; an estimator that holds its answer on such
  a frame (the debouncers, the motion detector) gives the previous answer there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

BAD_VALUES = (np.nan, np.inf, -np.inf, 1e300, -1e300)


@dataclass(frozen=True)
class Frame:
    t_s: float
    c_pf: np.ndarray  # (K,)
    angles_rad: np.ndarray  # (L,)
    device_base_pf: np.ndarray  # (K,) the device's reference (NaN: none), for Fusion


@dataclass
class Verdict:
    clear: np.ndarray  # (K,) bool: "nothing here, and sure of it"
    values: dict[str, np.ndarray]  # every output, compared for determinism and reset
    bounded: dict[str, tuple[np.ndarray, float, float]] = field(default_factory=dict)
    held: np.ndarray | None = None  # (K, ...) the answer that must not change on an invalid frame


class Estimator(Protocol):
    name: str
    learns: bool  # it must learn before it may say "clear" (not so for a debouncer's level)

    def update(self, frame: Frame) -> Verdict: ...

    def reset(self) -> None: ...

    def invalid(self, frame: Frame) -> np.ndarray: ...


def make_frames(seed: int, n: int, k: int, nj: int, bad_rate: float = 0.03) -> list[Frame]:
    """An arm sweeping and stopping, capacitances following the pose, objects coming and going,
    and every kind of bad value sprinkled over capacitances, angles and time."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    period = rng.uniform(1.0, 3.0, nj)
    moving = (t % 4.0) < rng.uniform(1.5, 3.5)  # moves, then stands still, again and again
    q = np.where(moving[:, None], 1.2 * np.sin(2 * np.pi * t[:, None] / period), 0.3)
    c = 20.0 + np.sin(q).sum(axis=1)[:, None] * rng.uniform(0.2, 0.8, k) + rng.normal(0, 0.01, (n, k))
    for _ in range(rng.integers(1, 5)):
        a = int(rng.integers(0, n))
        c[a : a + int(rng.integers(2, 80)), rng.integers(0, k)] += rng.uniform(0.3, 3.0)
    base = np.where(moving[:, None], np.nan, 20.0 + np.sin(0.3) * nj * 0.5)
    base = np.broadcast_to(base, (n, k)).copy()
    for arr in (c, q):
        hit = rng.random(arr.shape) < bad_rate
        arr[hit] = rng.choice(BAD_VALUES, size=int(hit.sum()))
    ts = t.copy()
    ts[rng.random(n) < bad_rate / 3] = np.nan
    return [Frame(float(ts[i]), c[i], q[i], base[i]) for i in range(n)]


def run(est: Estimator, frames: Sequence[Frame]) -> list[Verdict]:
    return [est.update(f) for f in frames]


def same_runs(a: list[Verdict], b: list[Verdict], what: str) -> None:
    assert len(a) == len(b)
    for i, (x, y) in enumerate(zip(a, b, strict=True)):
        assert x.values.keys() == y.values.keys()
        for key in x.values:
            u, v = np.asarray(x.values[key]), np.asarray(y.values[key])
            assert np.array_equal(u, v, equal_nan=u.dtype.kind == "f"), f"{what}: frame {i} {key}: {u} != {v}"


def check_bounded(est: Estimator, frames: Sequence[Frame]) -> None:
    for i, v in enumerate(run(est, frames)):
        for key, (x, lo, hi) in v.bounded.items():
            x = np.asarray(x, dtype=np.float64)
            ok = np.isfinite(x) & (x >= lo) & (x <= hi)
            assert ok.all(), f"{est.name}: frame {i} {key} = {x} outside [{lo}, {hi}] ({frames[i]})"


def check_deterministic(make: Callable[[], Estimator], frames: Sequence[Frame]) -> None:
    same_runs(run(make(), frames), run(make(), frames), f"{make().name} determinism")


def check_reset(make: Callable[[], Estimator], before: Sequence[Frame], after: Sequence[Frame]) -> None:
    used = make()
    run(used, before)
    used.reset()
    same_runs(run(used, after), run(make(), after), f"{used.name} reset")


def check_never_clear_while_unsure(est: Estimator, frames: Sequence[Frame]) -> None:
    prev: Verdict | None = None
    for i, f in enumerate(frames):
        v = est.update(f)
        bad = est.invalid(f)
        assert not np.any(v.clear & bad), f"{est.name}: frame {i} clear on an invalid sample ({f})"
        if i == 0 and est.learns:
            assert not np.any(v.clear), f"{est.name}: clear on the first frame it ever saw"
        if v.held is not None and prev is not None and prev.held is not None:
            diff = np.asarray(v.held) != np.asarray(prev.held)
            changed = bad & diff.reshape(diff.shape[0], -1).any(axis=1)  # rows are sensors
            assert not changed.any(), f"{est.name}: frame {i} answer changed on an invalid sample ({f})"
        prev = v


def check_estimator(make: Callable[[], Estimator], frames: Sequence[Frame]) -> None:
    """Every check above on one estimator (frames: a run long enough to learn, with bad values)."""
    half = len(frames) // 2
    check_bounded(make(), frames)
    check_deterministic(make, frames)
    check_reset(make, frames[:half], frames[half:])
    check_reset(make, frames, frames)
    check_never_clear_while_unsure(make(), frames)
