"""Harder scenarios than the paper's: large drift, a hand held still, two moving joints,
start and stop, interference spikes, and the `demo` for ./tools/demo."""

from __future__ import annotations

from capskin.sim.physics import SkinSource
from capskin.sim.physics_paths import JointPath, approach_touch, hold_near, joint_path, sweep
from capskin.sim.physics_world import Drift, Spikes, two_link_one_joint, two_link_two_joint
from capskin.sim.scenarios_base import PAPER_PERIOD_S, Scenario, aluminium_block, paper_world
from capskin.sim.scenarios_paper import working


def drift_large(seed: int) -> SkinSource:
    """Standstill; the electrodes warm up by ~2.5 pF (more than the touch offset) over minutes."""
    hands = [
        approach_touch(e, t, 5.0, 4.0, from_mm=80.0)
        for e, t in (("link1", 60.0), ("link2", 120.0), ("link1", 180.0), ("link2", 225.0))
    ]
    return SkinSource(
        "drift_large",
        two_link_one_joint(),
        paper_world(),
        [JointPath.hold(0.0)],
        hands,
        drift=Drift(total_pf=2.0, tau_s=150.0, rate_pf_per_s=0.002),
        seed=seed,
        period_s=PAPER_PERIOD_S,
        duration_s=240.0,
        description="thermal drift of ~2.5 pF with four contacts",
    )


def hand_hold(seed: int) -> SkinSource:
    """A hand held still 6 mm from Link2 for 60 s (std gate alone absorbs it), then a contact."""
    hands = [hold_near("link2", 25.0, 5.0, 6.0, 60.0), approach_touch("link2", 100.0, 4.0, 4.0)]
    return SkinSource(
        "hand_hold",
        two_link_one_joint(),
        paper_world(),
        [JointPath.hold(0.0)],
        hands,
        seed=seed,
        period_s=PAPER_PERIOD_S,
        duration_s=120.0,
        description="hand held still near Link2 for 60 s, then contact",
    )


def two_joints(seed: int) -> SkinSource:
    """A 2-DOF arm, both joints sweeping at unrelated periods; contacts on both links."""
    j1 = joint_path(sweep(5.0, 178.0, -0.5, 0.5, 17.0, 0.0))
    j2 = joint_path(sweep(5.0, 178.0, -0.9, 0.7, 7.7, 0.0))
    hands = [
        approach_touch(e, t, 3.0, 3.0, from_mm=80.0)
        for e, t in (("link1", 60.0), ("link2", 90.0), ("link1", 120.0), ("link2", 150.0))
    ]
    return SkinSource(
        "two_joints",
        two_link_two_joint(),
        paper_world(),
        [j1, j2],
        hands,
        seed=seed,
        period_s=PAPER_PERIOD_S,
        duration_s=180.0,
        description="two joints moving, contacts on both links",
    )


def start_stop(seed: int) -> SkinSource:
    """Move 12 s, stop 12 s, repeatedly, at different poses; contacts while still and moving."""
    keys: list[tuple[float, float]] = [(0.0, 0.0)]
    poses = (0.7, -0.6, 0.3, -0.8, 0.5, 0.0, 0.6, -0.4)
    t = 5.0
    for pose in poses:
        move = sweep(t, t + 12.0, -0.8, 0.8, 8.0, keys[-1][1])
        keys += move[1:-1] + [(t + 12.0, pose), (t + 24.0, pose)]
        t += 24.0
    hands = [
        approach_touch(e, t0, 3.0, 3.0, from_mm=80.0)
        for e, t0 in (("link2", 40.0), ("link1", 70.0), ("link2", 110.0), ("link1", 150.0), ("link2", 175.0))
    ]
    return SkinSource(
        "start_stop",
        two_link_one_joint(),
        paper_world(),
        [joint_path(keys)],
        hands,
        seed=seed,
        period_s=PAPER_PERIOD_S,
        duration_s=t + 5.0,
        description="arm alternates 12 s moving and 12 s still; contacts in both phases",
    )


