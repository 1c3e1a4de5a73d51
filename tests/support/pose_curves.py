"""Generated pose curves for the pose model's tests and tools/measure_pose_basis.py.

A curve is a joint path (each joint a sine sweep of its own swing, centre and frequency) and the
capacitance of one electrode along it: a smooth pose term, Gaussian bumps of one joint (width =
2 sigma), optionally a bump of two joints together (the link's environment depends on both), and
optionally the direction effect (cable/fabric hysteresis): each joint's play-type state (+1 after
moving up, -1 after moving down, turning over within `relax_rad` of travel) times half of
`direction_frac` of the pose swing, so up and down sweeps differ by `direction_frac` of the swing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FREQS = (1.0, 1.37, 1.71)  # sweeps per cycle per joint: the path visits many joint combinations


@dataclass(frozen=True)
class Bump:
    joints: tuple[int, ...]  # one joint, or two for a bump of both together
    centre_rad: tuple[float, ...]
    width_rad: tuple[float, ...]  # 2 sigma per joint
    amplitude_pf: float

    def pf(self, q: np.ndarray) -> np.ndarray:
        parts = zip(self.joints, self.centre_rad, self.width_rad, strict=True)
        z = sum(((q[:, j] - m) / (0.5 * w)) ** 2 for j, m, w in parts)
        return self.amplitude_pf * np.exp(-0.5 * z)


@dataclass(frozen=True)
class CurveSpec:
    half_swing_rad: np.ndarray  # (L,)
    centre_rad: np.ndarray
    phase: np.ndarray
    slope_pf_rad: np.ndarray
    bumps: tuple[Bump, ...]
    noise_pf: float
    direction_frac: float = 0.0
    relax_rad: float = 0.1
    step_rad: float = 0.01  # largest joint travel per sample
    wobble: float = 0.0  # per-cycle swing change (fraction): later cycles are off the first path
    c0_pf: float = 68.0
    freqs: tuple[float, ...] = field(default=FREQS)

    @property
    def n_joints(self) -> int:
        return int(self.half_swing_rad.size)

    def path(self, cycles: float, rng: np.random.Generator | None = None) -> np.ndarray:
        """(n, L) joint angles over `cycles` sweeps of joint 0 (one cycle: every joint end to end)."""
        f = np.array(self.freqs[: self.n_joints])
        per_cycle = 4 * float(np.max(self.half_swing_rad * f)) * np.pi / 2 / self.step_rad
        n = max(200, int(np.ceil(per_cycle * cycles)))
        s = np.linspace(0.0, cycles, n)
        swing = np.ones((n, self.n_joints))
        if self.wobble and rng is not None:
            per = 1 + self.wobble * rng.uniform(-1, 1, (int(np.ceil(cycles)) + 1, self.n_joints))
            swing = per[np.minimum(s.astype(int), per.shape[0] - 1)]
            swing[s < 1] = 1.0  # the first cycle is the nominal path
        return self.centre_rad + self.half_swing_rad * swing * np.sin(self.phase + 2 * np.pi * np.outer(s, f))

    def pose_pf(self, q: np.ndarray) -> np.ndarray:
        c = self.c0_pf + (q - self.centre_rad) @ self.slope_pf_rad
        for b in self.bumps:
            c = c + b.pf(q)
        return c

    def truth_pf(self, q: np.ndarray) -> np.ndarray:
        """Noise-free capacitance along the path q (direction effect from the path's history)."""
        c = self.pose_pf(q)
        if self.direction_frac:
            swing = np.ptp(self.pose_pf(self.path(1.0)))
            c = c + 0.5 * self.direction_frac * swing * direction_states(q, self.relax_rad).sum(axis=1)
        return c


def direction_states(q: np.ndarray, relax_rad: float) -> np.ndarray:
    """The play-type direction state of each joint along the path (independent of the model's)."""
    out = np.zeros_like(q)
    s = np.zeros(q.shape[1])
    for i in range(1, q.shape[0]):
        dq = q[i] - q[i - 1]
        s = np.sign(dq) + (s - np.sign(dq)) * np.exp(-np.abs(dq) / relax_rad)
        out[i] = s
    return out


def random_spec(
    rng: np.random.Generator,
    n_joints: int,
    *,
    coupled: bool = False,
    direction_frac: float = 0.0,
    relax_rad: float = 0.1,
    wobble: float = 0.0,
) -> CurveSpec:
    """Swings +-0.05..+-pi (log-uniform), centred anywhere they fit in -pi..pi; 1-2 bumps of width
    0.1-1 rad and |amplitude| <= 3 pF inside the swing; noise 0.01-0.05 pF."""
    half = np.exp(rng.uniform(np.log(0.05), np.log(np.pi), n_joints))
    centre = rng.uniform(-np.pi + half, np.pi - half)
    bumps = []
    for _ in range(int(rng.integers(1, 3))):
        j = int(rng.integers(0, n_joints))
        bumps.append(
            Bump(
                (j,),
                (float(centre[j] + rng.uniform(-1, 1) * half[j]),),
                (float(rng.uniform(0.1, 1.0)),),
                float(rng.uniform(-3, 3)),
            )
        )
    if coupled and n_joints >= 2:
        j = tuple(int(x) for x in rng.choice(n_joints, 2, replace=False))
        bumps.append(
            Bump(
                j,
                tuple(float(centre[x] + rng.uniform(-0.7, 0.7) * half[x]) for x in j),
                tuple(float(max(0.3, half[x])) for x in j),
                float(rng.uniform(1, 3)),
            )
        )
    return CurveSpec(
        half_swing_rad=half,
        centre_rad=centre,
        phase=rng.uniform(0, 2 * np.pi, n_joints),
        slope_pf_rad=rng.normal(0, 0.3, n_joints),
        bumps=tuple(bumps),
        noise_pf=float(rng.uniform(0.01, 0.05)),
        direction_frac=direction_frac,
        relax_rad=relax_rad,
        wobble=wobble,
    )
