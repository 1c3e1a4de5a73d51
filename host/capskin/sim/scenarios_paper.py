"""The paper's experiments (Sec. IV-B, Figs. 12 and 13) as scripted scenarios.

Each docstring quotes the paper's sentence the scenario follows and says where it has to assume
what the text leaves open (the figures themselves are not available). Fig. 13 (c) and (f) are the
capacitance-against-pose panels of the same runs as (a), (d) and (b)/(e); `capskin plot` draws them.
Sampling at the paper's "about 0.15 s" (Sec. IV-A), so Table I's n = 100 is a 15 s window.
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


def working(name: str, seed: int, duration_s: float, hands=(), blocks=(), desc: str = "") -> SkinSource:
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
    """Paper IV-B 1: "the reference capacitance was 68.21 pF ... the human hand approached the Link1
    from 46.5 s to 55.6 s ... After 55.6 s, the human hand was contacting the sensor of Link1".
    Faithful in times and reference (68.22 pF here). Assumed: the hand starts at 60 mm ("at a
    proximity of 0, the human hand is about 5 cm away"), stays 10 s and leaves over 2 s."""
    hand = approach_touch("link1", 46.5, 55.6 - 46.5, 10.0, retreat_s=2.0, from_mm=60.0)
    return _standstill("fig12a", seed, 75.0, [hand], desc="standstill, slow approach and contact on Link1")


def fig12b(seed: int) -> SkinSource:
    """Paper IV-B 2: "the environment was first changed and then fixed at 98.2 s. At 112.5 s, the
    measured electrostatic capacitance value satisfied Eq. (9), and the system updated the
    electrostatic capacitance measured after 98.2 s as a new reference value."  The block is fixed
    at 98.2 s; the paper's update comes 14.3 s later (its n = 100 window at ~0.15 s). Assumed (the
    text does not say): the change starts at 90 s (the block is carried in and set down over 8.2 s)
    and raises Link1 by ~0.8 pF (over c_max, under c_touch: the paper reports no contact)."""
    block = aluminium_block(75.0, 90.0, 98.2 - 90.0)
    return _standstill("fig12b", seed, 130.0, blocks=[block], desc="standstill, block placed under Link1")


def fig12c(seed: int) -> SkinSource:
    """Paper IV-B 1: "The reference capacitance was 68.22 pF and it was based on the measurement
    result before 23.8 s. The human hand approached Link2 from 23.8 s to 32.1 s, and after 32.1 s,
    the hand got into contact". Faithful in times and reference; hand start and stay as Fig. 12a."""
    hand = approach_touch("link2", 23.8, 32.1 - 23.8, 10.0, retreat_s=2.0, from_mm=60.0)
    return _standstill("fig12c", seed, 55.0, [hand], desc="standstill, slow approach and contact on Link2")


def fig12d(seed: int) -> SkinSource:
    """Paper IV-B 2: "The measured electrostatic capacitance value satisfied Eq. (9) at 83.3 s, and
    the system updated the electrostatic capacitance measured after 68.9 s as a new reference
    value."  The block is fixed at 68.9 s; the paper's update comes 14.4 s later. Assumed as in
    Fig. 12b: the change starts at 60 s and raises Link2 by ~0.8 pF."""
    block = aluminium_block(225.0, 60.0, 68.9 - 60.0)
    return _standstill("fig12d", seed, 100.0, blocks=[block], desc="standstill, block placed under Link2")


def fig13a(seed: int) -> SkinSource:
    """Paper IV-B 3: "The human hand approached and got into contact with Link1 several times ...
    there were no false alarms when there was nothing approaching". The arm sweeps from 5 s ("the
    environment is kept a few seconds after the robot arm starts moving"); four touches from 40 s.
    Link1's own reference moves only with Link2 swinging past it (the paper: Link2 "changed more")."""
    hands = _touches("link1", (40.0, 70.0, 100.0, 125.0), 4.0, 3.0)
    return working("fig13a", seed, 150.0, hands, desc="arm sweeping, repeated contact on Link1")


def fig13d(seed: int) -> SkinSource:
    """Paper IV-B 3: "In the case of Link2 ... the measured capacitance changed more than was the case
    for Link1 because of the movement of the robot arm". As Fig. 13a, the touches on Link2."""
    hands = _touches("link2", (40.0, 70.0, 100.0, 125.0), 4.0, 3.0)
    return working("fig13d", seed, 150.0, hands, desc="arm sweeping, repeated contact on Link2")


def fig13be_blocks(t_on_s: float = 60.0, ramp_s: float = 4.0) -> list:
    """The two blocks of Fig. 13b/e: one on the table under the fixed Link1 (x 35-115 mm, where Link2,
    swinging from the joint at x = 150 mm, never goes) and one beyond Link2's reach, 60 mm out of
    the arm's plane. Steps (ref with minus without, over the sweep): Link1 ~0.68 pF everywhere,
    Link2 0.44-0.89 pF depending on the pose: over beta = 0.5 pF on both, under c_touch."""
    return [
        aluminium_block(75.0, t_on_s, ramp_s, gain_pf=3.0),
        aluminium_block(300.0, t_on_s, ramp_s, y_mm=60.0, gain_pf=5.5),
    ]


def fig13be(seed: int) -> SkinSource:
    """Paper IV-B 4: "the aluminium blocks are placed outside the motion range of the robot arm ...
    the latest measured capacitance satisfies Eq. (11), and the system started to divide measurement
    data ... The score of the function f_{k;ie+,i} is larger than gamma first, and the relationship
    between capacitance and robot arm pose is updated. These are confirmed in both sensors on Link1
    and Link2."  So in the paper each link's change exceeded beta = 0.5 pF (else eq. 11 cannot
    trigger): two blocks (`fig13be_blocks`) raise both links by more than beta. The earlier single
    block (Link1 +0.23 pF, under beta) is kept as the hard scenario `block_below_beta`. Assumed: the
    blocks are set down at 60-64 s, after the model has learnt the fixed world."""
    return working(
        "fig13be",
        seed,
        150.0,
        blocks=fig13be_blocks(),
        desc="arm sweeping, blocks placed outside the motion range",
    )


PAPER_SCENARIOS = [
    Scenario("fig12a", "standstill: approach and contact on Link1", fig12a, "Fig. 12a"),
    Scenario("fig12b", "standstill: reference update after a block under Link1", fig12b, "Fig. 12b", 14.3),
    Scenario("fig12c", "standstill: approach and contact on Link2", fig12c, "Fig. 12c"),
    Scenario("fig12d", "standstill: reference update after a block under Link2", fig12d, "Fig. 12d", 14.4),
    Scenario("fig13a", "moving: repeated approach and contact on Link1", fig13a, "Fig. 13a, c"),
    Scenario("fig13d", "moving: repeated approach and contact on Link2", fig13d, "Fig. 13d, f"),
    Scenario("fig13be", "moving: blocks outside the motion range, both links refit", fig13be, "Fig. 13b, e"),
]
