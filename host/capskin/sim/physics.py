"""Skin physics: each fabric electrode's capacitance on a planar arm in a scripted world.

Why: the scorer and the virtual board need a signal with a known truth (the reference the
environment gives, the hand's share, the state) to run the real firmware and host against.

Model (units: mm, rad, pF, s), all in the arm's vertical x-z plane:
- an electrode couples to every object as `gain_pf * mean((d0 / (d0 + dist))**order)` over points
  along it (tables and walls are planes; an aluminium block is a box placed and removed with a ramp);
- electrodes on different links couple to each other the same way (pose dependence of Link1 in
  a 1-DOF arm comes from Link2 swinging past it);
- a hand at distance d from an electrode adds `0.55 pF * (12 / (12 + d))**1.5` (paper Fig. 3:
  small at 50 mm, about +0.5 pF just before touch), and a sharp jump to `contact_pf` at d <= 0;
  physiological tremor (8-12 Hz, sub-mm) moves the hand, and modulates pressure in contact;
- pose curves set directly (`PoseBump`: sharp or gentle bumps and edges of a joint angle);
- direction (`direction_frac`, off by default): cable and fabric hysteresis, so a pose reads
  differently going up and going down. Each joint's `DirectionState` (+1 after moving up, -1 after
  moving down) adds `direction_frac / 2 * swing` per electrode, where swing is the electrode's
  pose swing over that joint's scripted range: the up and down sweeps of one pose differ by
  `direction_frac` of the swing (a real FDC2214 recording of a finger sweeping 20-125 degrees:
  about 0.15);
- thermal drift, white noise, and interference spikes that disturb one conversion.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from capskin.sim.physics_paths import DirectionState, HandPath, JointPath
from capskin.sim.physics_world import Arm, Block, Drift, Plane, PoseBump, Spikes, couple_pf

NONE, PROXIMITY, CONTACT = 0, 1, 2
STATE_NAMES = ("none", "proximity", "contact")
PROX_RANGE_MM = 50.0  # paper: proximity level 0 at about 5 cm
HAND_PEAK_PF = 0.55
HAND_D0_MM = 12.0
HAND_RADIUS_MM = 40.0
DIRECTION_RELAX_RAD = 0.15  # travel after a turn over which the cable's state turns over (1/e)
SWING_GRID = 64  # poses per joint range to measure an electrode's pose swing


def hand_pf(d_mm: np.ndarray | float, contact_pf: float) -> np.ndarray:
    """The hand's share of an electrode's capacitance at surface distance d (Fig. 3 shape)."""
    d = np.asarray(d_mm, dtype=float)
    near = HAND_PEAK_PF * (HAND_D0_MM / (HAND_D0_MM + np.maximum(d, 0.0))) ** 1.5
    return np.where(d <= 0.0, contact_pf, np.where(np.isfinite(d), near, 0.0))


@dataclass(frozen=True)
class SkinSample:
    """One sample of every electrode, with the truth the scorer compares against."""

    t_s: float
    c_pf: np.ndarray  # measured electrode capacitance, per electrode
    angles_rad: np.ndarray  # per joint
    ref_pf: np.ndarray  # what the reference should be: everything but the hand, noise, spikes
    human_pf: np.ndarray  # the hand's share
    state: np.ndarray  # int8 per electrode: NONE, PROXIMITY, CONTACT
    moving: bool = False  # any joint between two different keyframes


@dataclass
class SkinSource:
    """A scripted, seeded scenario: `sample(t_s)` for any t, cheap per call.

    Noise is drawn from a generator keyed by (seed, t in µs), so a sample depends only on t and
    the seed; spikes are delivered to the first sample at or after them (one conversion hit),
    which needs the previous sample time, so give increasing t for spikes to land once.
    """

    name: str
    arm: Arm
    world: Sequence[Plane | Block | PoseBump]
    joints: Sequence[JointPath]
    hands: Sequence[HandPath] = ()
    drift: Drift = field(default_factory=Drift)
    spikes: Spikes | None = None
    seed: int = 0
    period_s: float = 0.15
    duration_s: float = 60.0
    description: str = ""
    noise_pf: float = 0.01
    contact_pf: float = 1.8
    tremor_mm: float = 0.4
    direction_frac: float = 0.0  # up/down difference as a fraction of the pose swing (0: none)

    def __post_init__(self) -> None:
        if len(self.joints) != len(self.arm.joint_names):
            raise ValueError(f"{self.name}: {len(self.joints)} joint paths for {self.arm.joint_names}")
        names = self.electrode_names
        for h in self.hands:
            if h.electrode not in names:
                raise ValueError(f"{self.name}: hand aimed at unknown electrode {h.electrode!r}")
        rng = np.random.default_rng([self.seed, 0])
        k = len(names)
        self._noise_scale = rng.uniform(0.8, 1.2, k)
        self._drift_scale = rng.uniform(0.85, 1.15, k)
        self._drift_phase = rng.uniform(0, 2 * math.pi, k)
        self._contact_pf = self.contact_pf * rng.uniform(0.9, 1.1)
        self._tremor_f_hz = rng.uniform(8.0, 12.0, 2)
        self._tremor_phase = rng.uniform(0, 2 * math.pi, 3)
        self._hand_idx = [names.index(h.electrode) for h in self.hands]
        self._last_t: float | None = None
        self._direction = [DirectionState(j, DIRECTION_RELAX_RAD) for j in self.joints]
        self._direction_pf = np.zeros((k, len(self.joints)))
        if self.direction_frac:
            self._direction_pf = self.direction_frac / 2.0 * self.pose_swing_pf()

    # metadata (the contract: names, joints, link of each electrode, period)
    @property
    def electrode_names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.arm.electrodes)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.arm.joint_names

    @property
    def electrode_links(self) -> tuple[str, ...]:
        return tuple(self.arm.links[e.link].name for e in self.arm.electrodes)

    @property
    def env_changes_s(self) -> tuple[tuple[float, float], ...]:
        """(start, complete) of each scripted environment change (a block set down or taken away)."""
        out = set()
        for obj in self.world:
            if isinstance(obj, Block):
                out |= {(t, t + obj.ramp_s) for t in (obj.t_on_s, obj.t_off_s) if 0.0 < t < math.inf}
        return tuple(sorted(out))

    @property
    def env_settled_s(self) -> tuple[float, ...]:
        """When each scripted environment change is complete: the scorer measures the reference
        update delay and the settled reference error from here."""
        return tuple(sorted({done for _, done in self.env_changes_s}))

    @property
    def first_sweep_s(self) -> float:
        """When every joint has first reached both ends of its scripted range (0 for a still arm):
        until then a pose model has not seen the poses, so the reference error is judged after."""
        done = 0.0
        for path in self.joints:
            a, t = np.asarray(path.angle_rad), np.asarray(path.t_s)
            if a.max() == a.min():
                continue
            done = max(done, float(t[np.argmax(a == a.max())]), float(t[np.argmax(a == a.min())]))
        return done

    def angles_rad(self, t_s: float) -> np.ndarray:
        return np.array([j.at(t_s) for j in self.joints], dtype=float)

    def moving(self, t_s: float) -> bool:
        return any(j.moving(t_s) for j in self.joints)

    def pose_pf(self, t_s: np.ndarray, angles_rad: np.ndarray, pts: np.ndarray | None = None) -> np.ndarray:
        """Noise-free capacitance without hand and drift at T times and poses (T x L; pts: the
        arm's geometry there, if already known): self, world, pose curves, other links (T x K)."""
        t = np.asarray(t_s, dtype=float)
        q = np.asarray(angles_rad, dtype=float)
        if pts is None:
            pts = self.arm.geometry_many(q)[0]
        c = np.tile(np.array([e.c_self_pf for e in self.arm.electrodes], dtype=float), (len(t), 1))
        for obj in self.world:
            if isinstance(obj, PoseBump):
                c[:, obj.electrode] += obj.pf(q)
            else:
                c += obj.weights(t)[:, None] * couple_pf(pts, obj)
        return c + self.arm.mutual_pf(pts)

    def pose_swing_pf(self) -> np.ndarray:
        """Per electrode and joint: the range of the pose-dependent capacitance over the joint's
        scripted range (other joints at their first keyframe, the world at t = 0)."""
        q0 = np.array([j.angle_rad[0] for j in self.joints], dtype=float)
        out = np.zeros((len(self.arm.electrodes), len(self.joints)))
        for jn, path in enumerate(self.joints):
            q = np.tile(q0, (SWING_GRID, 1))
            q[:, jn] = np.linspace(min(path.angle_rad), max(path.angle_rad), SWING_GRID)
            c = self.pose_pf(np.zeros(SWING_GRID), q)
            out[:, jn] = c.max(axis=0) - c.min(axis=0)
        return out

    def direction_pf(self, t_s: np.ndarray) -> np.ndarray:
        """The direction effect's share of each electrode's reference at T times (T x K)."""
        t = np.asarray(t_s, dtype=float)
        if not self.direction_frac:
            return np.zeros((len(t), len(self.arm.electrodes)))
        s = np.stack([d.at_many(t) for d in self._direction], axis=1)  # T x L
        return s @ self._direction_pf.T

    def reference_many(
        self, t_s: np.ndarray, angles_rad: np.ndarray, pts: np.ndarray | None = None
    ) -> np.ndarray:
        """Noise-free capacitance without the hand at T times (T x K): pose, direction, drift."""
        t = np.asarray(t_s, dtype=float)
        c = self.pose_pf(t, angles_rad, pts) + self.direction_pf(t)
        drift = np.asarray(self.drift.at(t), dtype=float).reshape(-1, 1)
        wobble = np.sin(2 * math.pi * t[:, None] / 97.0 + self._drift_phase[None, :])
        return c + self._drift_scale[None, :] * drift + self.drift.wobble_pf * wobble

    def reference_pf(self, t_s: float, angles_rad: np.ndarray) -> np.ndarray:
        """Noise-free capacitance without the hand: self, world, other links, direction, drift."""
        return self.reference_many(np.array([t_s]), np.asarray(angles_rad, dtype=float)[None, :])[0]

    def _tremor_mm(self, t_s: float) -> float:
        f, p = self._tremor_f_hz, self._tremor_phase
        return self.tremor_mm * (
            0.6 * math.sin(2 * math.pi * f[0] * t_s + p[0])
            + 0.4 * math.sin(2 * math.pi * f[1] * t_s + p[1])
            + 1.0 * math.sin(2 * math.pi * 0.7 * t_s + p[2])  # slow sway of a hand held "still"
        )

    def _human(self, t_s: float, pts: np.ndarray, centres: np.ndarray, normals: np.ndarray):
        k = len(self.arm.electrodes)
        dist = np.full(k, math.inf)
        touching = np.zeros(k, dtype=bool)
        tremor = self._tremor_mm(t_s)
        for h, kt in zip(self.hands, self._hand_idx, strict=True):
            d = h.at(t_s)
            if not math.isfinite(d):
                continue
            hand_xy = centres[kt] + normals[kt] * (max(d, 0.0) + HAND_RADIUS_MM)
            geo = np.linalg.norm(pts - hand_xy, axis=2).min(axis=1) - HAND_RADIUS_MM
            d_each = np.maximum(geo, 1.0)
            d_each[kt] = d if d <= 0.0 else max(d + tremor, 0.3)
            touching[kt] |= d <= 0.0
            dist = np.minimum(dist, d_each)
        human = hand_pf(np.where(touching, 0.0, dist), self._contact_pf)
        human = np.where(touching, human * (1.0 + 0.04 * tremor / max(self.tremor_mm, 1e-9)), human)
        state = np.where(touching, CONTACT, np.where(dist < PROX_RANGE_MM, PROXIMITY, NONE)).astype(np.int8)
        return human, state

    def _spikes_many(self, t_s: np.ndarray, t_prev_s: float) -> np.ndarray:
        """Spike disturbance per sample (T x K): each spike hits the first sample at or after it,
        after t_prev_s (the sample before the first one)."""
        out = np.zeros((len(t_s), len(self.arm.electrodes)))
        if self.spikes is None or not len(t_s):
            return out
        for t_k, amp in self.spikes.events(self.seed, t_prev_s, float(t_s[-1]), out.shape[1]):
            out[int(np.searchsorted(t_s, t_k, side="left"))] += amp
        return out

    def _noise_pf(self, t_s: float) -> np.ndarray:
        rng = np.random.default_rng([self.seed, 1, int(round(t_s * 1e6))])
        return rng.standard_normal(len(self.arm.electrodes)) * self.noise_pf * self._noise_scale

    def sample(self, t_s: float) -> SkinSample:
        t_prev = self._last_t if self._last_t is not None and self._last_t < t_s else t_s - self.period_s
        tr = record(self, np.array([t_s]), t_prev_s=t_prev)
        return SkinSample(
            t_s, tr.c_pf[0], tr.angles_rad[0], tr.ref_pf[0], tr.human_pf[0], tr.state[0], bool(tr.moving[0])
        )


@dataclass(frozen=True)
class Trace:
    """A whole run of a source at its sample period, as arrays (T samples x K electrodes)."""

    t_s: np.ndarray
    c_pf: np.ndarray
    angles_rad: np.ndarray
    ref_pf: np.ndarray
    human_pf: np.ndarray
    state: np.ndarray
    moving: np.ndarray
    electrode_names: tuple[str, ...]
    joint_names: tuple[str, ...]


def record(source: SkinSource, t_s: np.ndarray | None = None, t_prev_s: float | None = None) -> Trace:
    """Sample a source at its period over its duration (or at the given increasing times), all
    samples at once; the same values as `sample` at each time in turn. t_prev_s: the time of the
    sample before the first (spikes after it land on the first sample; default one period before)."""
    t = np.arange(0.0, source.duration_s, source.period_s) if t_s is None else np.asarray(t_s, dtype=float)
    t = np.atleast_1d(t)
    angles = np.stack([j.at_many(t) for j in source.joints], axis=1)
    moving = np.any(np.stack([j.moving_many(t) for j in source.joints], axis=1), axis=1)
    pts, centres, normals = source.arm.geometry_many(angles)
    ref = source.reference_many(t, angles, pts)
    k = len(source.arm.electrodes)
    human = np.zeros((len(t), k))
    state = np.zeros((len(t), k), dtype=np.int8)
    active = np.zeros(len(t), dtype=bool)
    for h in source.hands:
        active |= (t >= h.t_s[0]) & (t <= h.t_s[-1])
    for i in np.flatnonzero(active):
        human[i], state[i] = source._human(float(t[i]), pts[i], centres[i], normals[i])
    noise = np.array([source._noise_pf(float(x)) for x in t]).reshape(len(t), k)
    first_prev = (float(t[0]) - source.period_s) if t_prev_s is None else t_prev_s
    c = ref + human + noise + source._spikes_many(t, first_prev)
    if len(t):
        source._last_t = float(t[-1])
    return Trace(
        t_s=t,
        c_pf=c,
        angles_rad=angles,
        ref_pf=ref,
        human_pf=human,
        state=state,
        moving=moving,
        electrode_names=source.electrode_names,
        joint_names=source.joint_names,
    )
