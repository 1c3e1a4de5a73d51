"""Skin physics: the Fig. 3 hand curve, monotone coupling, truth consistent with the signal."""

from __future__ import annotations

import math

import numpy as np
from capskin.sim.physics import CONTACT, NONE, PROX_RANGE_MM, PROXIMITY, SkinSource, hand_pf, record
from capskin.sim.physics_paths import JointPath, approach_touch, joint_path
from capskin.sim.physics_world import Block, Spikes, couple_pf, two_link_one_joint
from capskin.sim.scenarios_base import paper_world
from hypothesis import given, settings
from hypothesis import strategies as st

distances = st.floats(min_value=0.01, max_value=500.0, allow_nan=False)


@given(distances, distances)
def test_hand_share_falls_with_distance(d1_mm: float, d2_mm: float) -> None:
    lo, hi = sorted((d1_mm, d2_mm))
    assert hand_pf(lo, 1.8) >= hand_pf(hi, 1.8)


def test_hand_share_has_the_fig3_shape() -> None:
    assert hand_pf(50.0, 1.8) < 0.05  # small at 5 cm
    assert 0.4 < hand_pf(0.5, 1.8) <= 0.55  # about +0.5 pF just before touch (c_max = base + 0.5)
    assert hand_pf(0.0, 1.8) > 1.0  # sharp jump over c_touch = base + 1.0 at contact
    assert hand_pf(math.inf, 1.8) == 0.0


@given(st.floats(0.0, 300.0), st.floats(0.0, 300.0))
def test_block_couples_more_when_closer(z1_mm: float, z2_mm: float) -> None:
    arm = two_link_one_joint()
    pts, _, _ = arm.geometry(np.array([0.0]))
    near, far = sorted((z1_mm, z2_mm))
    below = [Block("b", (150.0, 60.0 - z), (30.0, 10.0), 5.0) for z in (near, far)]
    c_near, c_far = (couple_pf(pts, b) for b in below)
    assert np.all(c_near >= c_far - 1e-12)


def _still_source(seed: int, hands=()) -> SkinSource:
    return SkinSource("t", two_link_one_joint(), paper_world(), [JointPath.hold(0.2)], list(hands), seed=seed)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31), st.lists(st.floats(0.0, 100.0), min_size=2, max_size=8))
def test_sample_depends_only_on_time_and_seed(seed: int, times_s: list[float]) -> None:
    a, b = _still_source(seed), _still_source(seed)
    forward = [a.sample(t).c_pf for t in times_s]
    backward = [b.sample(t).c_pf for t in reversed(times_s)][::-1]
    np.testing.assert_array_equal(np.array(forward), np.array(backward))


def test_seed_changes_the_noise_only_within_bounds() -> None:
    a, b = record(_still_source(1)), record(_still_source(2))
    assert not np.array_equal(a.c_pf, b.c_pf)
    assert np.max(np.abs(a.c_pf - b.c_pf)) < 0.2


def test_truth_is_consistent_with_the_signal() -> None:
    hand = approach_touch("link2", 3.0, 6.0, 3.0, from_mm=100.0)
    tr = record(_still_source(5, [hand]))
    resid = tr.c_pf - tr.ref_pf - tr.human_pf
    assert np.max(np.abs(resid)) < 0.08  # noise only (sigma <= 0.012 pF)
    contact = tr.state == CONTACT
    assert contact[:, 1].sum() > 10 and not contact[:, 0].any()
    assert np.all(tr.human_pf[contact] > 1.0)
    assert np.all(tr.human_pf[~contact] < 0.6)
    assert np.all(tr.human_pf[tr.state == NONE] <= hand_pf(PROX_RANGE_MM, 1.8) + 1e-9)
    # the approach passes through proximity before contact
    first_contact = int(np.argmax(contact[:, 1]))
    assert np.any(tr.state[:first_contact, 1] == PROXIMITY)


def test_pose_changes_the_reference_of_the_moving_link() -> None:
    src = SkinSource(
        "t", two_link_one_joint(), paper_world(), [joint_path([(0.0, -0.8), (10.0, 0.8)])], seed=0
    )
    lo, hi = src.sample(0.0).ref_pf, src.sample(10.0).ref_pf
    assert abs(hi[1] - lo[1]) > 0.5  # Link2 swings near the table: larger than c_max - base
    assert abs(hi[0] - lo[0]) < abs(hi[1] - lo[1])  # Link1 (fixed) changes less, as in Fig. 13


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 1000), st.floats(0.0, 40.0), st.floats(0.0, 40.0), st.floats(0.0, 40.0))
def test_spike_events_partition_over_intervals(seed: int, a_s: float, b_s: float, c_s: float) -> None:
    a, b, c = sorted((a_s, b_s, c_s))
    sp = Spikes(rate_hz=2.0)
    whole = [t for t, _ in sp.events(seed, a, c, 2)]
    parts = [t for t, _ in sp.events(seed, a, b, 2)] + [t for t, _ in sp.events(seed, b, c, 2)]
    assert whole == parts


def test_spikes_land_once_whatever_the_sample_rate() -> None:
    sp = Spikes(rate_hz=0.5, p_electrode=1.0)
    n_events = sum(1 for _ in sp.events(3, 0.0, 60.0, 2))
    for period_s in (0.01, 0.15):
        src = SkinSource("t", two_link_one_joint(), paper_world(), [JointPath.hold(0.0)], spikes=sp, seed=3)
        tr = record(src, np.arange(period_s, 60.0 + 1e-9, period_s))
        hit = np.abs(tr.c_pf - tr.ref_pf - tr.human_pf).max(axis=1) > 0.5
        assert 0 < hit.sum() <= n_events
        assert hit.sum() >= n_events - 2  # two events in one sample interval merge
