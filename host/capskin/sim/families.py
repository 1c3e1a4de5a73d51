"""Scenario families: `draw(family, seed)` gives a randomised scenario, the same for the same seed.

Why: single scripted scenarios have gentle pose curves and their bounds were set on them; a family
draws the conditions a new arm brings (issue 12 item 4) so a score is a distribution over seeds.
Every range below is the family's definition, drawn uniformly (log-uniformly for scales), never
tuned to a seed:

- 1-3 joints (`chain_arm`), sampling every 10 ms or 150 ms, noise 0.01-0.05 pF;
- per joint a swing of +-0.05 rad to +-pi centred anywhere in -pi..pi; moves between the ends (or
  to a point inside) at a peak speed of 0.1-3 rad/s, pauses of 0.5-8 s; the first sweep covers
  the whole range;
- pose curves per electrode: 0-2 bumps or edges (`PoseBump`) of a joint angle or of the link's
  absolute angle, width 0.1-1 rad, amplitude 0.1-3 pF (one in five negative), over the geometric
  world (table, wall, the other links);
- hands: 2-5 touches (0.5-3 s) with the onset during a move, at a turn point or in a pause, and
  1-2 hovers 2-10 mm from the skin, after the first sweep;
- 0-2 blocks set down out of the arm's plane, some taken away again, while the arm moves;
- drift (60 % of seeds), spikes (35 %), the direction effect at 10-20 % of the swing (70 %).

Families: `moving` (the arm moves nearly all the time), `still` (one random pose throughout),
`mixed` (moving phases and still phases of 5-30 s alternate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from capskin.sim.physics import SkinSource
from capskin.sim.physics_paths import HandPath, JointPath, approach_touch, hold_near, joint_path
from capskin.sim.physics_world import BUMP_SHAPES, Block, Drift, PoseBump, Spikes, chain_arm
from capskin.sim.scenarios_base import paper_world

FAMILIES: dict[str, str] = {
    "moving": "the arm moves nearly all the time: sweeps, partial moves, short pauses",
    "still": "the arm stands at one random pose: touches, hovers, blocks, drift, spikes",
    "mixed": "moving and still phases of 5-30 s alternate; touches in both",
}
PERIODS_S = (0.01, 0.15)
SPEED_RAD_S = (0.1, 3.0)
HALF_SWING_RAD = (0.05, math.pi)
BUMP_WIDTH_RAD = (0.1, 1.0)
BUMP_PF = (0.1, 3.0)
DIRECTION_FRAC = (0.10, 0.20)
START_STILL_S = (3.0, 6.0)  # every scenario starts still: devices calibrate, baselines initialise
MAX_WAIT_S = 30.0  # a hand waits at most this long for its kind of moment (else: any time)


@dataclass(frozen=True)
class Draw:
    """What a seed drew, for the report of failing seeds and the tests of the family's ranges."""

    family: str
    seed: int
    period_s: float
    n_joints: int
    lo_rad: tuple[float, ...]
    hi_rad: tuple[float, ...]
    speeds_rad_s: tuple[float, ...]  # peak speed of every move, all joints
    pauses_s: tuple[float, ...]
    bumps: tuple[PoseBump, ...]
    touch_kinds: tuple[str, ...]  # "moving", "turn", "pause", "still" or "any" per touch
    hovers: int
    blocks: int
    drift_pf: float
    spikes_hz: float
    direction_frac: float
    noise_pf: float
    duration_s: float
    first_sweep_s: float
    hands: tuple[HandPath, ...] = field(default=(), repr=False)

    def summary(self) -> str:
        """One line: the features that make a seed hard."""
        swing = " ".join(
            f"{(h - lo) / 2:.2f}@{(h + lo) / 2:+.2f}" for lo, h in zip(self.lo_rad, self.hi_rad, strict=True)
        )
        widths = [b.width_rad for b in self.bumps]
        parts = [
            f"{self.n_joints}j",
            f"{self.period_s * 1e3:.0f} ms",
            f"swing {swing} rad",
            f"speed {min(self.speeds_rad_s, default=0):.2f}-{max(self.speeds_rad_s, default=0):.2f}",
            f"{len(self.bumps)} bumps" + (f" (width >= {min(widths):.2f})" if widths else ""),
            f"touches {','.join(self.touch_kinds) or '-'}",
            f"{self.blocks} blocks",
        ]
        if self.drift_pf:
            parts.append(f"drift {self.drift_pf:.2f} pF")
        if self.spikes_hz:
            parts.append(f"spikes {self.spikes_hz:.2f}/s")
        if self.direction_frac:
            parts.append(f"direction {self.direction_frac:.2f}")
        return ", ".join(parts)


