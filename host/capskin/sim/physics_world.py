"""The arm and its world for the skin physics: a planar chain of links with electrodes, planes,
blocks, thermal drift and interference spikes (positions in mm in the arm's x-z plane)."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

POINTS_PER_ELECTRODE = 5
SPIKE_CHUNK_S = 10.0


@dataclass(frozen=True)
class Link:
    """A rigid link; `joint` is the index of the joint just before it (None: fixed to the last)."""

    name: str
    length_mm: float
    joint: int | None
    offset_rad: float = 0.0  # angle relative to the previous link at a zero joint angle


@dataclass(frozen=True)
class Electrode:
    """A fabric patch along part of a link, on its +normal side (the side a hand comes from)."""

    name: str
    link: int
    start_frac: float = 0.1
    end_frac: float = 0.9
    c_self_pf: float = 65.9  # to the robot's own ground, cable and fabric: the pose-free part


@dataclass(frozen=True)
class Arm:
    """A planar serial chain starting at base_mm, angles measured from +x."""

    links: tuple[Link, ...]
    electrodes: tuple[Electrode, ...]
    joint_names: tuple[str, ...]
    base_mm: tuple[float, float] = (0.0, 120.0)
    mutual_gain_pf: float = 3.0
    mutual_d0_mm: float = 60.0

    def __post_init__(self) -> None:
        used = [lk.joint for lk in self.links if lk.joint is not None]
        if sorted(used) != list(range(len(self.joint_names))):
            raise ValueError("each joint must move exactly one link")

    def geometry(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Electrode points (K, P, 2), centres (K, 2) and unit normals (K, 2) at a pose."""
        pts, centres, normals = self.geometry_many(np.asarray(angles_rad, dtype=float)[None, :])
        return pts[0], centres[0], normals[0]

    def geometry_many(self, angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`geometry` at T poses (T x L angles): points (T, K, P, 2), centres and normals (T, K, 2)."""
        q = np.asarray(angles_rad, dtype=float)
        origin = np.broadcast_to(np.asarray(self.base_mm, dtype=float), (q.shape[0], 2))
        phi = np.zeros(q.shape[0])
        starts, dirs = [], []
        for lk in self.links:
            phi = phi + lk.offset_rad + (q[:, lk.joint] if lk.joint is not None else 0.0)
            d = np.stack([np.cos(phi), np.sin(phi)], axis=1)
            starts.append(origin)
            dirs.append(d * lk.length_mm)
            origin = origin + d * lk.length_mm
        u = np.linspace(0.0, 1.0, POINTS_PER_ELECTRODE)
        pts = np.empty((q.shape[0], len(self.electrodes), POINTS_PER_ELECTRODE, 2))
        normals = np.empty((q.shape[0], len(self.electrodes), 2))
        for k, e in enumerate(self.electrodes):
            frac = e.start_frac + (e.end_frac - e.start_frac) * u
            pts[:, k] = starts[e.link][:, None, :] + frac[None, :, None] * dirs[e.link][:, None, :]
            d = dirs[e.link] / self.links[e.link].length_mm
            normals[:, k] = np.stack([-d[:, 1], d[:, 0]], axis=1)
        return pts, pts.mean(axis=2), normals

    def mutual_pf(self, pts: np.ndarray) -> np.ndarray:
        """Coupling of each electrode to the electrodes on other links (pose dependent); pts is
        (K, P, 2) or (T, K, P, 2), the result (K,) or (T, K)."""
        many = pts[None] if pts.ndim == 3 else pts
        k = len(self.electrodes)
        out = np.zeros((many.shape[0], k))
        links = [e.link for e in self.electrodes]
        for a in range(k):
            for b in range(k):
                if links[a] == links[b]:
                    continue
                dist = np.linalg.norm(many[:, a, :, None, :] - many[:, b, None, :, :], axis=-1)
                out[:, a] += self.mutual_gain_pf * np.mean(
                    self.mutual_d0_mm / (self.mutual_d0_mm + dist), axis=(1, 2)
                )
        return out[0] if pts.ndim == 3 else out


def _ramp(t_s: float, t0_s: float, ramp_s: float) -> float:
    if t_s <= t0_s:
        return 0.0
    if ramp_s <= 0 or t_s >= t0_s + ramp_s:
        return 1.0
    u = (t_s - t0_s) / ramp_s
    return u * u * (3.0 - 2.0 * u)  # smoothstep: the block is carried in and set down


@dataclass(frozen=True)
class Plane:
    """A table (normal (0, 1)) or wall (normal (1, 0)): distance |p . n - offset|."""

    name: str
    normal: tuple[float, float]
    offset_mm: float
    gain_pf: float
    d0_mm: float = 60.0
    order: int = 1  # a large plane's coupling falls off slowly

    def weight(self, t_s: float) -> float:
        return 1.0

    def weights(self, t_s: np.ndarray) -> np.ndarray:
        return np.ones(len(t_s))

    def distance_mm(self, pts: np.ndarray) -> np.ndarray:
        return np.abs(pts @ np.asarray(self.normal, dtype=float) - self.offset_mm)


@dataclass(frozen=True)
class Block:
    """A box (e.g. the paper's aluminium block), present from t_on to t_off with ramps.

    `y_mm` is its offset out of the arm's plane (outside the motion range)."""

    name: str
    centre_mm: tuple[float, float]
    half_mm: tuple[float, float]
    gain_pf: float
    d0_mm: float = 40.0
    y_mm: float = 0.0
    t_on_s: float = 0.0
    t_off_s: float = math.inf
    ramp_s: float = 3.0
    order: int = 2  # a compact object's coupling falls off faster than a plane's

    def weight(self, t_s: float) -> float:
        return _ramp(t_s, self.t_on_s, self.ramp_s) * (1.0 - _ramp(t_s, self.t_off_s, self.ramp_s))

    def weights(self, t_s: np.ndarray) -> np.ndarray:
        return np.array([self.weight(float(t)) for t in t_s])

    def distance_mm(self, pts: np.ndarray) -> np.ndarray:
        q = np.abs(pts - np.asarray(self.centre_mm)) - np.asarray(self.half_mm)
        inplane = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        return np.hypot(inplane, self.y_mm)


@dataclass(frozen=True)
class PoseBump:
    """A pose-dependent part of one electrode's reference set directly as a curve of the joint
    angles (a fixture, cable loop or machine part the link passes close to in a narrow part of
    its swing), so scenario families can draw sharp and gentle curves of known width and height.

    The curve's argument is `sum(weights[j] * angle[j])` (weights (1, 1) follow a link's absolute
    angle in the planar chain); `width_rad` is the full width at half height of "gauss" and
    "cosine" and the 10-90 % rise of "edge" (an object seen from one side on)."""

    electrode: int
    weights: tuple[float, ...]
    centre_rad: float
    width_rad: float
    amplitude_pf: float
    shape: str = "gauss"  # "gauss", "cosine" (compact raised cosine) or "edge" (logistic step)

    def __post_init__(self) -> None:
        if self.shape not in BUMP_SHAPES:
            raise ValueError(f"PoseBump shape {self.shape!r}; known: {', '.join(BUMP_SHAPES)}")
        if not self.width_rad > 0:
            raise ValueError(f"PoseBump width_rad must be > 0, got {self.width_rad}")

    def pf(self, angles_rad: np.ndarray) -> np.ndarray:
        """This bump's capacitance on its electrode at a pose (L angles) or at T poses (T x L)."""
        q = np.asarray(angles_rad, dtype=float)
        x = q[..., : len(self.weights)] @ np.asarray(self.weights) - self.centre_rad
        if self.shape == "gauss":
            return self.amplitude_pf * np.exp(-4.0 * math.log(2.0) * (x / self.width_rad) ** 2)
        if self.shape == "cosine":
            u = x / self.width_rad  # half height at |u| = 0.5, zero beyond |u| = 1
            return self.amplitude_pf * np.where(np.abs(u) < 1.0, 0.5 * (1.0 + np.cos(np.pi * u)), 0.0)
        z = 2.0 * math.log(9.0) * x / self.width_rad  # logistic: 10 % to 90 % over width_rad
        return self.amplitude_pf / (1.0 + np.exp(-np.clip(z, -50.0, 50.0)))


BUMP_SHAPES = ("gauss", "cosine", "edge")


def couple_pf(pts: np.ndarray, obj: Plane | Block) -> np.ndarray:
    """Per-electrode coupling to one object: gain * mean over points of (d0 / (d0 + dist))**order
    (pts (K, P, 2) or (T, K, P, 2))."""
    dist = obj.distance_mm(pts)
    return obj.gain_pf * np.mean((obj.d0_mm / (obj.d0_mm + dist)) ** obj.order, axis=-1)


@dataclass(frozen=True)
class Drift:
    """Thermal drift: a settling exponential plus a linear trend, and a slow wobble (pF)."""

    total_pf: float = 0.0
    tau_s: float = 300.0
    rate_pf_per_s: float = 0.0
    wobble_pf: float = 0.01

    def at(self, t_s: float | np.ndarray) -> float | np.ndarray:
        """Drift at t (a time or an array of times)."""
        t = np.asarray(t_s, dtype=float)
        settle = self.total_pf * (1.0 - np.exp(-np.maximum(t, 0.0) / self.tau_s)) if self.total_pf else 0.0
        out = settle + self.rate_pf_per_s * t
        return float(out) if np.ndim(out) == 0 else out


@dataclass(frozen=True)
class Spikes:
    """Interference spikes (EMI from drives, ESD): Poisson events, each disturbing one
    conversion on a random subset of electrodes, mostly upwards."""

    rate_hz: float
    amplitude_pf: float = 3.0
    p_electrode: float = 0.7
    p_up: float = 0.7

    def _chunk(self, seed: int, chunk: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng([seed, 7, chunk])
        n = rng.poisson(self.rate_hz * SPIKE_CHUNK_S)
        t = np.sort(rng.uniform(0.0, SPIKE_CHUNK_S, n)) + chunk * SPIKE_CHUNK_S
        hit = rng.random((n, k)) < self.p_electrode
        sign = np.where(rng.random((n, k)) < self.p_up, 1.0, -1.0)
        amp = hit * sign * self.amplitude_pf * rng.uniform(0.5, 1.0, (n, k))
        return t, amp

    def events(self, seed: int, t_prev_s: float, t_s: float, k: int) -> Iterator[tuple[float, np.ndarray]]:
        """Spikes with time in (t_prev_s, t_s]."""
        first = max(int(math.floor(t_prev_s / SPIKE_CHUNK_S)), 0)
        last = int(math.floor(t_s / SPIKE_CHUNK_S))
        for chunk in range(first, last + 1):
            times, amps = self._chunk(seed, chunk, k)
            for t, a in zip(times, amps, strict=True):
                if t_prev_s < t <= t_s:
                    yield float(t), a


def two_link_one_joint(base_mm: Sequence[float] = (0.0, 120.0), link_mm: float = 150.0) -> Arm:
    """The paper's arm (Sec. IV-A): Link1 fixed, one joint, Link2 on it, 150 mm each."""
    return Arm(
        links=(Link("link1", link_mm, None), Link("link2", link_mm, 0)),
        # c_self of Link2 set so that the references at rest are the paper's 68.21 / 68.22 pF (IV-B 1)
        electrodes=(Electrode("link1", 0), Electrode("link2", 1, c_self_pf=65.684)),
        joint_names=("joint1",),
        base_mm=(float(base_mm[0]), float(base_mm[1])),
    )


def chain_arm(n_joints: int, base_mm: Sequence[float] = (0.0, 120.0)) -> Arm:
    """The arm of a scenario with 1-3 joints: one joint is the paper's arm (Link1 fixed), two is
    `two_link_two_joint`, three adds a 100 mm Link3 on joint3; one electrode per link."""
    if n_joints == 1:
        return two_link_one_joint(base_mm)
    if n_joints == 2:
        return two_link_two_joint(base_mm)
    if n_joints == 3:
        return Arm(
            links=(Link("link1", 150.0, 0), Link("link2", 150.0, 1), Link("link3", 100.0, 2)),
            electrodes=(Electrode("link1", 0), Electrode("link2", 1), Electrode("link3", 2)),
            joint_names=("joint1", "joint2", "joint3"),
            base_mm=(float(base_mm[0]), float(base_mm[1])),
        )
    raise ValueError(f"chain_arm: 1 to 3 joints, got {n_joints}")


def two_link_two_joint(base_mm: Sequence[float] = (0.0, 120.0), link_mm: float = 150.0) -> Arm:
    """A 2-DOF variant: joint1 turns Link1 (and all after), joint2 turns Link2."""
    return Arm(
        links=(Link("link1", link_mm, 0), Link("link2", link_mm, 1)),
        electrodes=(Electrode("link1", 0), Electrode("link2", 1)),
        joint_names=("joint1", "joint2"),
        base_mm=(float(base_mm[0]), float(base_mm[1])),
    )
