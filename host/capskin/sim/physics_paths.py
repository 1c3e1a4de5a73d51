"""Scripted motions as pure functions of time: joint trajectories and hand distance profiles.

Both are keyframe tables evaluated with a binary search, so a source can be sampled at any
increasing (or arbitrary) time cheaply and gives the same value whatever was sampled before.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

FAR_MM = math.inf  # hand absent


@dataclass(frozen=True)
class JointPath:
    """Angle of one joint: cosine blends between keyframes (zero velocity at each keyframe).

    Before the first and after the last keyframe the joint holds. A still joint is a single
    keyframe. Cosine blends make start and stop smooth, as a position-controlled arm would.
    """

    t_s: tuple[float, ...]
    angle_rad: tuple[float, ...]

    def __post_init__(self) -> None:
        if not self.t_s or len(self.t_s) != len(self.angle_rad):
            raise ValueError("JointPath needs matching, non-empty keyframes")
        if any(b <= a for a, b in zip(self.t_s, self.t_s[1:], strict=False)):
            raise ValueError("JointPath keyframe times must increase")

    @staticmethod
    def hold(angle_rad: float) -> JointPath:
        return JointPath((0.0,), (angle_rad,))

    def at(self, t_s: float) -> float:
        ts = self.t_s
        i = int(np.searchsorted(ts, t_s, side="right"))
        if i == 0:
            return self.angle_rad[0]
        if i >= len(ts):
            return self.angle_rad[-1]
        a, b = self.angle_rad[i - 1], self.angle_rad[i]
        u = (t_s - ts[i - 1]) / (ts[i] - ts[i - 1])
        return a + (b - a) * 0.5 * (1.0 - math.cos(math.pi * u))

    def at_many(self, t_s: np.ndarray) -> np.ndarray:
        """`at` for an array of times."""
        ts, a = np.asarray(self.t_s), np.asarray(self.angle_rad)
        t = np.asarray(t_s, dtype=float)
        if len(ts) == 1:
            return np.full(t.shape, a[0])
        i = np.clip(np.searchsorted(ts, t, side="right"), 1, len(ts) - 1)
        u = np.clip((t - ts[i - 1]) / (ts[i] - ts[i - 1]), 0.0, 1.0)
        return a[i - 1] + (a[i] - a[i - 1]) * 0.5 * (1.0 - np.cos(np.pi * u))

    def moving_many(self, t_s: np.ndarray) -> np.ndarray:
        """`moving` for an array of times."""
        ts, a = np.asarray(self.t_s), np.asarray(self.angle_rad)
        i = np.searchsorted(ts, np.asarray(t_s, dtype=float), side="right")
        inside = (i > 0) & (i < len(ts))
        j = np.clip(i, 1, max(len(ts) - 1, 1))
        return inside & (a[j - 1] != a[np.minimum(j, len(ts) - 1)])

    def moving(self, t_s: float) -> bool:
        """True while the joint is between two different keyframes (truth for start/stop)."""
        ts = self.t_s
        i = int(np.searchsorted(ts, t_s, side="right"))
        return 0 < i < len(ts) and self.angle_rad[i - 1] != self.angle_rad[i]


@dataclass(frozen=True)
class DirectionState:
    """Which way a joint last moved, as the cable and fabric remember it: +1 after travelling up,
    -1 after travelling down, relaxing from one to the other exponentially over `relax_rad` of
    travel after a turn (a play-type hysteresis). A pure function of time, like the path: each
    keyframe segment is monotone (cosine blend), so the state at a segment's start is carried by
    a table and inside a segment it depends only on the angle travelled since that start."""

    path: JointPath
    relax_rad: float = 0.15

    def __post_init__(self) -> None:
        if not self.relax_rad > 0:
            raise ValueError(f"relax_rad must be > 0, got {self.relax_rad}")
        s = [0.0]  # before any motion the state is neutral
        a = self.path.angle_rad
        for i in range(len(a) - 1):
            s.append(self._after(s[-1], a[i], a[i + 1]))
        object.__setattr__(self, "_at_keys", tuple(s))

    def _after(self, s0: float, a0: float, a1: float) -> float:
        if a1 == a0:
            return s0
        d = 1.0 if a1 > a0 else -1.0
        return d + (s0 - d) * math.exp(-abs(a1 - a0) / self.relax_rad)

    def at(self, t_s: float) -> float:
        return float(self.at_many(np.array([t_s]))[0])

    def at_many(self, t_s: np.ndarray) -> np.ndarray:
        """The state at an array of times."""
        ts, a = np.asarray(self.path.t_s), np.asarray(self.path.angle_rad)
        keys = np.asarray(self._at_keys)  # type: ignore[attr-defined]
        t = np.asarray(t_s, dtype=float)
        i = np.searchsorted(ts, t, side="right")
        if len(ts) == 1:
            return np.zeros(t.shape)
        j = np.clip(i, 1, len(ts) - 1)
        a0, a1, s0 = a[j - 1], a[j], keys[j - 1]
        d = np.sign(a1 - a0)
        travelled = np.abs(self.path.at_many(t) - a0)
        inside = np.where(d == 0, s0, d + (s0 - d) * np.exp(-travelled / self.relax_rad))
        return np.where(i == 0, 0.0, np.where(i >= len(ts), keys[-1], inside))


def sweep(
    t0_s: float, t1_s: float, lo_rad: float, hi_rad: float, period_s: float, start_rad: float
) -> list[tuple[float, float]]:
    """Keyframes of a back-and-forth sweep lo..hi from t0 to t1, starting and ending at start_rad."""
    keys = [(t0_s, start_rad)]
    half = period_s / 2.0
    t = t0_s + half / 2.0
    target = hi_rad
    while t + half / 2.0 < t1_s:
        keys.append((t, target))
        target = lo_rad if target == hi_rad else hi_rad
        t += half
    keys.append((max(t1_s, keys[-1][0] + half / 2.0), start_rad))
    return keys


def joint_path(keys: Sequence[tuple[float, float]]) -> JointPath:
    """Build a JointPath from (t_s, angle_rad) pairs, dropping exact-time duplicates."""
    t_out: list[float] = []
    a_out: list[float] = []
    for t, a in keys:
        if t_out and t <= t_out[-1]:
            a_out[-1] = a
            continue
        t_out.append(float(t))
        a_out.append(float(a))
    return JointPath(tuple(t_out), tuple(a_out))


@dataclass(frozen=True)
class HandPath:
    """Distance of a hand from one electrode's surface over time, linear between keyframes.

    d_mm <= 0 is contact. Outside the keyframes the hand is absent (FAR_MM). The hand rides
    with the link it is aimed at (a person follows a moving link with their hand).
    """

    electrode: str
    t_s: tuple[float, ...]
    d_mm: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.t_s) < 2 or len(self.t_s) != len(self.d_mm):
            raise ValueError("HandPath needs at least two matching keyframes")
        if any(b <= a for a, b in zip(self.t_s, self.t_s[1:], strict=False)):
            raise ValueError("HandPath keyframe times must increase")

    def at(self, t_s: float) -> float:
        if t_s < self.t_s[0] or t_s > self.t_s[-1]:
            return FAR_MM
        return float(np.interp(t_s, self.t_s, self.d_mm))

    @property
    def end_s(self) -> float:
        return self.t_s[-1]


def approach_touch(
    electrode: str,
    t0_s: float,
    approach_s: float,
    touch_s: float,
    retreat_s: float = 1.0,
    from_mm: float = 120.0,
) -> HandPath:
    """Hand approaches from from_mm to the surface over approach_s, touches for touch_s, leaves."""
    t1 = t0_s + approach_s
    t2 = t1 + touch_s
    return HandPath(
        electrode,
        (t0_s, t1, t2, t2 + retreat_s),
        (from_mm, 0.0, 0.0, from_mm),
    )


def hold_near(
    electrode: str, t0_s: float, approach_s: float, hold_mm: float, hold_s: float, retreat_s: float = 1.0
) -> HandPath:
    """Hand approaches to hold_mm and stays there still (apart from tremor) for hold_s."""
    t1 = t0_s + approach_s
    t2 = t1 + hold_s
    return HandPath(electrode, (t0_s, t1, t2, t2 + retreat_s), (120.0, hold_mm, hold_mm, 120.0))