def names() -> list[str]:
    return list(FAMILIES)


def describe() -> str:
    return "\n".join(f"{name:12s} {text}" for name, text in FAMILIES.items())


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


@dataclass
class _Motion:
    """One joint's keyframes as they are drawn, with the times the hands can aim at."""

    keys: list[tuple[float, float]]
    speeds: list[float] = field(default_factory=list)
    pauses: list[tuple[float, float]] = field(default_factory=list)  # (start, end)
    moves: list[tuple[float, float]] = field(default_factory=list)  # (start, end)
    turns: list[float] = field(default_factory=list)

    @property
    def t(self) -> float:
        return self.keys[-1][0]

    @property
    def angle(self) -> float:
        return self.keys[-1][1]

    def move(self, rng: np.random.Generator, target: float, typical_rad_s: float) -> None:
        speed = float(np.clip(typical_rad_s * rng.uniform(0.7, 1.4), *SPEED_RAD_S))
        dur = max(0.5 * math.pi * abs(target - self.angle) / speed, 0.05)  # cosine blend: peak speed
        self.speeds.append(speed)
        self.moves.append((self.t, self.t + dur))
        self.keys.append((self.t + dur, target))
        self.turns.append(self.t)

    def hold(self, dur_s: float, pause: bool = True) -> None:
        if pause:
            self.pauses.append((self.t, self.t + dur_s))
        self.keys.append((self.t + dur_s, self.angle))


def _moves_until(
    rng: np.random.Generator, m: _Motion, t_end: float, lo: float, hi: float, typical: float
) -> None:
    """Moves to the far end (70 %) or a point inside, some followed by a pause, until t_end."""
    while m.t < t_end:
        far = hi if abs(m.angle - lo) < abs(m.angle - hi) else lo
        m.move(rng, far if rng.random() < 0.7 else float(rng.uniform(lo, hi)), typical)
        if rng.random() < 0.3:
            m.hold(float(rng.uniform(0.5, 8.0)))


def _joint(rng: np.random.Generator, family: str, t0: float, tail_s: float) -> tuple[_Motion, float, float]:
    """One joint's motion, its range (lo, hi)."""
    half = _log_uniform(rng, *HALF_SWING_RAD)
    centre = float(rng.uniform(-(math.pi - half), math.pi - half))
    lo, hi = centre - half, centre + half
    typical = _log_uniform(rng, *SPEED_RAD_S)
    if family == "still":
        pose = float(rng.uniform(-math.pi, math.pi))
        return _Motion([(0.0, pose), (t0 + tail_s, pose)]), pose, pose
    m = _Motion([(0.0, centre), (t0, centre)])
    first, second = (lo, hi) if rng.random() < 0.5 else (hi, lo)
    m.move(rng, first, typical)  # the first sweep: the whole range
    m.move(rng, second, typical)
    t_end = m.t + tail_s
    if family == "moving":
        _moves_until(rng, m, t_end, lo, hi, typical)
    else:  # mixed: still phases and moving phases alternate
        while m.t < t_end:
            m.hold(float(rng.uniform(5.0, 30.0)))
            _moves_until(rng, m, min(m.t + float(rng.uniform(5.0, 25.0)), t_end), lo, hi, typical)
    return m, lo, hi


