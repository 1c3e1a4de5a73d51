"""Recent joint samples on the host clock, interpolated to each frame's time, with staleness.

A frame older than the oldest sample, newer than the newest by more than `max_age_s`, or between
two samples further apart than `max_age_s` gets stale joints: the pose model pauses and the outputs
are marked degraded (never cleared).
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

# A sample stamped with the frame's own time can come back a fraction of a microsecond later: a
# ROS 2 header keeps (sec, nanosec) and a float64 at today's epoch resolves ~0.24 us, so the
# round trip of a `--profile ros2` recording moved the first frame's joints "after" the frame.
STAMP_TOL_S = 1e-6


@dataclass(frozen=True)
class JointState:
    angles_rad: np.ndarray | None  # None when no sample exists at all
    age_s: float  # time from the nearest sample used to the query time (inf if none)
    stale: bool


class JointBuffer:
    """Bounded, time-ordered joint samples; `at(t_s)` interpolates linearly, never extrapolates."""

    def __init__(self, n_joints: int, max_age_s: float, capacity: int = 4096) -> None:
        self.n_joints = n_joints
        self.max_age_s = max_age_s
        self._t: deque[float] = deque(maxlen=capacity)
        self._q: deque[np.ndarray] = deque(maxlen=capacity)
        self.n_pushed = 0
        self.n_out_of_order = 0

    def __len__(self) -> int:
        return len(self._t)

    def push(self, t_s: float, angles_rad) -> None:
        """Add one sample; a sample older than the newest is dropped and counted."""
        q = np.asarray(angles_rad, dtype=np.float64)
        if q.shape != (self.n_joints,):
            raise ValueError(f"joint sample has {q.size} angles, expected {self.n_joints}")
        if not all(map(math.isfinite, q.tolist())):  # (np.isfinite(q).all(): ~1.5 µs for a few joints)
            raise ValueError("joint sample has a non-finite angle")
        if self._t and t_s <= self._t[-1]:
            self.n_out_of_order += 1
            return
        self._t.append(float(t_s))
        self._q.append(q)
        self.n_pushed += 1

    def newest_t_s(self) -> float | None:
        return self._t[-1] if self._t else None

    def at(self, t_s: float) -> JointState:
        if not self._t:
            return JointState(None, float("inf"), True)
        ts = self._t
        if t_s >= ts[-1]:
            age = t_s - ts[-1]
            return JointState(self._q[-1], age, age > self.max_age_s)
        if t_s < ts[0]:  # before the first sample: stale, unless by no more than a stamp's rounding
            early = ts[0] - t_s
            return JointState(self._q[0], early, early > STAMP_TOL_S)
        i = bisect.bisect_right(ts, t_s)  # ts[i-1] <= t_s < ts[i]
        t0, t1 = ts[i - 1], ts[i]
        w = (t_s - t0) / (t1 - t0)
        q = self._q[i - 1] + w * (self._q[i] - self._q[i - 1])
        age = min(t_s - t0, t1 - t_s)
        return JointState(q, age, (t1 - t0) > self.max_age_s)
