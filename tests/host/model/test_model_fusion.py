"""Fusion: still/moving, no false alarms at start and stop, learning, the safe answer wins."""

from __future__ import annotations

import numpy as np
import pytest
from capskin.model import FusionConfig, ModelConfig
from capskin.model.fusion import MODE_LEARNING, MODE_MOVING, MODE_STILL, DeviceResult, Fusion, MotionDetector
from capskin.pipeline.offline import OfflinePipeline
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

PERIOD_S = 0.01


def env_pf(q: np.ndarray) -> np.ndarray:
    """Two electrodes: link 1 depends on joint 1, link 2 on both."""
    return np.array([68 + 0.6 * np.sin(q[0]), 70 + 0.4 * np.cos(q[0]) + 0.5 * np.sin(q[1])])


def trajectory(t: np.ndarray, moves: list[tuple[float, float]], rate: float, phase: float) -> np.ndarray:
    q = np.zeros((t.size, 2))
    for a, b in moves:
        on = (t >= a) & (t < b)
        s = t[on] - a
        q[on, 0] = 2.2 * np.sin(rate * s + phase) - 2.2 * np.sin(phase)
        q[on, 1] = 1.5 * np.sin(0.7 * rate * s)
    # hold the last pose after each move
    for i in range(1, t.size):
        if not any(a <= t[i] < b for a, b in moves):
            q[i] = q[i - 1]
    return q