def _bumps(
    rng: np.random.Generator, n_electrodes: int, n_joints: int, lo: np.ndarray, hi: np.ndarray
) -> list[PoseBump]:
    """0-2 bumps per electrode over an argument it plausibly depends on."""
    out = []
    for k in range(n_electrodes):
        own = max(k - 1, 0) if n_joints == 1 else min(k, n_joints - 1)  # the joint moving its link
        for _ in range(int(rng.choice(3, p=[0.3, 0.5, 0.2]))):
            w = np.zeros(n_joints)
            if rng.random() < 0.5:
                w[: own + 1] = 1.0  # the link's absolute angle
            else:
                w[int(rng.integers(0, own + 1))] = 1.0  # one joint (a cable through it)
            a_lo, a_hi = float(w @ lo), float(w @ hi)
            amp = _log_uniform(rng, *BUMP_PF) * (-1.0 if rng.random() < 0.2 else 1.0)
            out.append(
                PoseBump(
                    electrode=k,
                    weights=tuple(float(x) for x in w),
                    centre_rad=float(rng.uniform(a_lo, a_hi)) if a_hi > a_lo else a_lo,
                    width_rad=_log_uniform(rng, *BUMP_WIDTH_RAD),
                    amplitude_pf=amp,
                    shape=str(rng.choice(BUMP_SHAPES, p=[0.5, 0.25, 0.25])),
                )
            )
    return out


def _hands(
    rng: np.random.Generator,
    family: str,
    motions: list[_Motion],
    electrodes: tuple[str, ...],
    t0: float,
    t1: float,
) -> tuple[list[HandPath], list[str], int]:
    """Touches aimed at moves, turn points and pauses, and hovers, one at a time from t0 to t1."""
    anchors: dict[str, list[float]] = {"moving": [], "turn": [], "pause": [], "still": []}
    for m in motions:
        anchors["moving"] += [float(rng.uniform(a, b)) for a, b in m.moves if b - a > 0.3]
        anchors["turn"] += m.turns
        anchors["pause"] += [float(rng.uniform(a, max(a, b - 1.0))) for a, b in m.pauses if b - a > 1.5]
        anchors["still"] += [float(rng.uniform(a + 1.0, b - 4.0)) for a, b in m.pauses if b - a >= 5.0]
    kinds = {"still": ["still"], "moving": ["moving", "turn", "pause"]}.get(
        family, ["moving", "turn", "pause", "still"]
    )
    n_touch, n_hover = int(rng.integers(2, 6)), int(rng.integers(1, 3))
    rest = ["touch"] * (n_touch - 1) + ["hover"] * (n_hover - 1)
    rng.shuffle(rest)
    plan = [*rng.permutation(["touch", "hover"]), *rest]  # at least one of each comes first
    hands: list[HandPath] = []
    touch_kinds: list[str] = []
    hovers = 0
    cursor = t0
    for what in plan:
        approach = float(rng.uniform(1.0, 4.0))
        kind = str(rng.choice(kinds))
        electrode = str(rng.choice(electrodes))
        touch_s, from_mm = float(rng.uniform(0.5, 3.0)), float(rng.uniform(60.0, 120.0))
        hover_mm, hover_s = float(rng.uniform(2.0, 10.0)), float(rng.uniform(2.0, 6.0))
        free = cursor + approach + float(rng.uniform(0.0, 3.0))
        aimed = [t for t in anchors[kind] if cursor + approach < t < cursor + approach + MAX_WAIT_S]
        if family == "still":
            aimed = [free]
        for onset in ([min(aimed)] if aimed else []) + [free]:  # the moment aimed at, else any time
            if what == "touch":
                path = approach_touch(electrode, onset - approach, approach, touch_s, from_mm=from_mm)
            else:
                path = hold_near(electrode, onset - approach, approach, hover_mm, hover_s)
            if path.end_s <= t1:
                break
        else:
            continue  # does not fit before the end: the next (shorter or other) event may
        hands.append(path)
        if what == "touch":
            touch_kinds.append(kind if aimed and onset == min(aimed) else "any")
        else:
            hovers += 1
        cursor = path.end_s + float(rng.uniform(2.0, 6.0))
    return hands, touch_kinds, hovers