def spikes(seed: int) -> SkinSource:
    """Interference spikes (0.3/s, up to 3 pF, one conversion each) while still and moving."""
    j = joint_path([(0.0, 0.0), *sweep(50.0, 150.0, -0.8, 0.8, 12.0, 0.0)[0:]])
    hands = [
        approach_touch(e, t, 3.0, 3.0, from_mm=80.0)
        for e, t in (("link1", 25.0), ("link2", 40.0), ("link1", 100.0), ("link2", 130.0))
    ]
    return SkinSource(
        "spikes",
        two_link_one_joint(),
        paper_world(),
        [j],
        hands,
        spikes=Spikes(rate_hz=0.3, amplitude_pf=3.0),
        seed=seed,
        period_s=PAPER_PERIOD_S,
        duration_s=155.0,
        description="interference spikes, standstill then moving, four contacts",
    )


def block_below_beta(seed: int) -> SkinSource:
    """Physically plausible, harder than the paper's Fig. 13b/e: one block beyond Link2's reach and
    out of the arm's plane, so Link1 sees only ~0.23 pF (pose independent) while Link2 sees
    0.39-0.91 pF. Link1's change is under beta = 0.5 pF, so eq. (11) cannot trigger a split there:
    the change sits between "nothing" and a refit, and reads as proximity (level ~0.46) until
    something else absorbs it. Kept to measure that limit (it was the first version of fig13be)."""
    block = aluminium_block(300.0, 60.0, 4.0, y_mm=60.0, gain_pf=8.0)
    return working(
        "block_below_beta", seed, 150.0, blocks=[block], desc="arm sweeping, block changes Link1 by < beta"
    )


def touch_while_learning(seed: int) -> SkinSource:
    """Physically plausible, against the paper's assumption (III-B: "the environment will be kept in
    its initial state for a few seconds after the robot arm has started moving"): a hand rests on
    Link2 from 2 s after the arm starts sweeping, while the pose model is still learning, for 4 s;
    then two ordinary touches. Measures whether a hand is learnt into the pose reference."""
    hands = [
        approach_touch("link2", 6.0, 1.0, 4.0, retreat_s=1.0, from_mm=60.0),
        *(approach_touch("link2", t, 3.0, 3.0, from_mm=80.0) for t in (60.0, 90.0)),
    ]
    return working("touch_while_learning", seed, 110.0, hands, desc="a hand on Link2 while the model learns")


def demo(seed: int) -> SkinSource:
    """45 s at the firmware's 10 ms period: still contact, sweep, moving contact, a block, spikes."""
    j = joint_path([(0.0, 0.0), *sweep(10.0, 43.0, -0.8, 0.8, 6.0, 0.0)])
    hands = [approach_touch("link1", 4.0, 2.5, 1.5, from_mm=60.0), approach_touch("link2", 26.0, 2.0, 1.5)]
    return SkinSource(
        "demo",
        two_link_one_joint(),
        [*paper_world(), aluminium_block(300.0, 33.0, 2.0, y_mm=60.0, gain_pf=8.0)],
        [j],
        hands,
        drift=Drift(total_pf=0.1, tau_s=60.0),
        spikes=Spikes(rate_hz=0.05, amplitude_pf=2.0),
        seed=seed,
        period_s=0.01,
        duration_s=45.0,
        description="demo: a bit of everything in 45 s",
    )


HARD_SCENARIOS = [
    Scenario("drift_large", "standstill, drift larger than the touch threshold", drift_large),
    Scenario("hand_hold", "a hand held still near Link2 for 60 s, then contact", hand_hold),
    Scenario("two_joints", "two moving joints, contacts on both links", two_joints),
    Scenario("start_stop", "arm starts and stops repeatedly, contacts in both phases", start_stop),
    Scenario("spikes", "interference spikes, standstill and moving", spikes),
    Scenario(
        "block_below_beta", "moving: a block changes Link1 by less than beta (no split)", block_below_beta
    ),
    Scenario(
        "touch_while_learning", "moving: a hand on Link2 while the pose model learns", touch_while_learning
    ),
    Scenario("demo", "45 s of everything, for ./tools/demo", demo),
]