@settings(max_examples=3, deadline=None, phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(rate=st.floats(0.8, 2.0), phase=st.floats(0.0, 1.0), seed=st.integers(0, 1000))
def test_no_false_alarms_at_start_stop_and_while_moving(rate, phase, seed):
    # after the last stop the device's window refills (n entries every 0.15 s: 15 s) before "still"
    t = np.arange(0, 55, PERIOD_S)
    moves = [(3.0, 20.0), (25.0, 35.0)]
    q = trajectory(t, moves, rate, phase)
    noise = np.random.default_rng(seed).normal(0, 0.005, (t.size, 2))
    ranges = [[-4.5, 4.5], [-2.0, 2.0]]  # the test path leaves +-pi on joint 1
    pipe = OfflinePipeline(["l1", "l2"], ["j1", "j2"], PERIOD_S, sensor_links=[1, 2], joint_range_rad=ranges)
    modes = []
    for i in range(t.size):
        d = pipe.step(t[i], env_pf(q[i]) + noise[i], q[i])
        assert not d.contact.any(), f"false contact at t={t[i]:.2f} mode {d.mode}"
        assert d.proximity.max() < 0.5, f"false proximity {d.proximity} at t={t[i]:.2f} mode {d.mode}"
        assert np.all(np.isfinite(d.base_pf)) and not d.degraded.any()
        modes.append(d.mode)
    second = [m for i, m in enumerate(modes) if 26 <= t[i] < 34]
    assert all(m == (MODE_MOVING, MODE_MOVING) for m in second), "learnt poses must not be 'learning'"
    assert modes[-1] == (MODE_STILL, MODE_STILL)
    assert modes[int(3.1 / PERIOD_S)] != (MODE_STILL, MODE_STILL)  # just after the start


def test_learning_until_poses_are_seen_and_never_all_clear():
    fusion = Fusion(1, 1, ModelConfig())
    learning = []
    for i in range(600):
        q = np.array([0.004 * i])  # first time out: every pose is new
        d = fusion.step(i * PERIOD_S, [68 + 0.6 * np.sin(q[0])], q)
        if d.mode[0] == MODE_LEARNING:
            assert not d.all_clear[0] and not d.base_valid[0]
            learning.append(i)
    assert learning and learning[0] == 0
    assert d.moving


def test_hand_while_moving_shows_proximity_then_contact():
    fusion = Fusion(1, 1)
    t = np.arange(0, 30, PERIOD_S)
    q = 2.0 * np.sin(1.3 * t)
    seen = []
    for i in range(t.size):
        hand = 0.0 if t[i] < 20 else min(1.6, 4.0 * (t[i] - 20))  # touch within (gamma + eps) samples
        d = fusion.step(t[i], [68 + 0.6 * np.sin(q[i]) + hand], [q[i]])
        if 20 <= t[i] < 20.5:
            seen.append((hand, d.proximity[0], bool(d.contact[0]), d.mode[0]))
    assert any(0.2 < p < 1 and not c for h, p, c, m in seen if h < 0.5)
    assert all(c for h, p, c, m in seen if h > 1.1), "a hand above touch must be contact"


def test_safe_answer_wins_and_disagreement_is_visible():
    fusion = Fusion(2, 1, config=FusionConfig(settle_s=0.0))
    q = np.array([0.2])
    base = np.array([68.0, 70.0])
    quiet = DeviceResult(base, np.zeros(2), np.zeros(2, bool), np.zeros(2, bool))
    for i in range(300):
        fusion.step(i * PERIOD_S, base, q, quiet)
    # the device's reference has crept up under a slow hand; the pose model still knows 68/70 here
    dev = DeviceResult(base + [1.4, 0.0], np.zeros(2), np.zeros(2, bool), np.zeros(2, bool))
    for j in range(3):  # the model's contact is debounced like the device's (3 samples), proximity 2
        d = fusion.step(3.0 + 0.01 * j, base + [1.5, 0.0], q, dev)
        assert d.mode == (MODE_STILL, MODE_STILL)
        assert d.contact[0] == (j == 2) and d.proximity[0] == (1.0 if j else 0.0)
        assert d.all_clear[0] == (j == 0)
    assert d.contact[0] and d.disagree[0] and not d.all_clear[0]
    assert not d.contact[1] and not d.disagree[1] and d.all_clear[1]
    broken = DeviceResult(base, np.zeros(2), np.zeros(2, bool), np.array([False, True]))
    d = fusion.step(3.03, base, q, broken)
    assert d.degraded[1] and not d.all_clear[1] and d.all_clear[0]


def test_motion_detector_threshold_and_hold():
    det = MotionDetector(FusionConfig(motion_threshold_rad_s=0.1, still_hold_s=0.2))
    states = []
    for i in range(100):
        t = i * PERIOD_S
        q = np.array([0.0 if t < 0.3 else (0.005 * (i - 30) if t < 0.6 else 0.15)])  # 0.5 rad/s
        states.append(det.update(t, q))
    assert not any(states[:30]) and all(states[32:60])
    assert all(states[60:79]) and not any(states[81:])  # still 0.2 s after the last fast sample
    assert det.t_stop_s > 0.75


def test_offline_pipeline_tells_the_trackers_the_motion_state_as_the_daemon_does():
    """set_motion_mode on every change of the host's motion state, acting from the next sample on."""
    pipe = OfflinePipeline(["l1"], ["j1"], PERIOD_S)
    ss = pipe.ss
    t = np.arange(0, 12, PERIOD_S)
    q = np.where((t > 3) & (t < 7), 0.5 * np.sin(t - 3), 0.5 * np.sin(4.0) * (t >= 7))
    q[int(9 / PERIOD_S)] = np.nan  # joints lost for one frame: "unknown", the device is not held
    prev_moving, changes = False, 0
    for i in range(t.size):
        d = pipe.step(t[i], [68.0 + 0.3 * q[i] if np.isfinite(q[i]) else 68.0], [q[i]])
        flags = pipe.trackers[0].flags
        assert bool(flags & ss.MOVING) == prev_moving  # the command reached the device after the frame
        known = bool(np.isfinite(q[i]))
        now = d.moving and known
        changes += int(now != prev_moving)
        assert pipe.trackers[0].moving == now
        prev_moving = now
    assert changes == 2  # STILL (first frame), MOVING, STILL, UNKNOWN (lost joints), STILL:
    assert pipe.commands_sent["set_motion_mode"] == 5


def test_device_reference_degraded_counts_only_where_it_would_be_in_charge():
    """DEGRADED from the device (stuck or absorbing) while the arm moves: its reference is not in
    use, so the sensor is not degraded for it (learning is still never all clear); settled, it is."""
    fusion = Fusion(1, 1, config=FusionConfig(settle_s=0.5))
    base = np.array([68.0])
    stuck = DeviceResult(base, np.zeros(1), np.zeros(1, bool), np.zeros(1, bool), np.ones(1, bool))
    for i in range(200):  # first motion: every pose new, the model learns
        d = fusion.step(i * PERIOD_S, base, [0.01 * i], stuck)
        assert d.mode[0] != MODE_STILL and not (d.mode[0] == MODE_LEARNING and d.all_clear[0])
        assert d.moving == (i > 0) and d.degraded[0] == (i == 0)  # frame 0: still, the device in charge
    for i in range(200, 300):  # stopped and settled at a pose; the model is ready there
        d = fusion.step(i * PERIOD_S, base, [2.0], stuck)
    assert d.mode[0] == MODE_MOVING and not d.degraded[0]  # the pose model stands in for the device
    fresh = Fusion(1, 1, ModelConfig(learn_while_still=False), FusionConfig(settle_s=0.5))
    for i in range(100):  # never moved, nothing learnt: the device's reference would be in charge
        d = fresh.step(i * PERIOD_S, base, [0.0], stuck)
    assert d.mode[0] == MODE_LEARNING and d.degraded[0] and not d.all_clear[0]


@settings(max_examples=5, deadline=None)
@given(t_hand=st.floats(2.0, 4.0), rate=st.floats(0.8, 1.6))
def test_a_hand_arriving_while_the_model_learns_is_contact_and_is_not_learnt(t_hand, rate):
    """The paper assumes nothing changes while the model first learns; a hand resting then (+1.6 pF,
    for 4 s < gamma samples at the paper's 0.15 s period) must be contact all along, and the
    reference after it must be the environment's (touch_while_learning)."""
    dt = 0.15
    fusion = Fusion(1, 1)
    t = np.arange(0, 30, dt)
    q = 2.5 * np.sin(rate * 0.05 * t)  # first time out: new poses for many seconds
    hand = np.clip((t - t_hand) / 0.3, 0, 1) * 1.6 * (t < t_hand + 4.0)
    env = 68 + 0.6 * np.sin(q)
    late = []
    for i in range(t.size):
        d = fusion.step(t[i], [env[i] + hand[i]], [q[i]])
        if hand[i] > 1.1 and not d.contact[0]:
            late.append(t[i] - t_hand)
        if t[i] > t_hand + 5.0 and d.base_valid[0]:
            assert abs(d.base_pf[0] - env[i]) < 0.3, (
                f"reference {d.base_pf[0]:.2f} vs {env[i]:.2f} at {t[i]:.2f}"
            )
    assert max(late, default=0.0) < 0.3 + 3 * dt  # the debounce (3 samples) after touch, not seconds


def test_a_level_that_stays_while_learning_is_learnt_after_gamma_a_contact_never():
    """Held out of learning is not forever: a permanent +0.8 pF step while learning (over beta,
    under touch) is the environment after gamma samples, as the arbitration would adopt it. A
    +1.5 pF step is a contact and is never learnt (as on the device, a contact is never absorbed: a
    hand resting on the link must not read clear); at poses the fit has not seen it can still end
    when the fit's extrapolation climbs into it (the demo's seeds 6 and 7)."""
    t = np.arange(0, 10, PERIOD_S)
    q = 2.0 * np.sin(0.5 * t)
    for rise, is_contact in ((0.8, False), (1.5, True)):
        fusion = Fusion(1, 1)
        gamma = fusion.bank.config.gamma
        step = rise * (t > 0.8)
        prox, contact = [], []
        for i in range(t.size):
            d = fusion.step(t[i], [68 + 0.4 * np.sin(q[i]) + step[i]], [q[i]])
            prox.append(float(d.proximity[0]))
            contact.append(bool(d.contact[0]))
        on = int(0.85 / PERIOD_S)
        if is_contact:
            first = contact.index(True)  # held out of learning well past gamma (0.5 s here)
            assert 0.8 < t[first] < 0.9 and all(contact[first : first + 4 * gamma]), "the contact must last"
        else:
            back = int(4.5 / PERIOD_S)  # then the arm returns to poses learnt before the step
            assert not any(contact[:back]) and min(prox[on : on + gamma - 5]) > 0.5  # held out: proximity
            # then learnt: no longer full proximity, and none once the sweep has turned (3.5 s); on
            # the way out to new poses the fit of a 0.8 pF step in the pose reads up to 0.2 pF low,
            # and the part above the fit is learnt slowly (rise_band_pf: every rise_every-th sample)
            assert max(prox[on + gamma + 20 : back]) < 0.5
            assert max(prox[int(3.5 / PERIOD_S) : back]) < 0.05


def _settled_fusion(follow_pf_s: float | None = None) -> tuple[Fusion, np.ndarray]:
    """One sensor at one pose, the model trusted at 68 pF there (the device quiet at 68)."""
    cfg = (
        FusionConfig(settle_s=0.0)
        if follow_pf_s is None
        else FusionConfig(settle_s=0.0, follow_pf_s=follow_pf_s)
    )
    fusion = Fusion(1, 1, config=cfg)
    q = np.array([0.2])
    quiet = DeviceResult(np.array([68.0]), np.zeros(1), np.zeros(1, bool), np.zeros(1, bool))
    for i in range(300):
        fusion.step(i * PERIOD_S, [68.0], q, quiet)
    return fusion, q


def _device(base_pf: float, justified: bool = False) -> DeviceResult:
    return DeviceResult(
        np.array([base_pf]),
        np.zeros(1),
        np.zeros(1, bool),
        np.zeros(1, bool),
        justified=np.array([justified]),
    )


def test_second_opinion_follows_a_drift_the_device_tracks():
    """The device's eq. (9) reference drifts 1.5 pF over 100 s (0.015 pF/s, as drift_large) at a
    fixed pose: the pose model's second opinion follows it and reports nothing; with the follow
    switched off (follow_pf_s 0) the same run reports proximity (the old behaviour)."""
    for follow, expect_alarm in ((None, False), (0.0, True)):
        fusion, q = _settled_fusion(follow)
        worst = 0.0
        for i in range(1000):  # 100 s at 0.1 s
            t = 3.0 + 0.1 * i
            base = 68.0 + 0.015 * (t - 3.0)
            d = fusion.step(t, [base], q, _device(base))
            assert d.mode == (MODE_STILL,)
            worst = max(worst, float(d.proximity[0]))
        assert (worst >= 0.5) == expect_alarm, (follow, worst)


def test_a_justified_jump_is_taken_at_once_an_unexplained_one_is_not():
    """The device absorbed a block (+0.8 pF, reason absorb): the second opinion takes the new
    reference from the next frame. The same jump without a reason (a board that rebooted with a
    hand on the skin) keeps proximity: the offset moves at follow_pf_s only, so it lasts until the
    pose model's own split and score (epsilon + gamma samples) have adopted the level."""
    fusion, q = _settled_fusion()
    d = fusion.step(3.0, [68.8], q, _device(68.8, justified=True))
    for i in range(1, 50):
        d = fusion.step(3.0 + 0.01 * i, [68.8], q, _device(68.8))
        assert d.proximity[0] == 0.0 and not d.contact[0] and d.all_clear[0]
    fusion, q = _settled_fusion()
    proximity = []
    for i in range(40):  # until the pose model's own arbitration (eq. 11, > beta) adopts the level
        d = fusion.step(3.0 + 0.01 * i, [68.8], q, _device(68.8))
        proximity.append(float(d.proximity[0]))
        assert not d.all_clear[0] or i == 0  # the first sample is the proximity entry debounce's
    assert min(proximity[1:]) >= 0.5


def test_the_follow_offset_belongs_to_the_pose_it_was_taken_at():
    """After an absorbed jump the arm moves and stops again: the offset is dropped at the motion, so
    the second opinion is again the pose model's own (which has not learnt the jump: proximity)."""
    fusion, q = _settled_fusion()
    fusion.step(3.0, [68.8], q, _device(68.8, justified=True))
    d = fusion.step(3.01, [68.8], q, _device(68.8))
    assert d.proximity[0] == 0.0
    fusion.step(3.02, [68.8], q + 0.5, _device(68.8))  # a fast jump of the joint: moving
    d = fusion.step(3.03, [68.8], q, _device(68.8))
    assert d.moving and d.proximity[0] > 0.5


def test_a_hand_resting_on_the_moving_link_stays_a_contact():
    """At 100 Hz gamma = 50 samples is 0.5 s: the paper's arbitration would take a hand resting on
    the moving link into the reference after ~0.6 s and report clear while it is still there.
    Fusion holds the arbitration while it reports contact: 3 s of touch are 3 s of contact."""
    fusion = Fusion(1, 1)
    t = np.arange(0, 30, PERIOD_S)
    q = 2.0 * np.sin(1.3 * t)
    touching = (t >= 20.0) & (t < 23.0)
    contact = []
    for i in range(t.size):
        d = fusion.step(t[i], [68 + 0.6 * np.sin(q[i]) + (1.8 if touching[i] else 0.0)], [q[i]])
        if touching[i]:
            assert d.moving
            contact.append(bool(d.contact[0]))
        elif t[i] > 24.5:
            assert not d.contact[0] and d.proximity[0] < 0.2, t[i]  # the old fit is back in charge
    assert all(contact[5:]), f"contact lost after {contact.index(False, 5) * PERIOD_S:.2f} s"


def _learning_ramp_then_step(floor_s: float):
    """Always "learning" (the fit never trusted, a rise never learnt): a 1 pF/s ramp from 2 s to
    6 s leaves the guess 4 pF behind, then a 2 pF touch from 8 s to 11 s."""
    from capskin.model import ModelConfig
    from capskin.model.config import FusionConfig
    from capskin.model.fusion import Fusion

    fu = Fusion(1, 1, ModelConfig(min_samples=10**6, gamma=10**5), FusionConfig(learning_floor_s=floor_s))
    t = np.arange(0, 12, 0.01)
    c = 60 + np.clip(t - 2, 0, 4) * 1.0 + np.where((t >= 8) & (t < 11), 2.0, 0.0)
    out = [fu.step(float(ti), [ci], [0.5 * np.sin(ti)]) for ti, ci in zip(t, c, strict=True)]
    assert all(d.mode == ("learning",) for d in out[1:])
    contact = np.array([d.contact[0] for d in out])
    return t, contact


def test_learning_floor_keeps_a_slow_rise_from_reading_as_contact_and_still_sees_a_touch():
    t, contact = _learning_ramp_then_step(0.0)
    assert contact[(t > 2) & (t < 8)].any()  # against the guess alone the ramp reads as contact
    assert contact[t > 11.5].all()  # ... and stays one
    t, contact = _learning_ramp_then_step(0.5)
    assert not contact[(t > 2) & (t < 8)].any()
    touch = (t >= 8) & (t < 11)
    assert contact[touch].mean() > 0.95  # the step is seen, and held while it lasts
    assert not contact[t > 11.5].any()


@pytest.mark.parametrize("fusion_kernel", ["compiled", "numpy"])
def test_a_touch_during_the_arbitration_is_learnt_by_no_fit(fusion_kernel):
    """The environment steps up 0.8 pF (above beta, below touch) while the arm moves, so a candidate
    grows; a 1 s touch comes while it does. The candidate must not take the touch in: one that had
    learnt it was adopted after the touch and read it into the reference (moving family seed 93,
    a missed contact against a fit 1.3 pF too high)."""
    fusion = Fusion(1, 1, fusion_kernel=fusion_kernel)
    t = np.arange(0, 32, PERIOD_S)
    q = 2.0 * np.sin(1.3 * t)
    env = 68 + 0.6 * np.sin(q) + np.where(t >= 20.0, 0.8, 0.0)
    touching = (t >= 20.3) & (t < 21.3)
    steps = [fusion.step(t[i], [env[i] + (1.8 if touching[i] else 0.0)], [q[i]]) for i in range(t.size)]
    contact = np.array([d.contact[0] for d in steps])
    arbitrating = np.array([d.model.arbitrating[0] for d in steps])
    n_cand = np.array([d.model.n_candidate[0] for d in steps])  # a priori: before the frame is learnt
    # frame i is learnt on the contact state of frame i - 1, and shows in n_candidate of frame i + 1
    i = np.arange(1, t.size - 1)
    judged = arbitrating[i] & arbitrating[i + 1] & contact[i - 1] & touching[i]
    learnt = n_cand[i + 1] > n_cand[i]
    assert judged.sum() > 50, "no touch during the arbitration: the scenario does not test the rule"
    assert not (judged & learnt).any(), f"the candidate learnt {int((judged & learnt).sum())} touch samples"
    adopted = np.flatnonzero((t > 21.3) & ~arbitrating)
    assert adopted.size, "the stepped environment was never adopted"
    after = adopted[0] + np.flatnonzero([d.mode[0] == MODE_MOVING for d in steps[adopted[0] :]])
    worst = float(np.max([steps[j].base_pf[0] - env[j] for j in after]))
    assert worst < 0.1, f"the reference read {worst:.2f} pF above the environment after the touch"


def _object_taken_away_then_touch(
    ceiling_pf: float, fusion_kernel: str, drop_pf: float = 3.0, touch_pf: float = 1.8, seed: int = 0
):
    """Always "learning", and not learning while still: the arm sweeps, stands, an object is taken
    away at 12 s (the guess is left `drop_pf` above the readings), a `touch_pf` touch from 15 s to
    17 s (0: none); 0.01 pF of noise."""
    model = ModelConfig(min_samples=10**6, gamma=10**5, learn_while_still=False)
    fu = Fusion(1, 1, model, FusionConfig(learning_ceiling_pf=ceiling_pf), fusion_kernel=fusion_kernel)
    t = np.arange(0, 20, PERIOD_S)
    q = np.where(t < 8, 0.8 * np.sin(0.8 * t), 0.8 * np.sin(6.4))
    env = 60 + 0.5 * np.sin(2 * q) - np.where(t >= 12, drop_pf, 0.0)
    env = env + np.random.default_rng(seed).normal(0.0, 0.01, t.size)
    touch = (t >= 15) & (t < 17)
    c = env + touch_pf * touch
    out = [fu.step(float(a), [ci], [float(x)]) for a, ci, x in zip(t, c, q, strict=True)]
    assert {d.mode[0] for d in out[1:]} == {MODE_LEARNING}
    assert out[1490].base_pf[0] - env[1490] > drop_pf - 0.1  # the guess: drop_pf above the environment
    return t, touch, np.array([d.contact[0] for d in out])


@pytest.mark.parametrize("fusion_kernel", ["compiled", "numpy"])
def test_a_guess_far_above_the_readings_does_not_hide_a_touch(fusion_kernel):
    t, touch, contact = _object_taken_away_then_touch(-1.0, fusion_kernel)
    assert not contact.any()  # without the ceiling the touch is hidden under the guess
    t, touch, contact = _object_taken_away_then_touch(0.0, fusion_kernel)
    first = t[np.flatnonzero(contact)[0]]
    assert 15.0 < first <= 15.0 + 2 * PERIOD_S + 1e-9  # the debounce's two conversions
    assert contact[(t >= first) & (t < first + 0.45)].all()  # held for the floor's window at least
    assert not contact[~touch].any()


@pytest.mark.parametrize("fusion_kernel", ["compiled", "numpy"])
def test_the_ceiling_holds_no_false_contact_beyond_its_window(fusion_kernel):
    """A step of the pose curve the guess knows (the arm jumps from where it read 60 pF to a pose it
    extrapolates 63.2 pF for, reading 63): against the window's readings alone that reads as contact,
    but no reading of a hand near enters the ceiling's window, so the guess stands again after it."""
    model = ModelConfig(min_samples=10**6, gamma=10**5)
    fu = Fusion(1, 1, model, FusionConfig(learning_ceiling_pf=0.0), fusion_kernel=fusion_kernel)
    t = np.arange(0, 16, PERIOD_S)
    q = np.where(t < 10, -0.5 + 0.5 * np.sin(1.1 * t), np.minimum((t - 10) * 2.0, 0.8))
    env = 60 + np.where(q < 0, 3 * (q + 1) ** 2, 3.0)
    steps = [fu.step(float(a), [e], [float(x)]) for a, e, x in zip(t, env, q, strict=True)]
    contact = np.array([d.contact[0] for d in steps])
    assert not contact[(t > 2) & (t < 10)].any()
    assert contact[(t >= 10) & (t < 10.6)].any()  # the scenario does meet the ceiling
    assert not contact[t > 10.0 + 0.5 + 0.1].any()  # the window (learning_floor_s), then the guess


@settings(max_examples=12, deadline=None)
@given(
    drop_pf=st.floats(0.0, 5.0),
    touch_pf=st.floats(1.3, 3.0),
    seed=st.integers(0, 2**31 - 1),
    fusion_kernel=st.sampled_from(["compiled", "numpy"]),
)
def test_with_the_ceiling_a_touch_is_seen_under_any_guess_and_no_guess_makes_one(
    drop_pf, touch_pf, seed, fusion_kernel
):
    """However far the guess stands above the readings, a touch 1.3-3 pF above them is contact within
    the debounce's two conversions, and held for the floor's window; with no touch, none."""
    t, touch, contact = _object_taken_away_then_touch(0.0, fusion_kernel, drop_pf, touch_pf, seed)
    assert contact[(t >= 15.0) & (t < 15.0 + 2 * PERIOD_S + 1e-9)].any(), "touch not seen within the debounce"
    assert contact[(t >= 15.03) & (t < 15.45)].all()
    assert not contact[~touch].any()
    t, touch, contact = _object_taken_away_then_touch(0.0, fusion_kernel, drop_pf, 0.0, seed)
    assert not contact.any()