def _blocks(rng: np.random.Generator, t0: float, t1: float) -> list[Block]:
    """0-2 blocks on the table out of the arm's plane, set down (and some taken away) from t0."""
    out = []
    for i in range(int(rng.choice(3, p=[0.4, 0.4, 0.2]))):
        if t1 - t0 < 10.0:
            break
        t_on = float(rng.uniform(t0, t1 - 10.0))
        off = t_on + float(rng.uniform(15.0, 40.0)) if rng.random() < 0.6 else math.inf
        out.append(
            Block(
                f"block{i}",
                centre_mm=(float(rng.uniform(50.0, 400.0)), 40.0),
                half_mm=(40.0, 25.0),
                gain_pf=float(rng.uniform(2.0, 8.0)),
                y_mm=float(rng.uniform(40.0, 100.0)),
                t_on_s=t_on,
                t_off_s=off if off < t1 else math.inf,
                ramp_s=float(rng.uniform(1.0, 4.0)),
            )
        )
    return out


def draw(family: str, seed: int) -> tuple[Draw, SkinSource]:
    """The seed's scenario of the family and what was drawn (KeyError names the families)."""
    if family not in FAMILIES:
        raise KeyError(f"unknown family {family!r}; known: {', '.join(FAMILIES)}")
    rng = np.random.default_rng([seed, 12, list(FAMILIES).index(family)])
    n_joints = int(rng.integers(1, 4))
    period_s = float(rng.choice(PERIODS_S))
    arm = chain_arm(n_joints)
    t0 = float(rng.uniform(*START_STILL_S))
    tail_s = float(rng.uniform(40.0, 80.0))
    drawn = [_joint(rng, family, t0, tail_s) for _ in range(n_joints)]
    motions = [m for m, _, _ in drawn]
    lo = np.array([a for _, a, _ in drawn])
    hi = np.array([b for _, _, b in drawn])
    end = max(m.t for m in motions)
    for m in motions:  # every joint holds its last pose to the end
        if m.t < end:
            m.hold(end - m.t, pause=False)
    joints: list[JointPath] = [joint_path(m.keys) for m in motions]
    duration_s = end + 2.0
    electrodes = tuple(e.name for e in arm.electrodes)
    bumps = _bumps(rng, len(electrodes), n_joints, lo, hi)
    probe = SkinSource("probe", arm, [], joints, seed=seed)
    learnt_s = max(probe.first_sweep_s, t0)
    hands, touch_kinds, hovers = _hands(rng, family, motions, electrodes, learnt_s + 1.0, duration_s - 1.0)
    blocks = _blocks(rng, learnt_s + 1.0, duration_s)
    drift = Drift()
    if rng.random() < 0.6:
        rate = float(rng.uniform(0.0, 0.002)) if rng.random() < 0.3 else 0.0
        drift = Drift(_log_uniform(rng, 0.05, 1.5), float(rng.uniform(60.0, 400.0)), rate)
    spikes = (
        Spikes(float(rng.uniform(0.05, 0.3)), float(rng.uniform(1.0, 3.0))) if rng.random() < 0.35 else None
    )
    direction = float(rng.uniform(*DIRECTION_FRAC)) if rng.random() < 0.7 else 0.0
    noise_pf = float(rng.uniform(0.01, 0.05))
    record = Draw(
        family=family,
        seed=seed,
        period_s=period_s,
        n_joints=n_joints,
        lo_rad=tuple(float(x) for x in lo),
        hi_rad=tuple(float(x) for x in hi),
        speeds_rad_s=tuple(s for m in motions for s in m.speeds),
        pauses_s=tuple(b - a for m in motions for a, b in m.pauses),
        bumps=tuple(bumps),
        touch_kinds=tuple(touch_kinds),
        hovers=hovers,
        blocks=len(blocks),
        drift_pf=drift.total_pf,
        spikes_hz=spikes.rate_hz if spikes else 0.0,
        direction_frac=direction,
        noise_pf=noise_pf,
        duration_s=duration_s,
        first_sweep_s=learnt_s,
        hands=tuple(hands),
    )
    source = SkinSource(
        name=f"{family}:{seed}",
        arm=arm,
        world=[*paper_world(), *bumps, *blocks],
        joints=joints,
        hands=hands,
        drift=drift,
        spikes=spikes,
        seed=seed,
        period_s=period_s,
        duration_s=duration_s,
        description=record.summary(),
        noise_pf=noise_pf,
        direction_frac=direction,
    )
    return record, source


def build(family: str, seed: int) -> SkinSource:
    """A fresh source for the seed of the family (sources keep state: build one per run)."""
    return draw(family, seed)[1]
