"""The paper's experiments (Sec. IV-B, Figs. 12 and 13) as scripted scenarios.

Times follow the paper's text where it gives them (Fig. 12a: hand from 46.5 s, contact at
55.6 s; Fig. 12b: block fixed at 98.2 s; ...). Fig. 13 (c) and (f) are the capacitance-against-
pose panels of the same runs as (a), (d) and (b)/(e); `capskin plot` draws them.
"""

from __future__ import annotations

from capskin.sim.physics import SkinSource
from capskin.sim.physics_paths import HandPath, JointPath, approach_touch, joint_path, sweep
from capskin.sim.physics_world import Drift, two_link_one_joint
from capskin.sim.scenarios_base import PAPER_PERIOD_S, Scenario, aluminium_block, paper_world

SWEEP_LO_RAD, SWEEP_HI_RAD, SWEEP_PERIOD_S = -0.8, 0.8, 12.0
MILD_DRIFT = Drift(total_pf=0.05, tau_s=400.0)


def _standstill(name: str, seed: int, duration_s: float, hands=(), blocks=(), desc: str = "") -> SkinSource:
    return SkinSource(
        name=name,
        arm=two_link_one_joint(),
        world=[*paper_world(), *blocks],
        joints=[JointPath.hold(0.0)],
        hands=list(hands),
        drift=MILD_DRIFT,
        seed=seed,
        period_s=PAPER_PERIOD_S,
        duration_s=duration_s,
        description=desc,
    )


def _working(name: str, seed: int, duration_s: float, hands=(), blocks=(), desc: str = "") -> SkinSource:
    """The arm sweeps joint1 from 5 s on (the pose model learns the fixed world first)."""
    keys = sweep(5.0, duration_s - 2.0, SWEEP_LO_RAD, SWEEP_HI_RAD, SWEEP_PERIOD_S, 0.0)
    return SkinSource(
        name=name,
        arm=two_link_one_joint(),
        world=[*paper_world(), *blocks],
        joints=[joint_path(keys)],
        hands=list(hands),
        drift=MILD_DRIFT,
        seed=seed,
        period_s=PAPER_PERIOD_S,
        duration_s=duration_s,
        description=desc,
    )


def _touches(
    electrode: str, starts_s: tuple[float, ...], approach_s: float, touch_s: float
) -> list[HandPath]:
    return [approach_touch(electrode, t, approach_s, touch_s, retreat_s=1.5, from_mm=80.0) for t in starts_s]


def fig12a(seed: int) -> SkinSource:
    hand = approach_touch("link1", 46.5, 55.6 - 46.5, 10.0, retreat_s=2.0, from_mm=60.0)
    return _standstill("fig12a", seed, 75.0, [hand], desc="standstill, slow approach and contact on Link1")


def fig12b(seed: int) -> SkinSource:
    block = aluminium_block(75.0, 90.0, 98.2 - 90.0)
    return _standstill("fig12b", seed, 130.0, blocks=[block], desc="standstill, block placed under Link1")


def fig12c(seed: int) -> SkinSource:
    hand = approach_touch("link2", 23.8, 32.1 - 23.8, 10.0, retreat_s=2.0, from_mm=60.0)
    return _standstill("fig12c", seed, 55.0, [hand], desc="standstill, slow approach and contact on Link2")


def fig12d(seed: int) -> SkinSource:
    block = aluminium_block(225.0, 60.0, 68.9 - 60.0)
    return _standstill("fig12d", seed, 100.0, blocks=[block], desc="standstill, block placed under Link2")


def fig13a(seed: int) -> SkinSource:
    hands = _touches("link1", (40.0, 70.0, 100.0, 125.0), 4.0, 3.0)
    return _working("fig13a", seed, 150.0, hands, desc="arm sweeping, repeated contact on Link1")


def fig13d(seed: int) -> SkinSource:
    hands = _touches("link2", (40.0, 70.0, 100.0, 125.0), 4.0, 3.0)
    return _working("fig13d", seed, 150.0, hands, desc="arm sweeping, repeated contact on Link2")


def fig13be(seed: int) -> SkinSource:
    block = aluminium_block(300.0, 60.0, 4.0, y_mm=60.0, gain_pf=8.0)
    return _working(
        "fig13be", seed, 150.0, blocks=[block], desc="arm sweeping, block placed outside the motion range"
    )


PAPER_SCENARIOS = [
    Scenario("fig12a", "standstill: approach and contact on Link1", fig12a, "Fig. 12a"),
    Scenario("fig12b", "standstill: reference update after a block under Link1", fig12b, "Fig. 12b"),
    Scenario("fig12c", "standstill: approach and contact on Link2", fig12c, "Fig. 12c"),
    Scenario("fig12d", "standstill: reference update after a block under Link2", fig12d, "Fig. 12d"),
    Scenario("fig13a", "moving: repeated approach and contact on Link1", fig13a, "Fig. 13a, c"),
    Scenario("fig13d", "moving: repeated approach and contact on Link2", fig13d, "Fig. 13d, f"),
    Scenario("fig13be", "moving: block placed outside the motion range, model refit", fig13be, "Fig. 13b, e"),
]
