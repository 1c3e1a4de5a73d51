"""Split-and-score arbitration, eqs. (11)-(22): kept, adopted, draw; and equality with the direct method."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from capskin.model import ModelConfig, PoseModelBank
from capskin.model.bank import EVENT_ADOPTED, EVENT_DRAW, EVENT_KEPT, EVENT_TRIGGER
from capskin.model.paper_direct import DirectPaperModel
from hypothesis import example, given, settings
from hypothesis import strategies as st

CFG = ModelConfig()  # Table I: beta 0.5 pF, gamma 50, epsilon 10, degree 4


def sweep(n: int, phase: float = 0.0) -> np.ndarray:
    """One joint swinging over most of its range, about 300 samples per period."""
    return (2.5 * np.sin(2 * np.pi * np.arange(n) / 300 + phase))[:, None]


def env_pf(angles: np.ndarray) -> np.ndarray:
    return 68.0 + 0.6 * np.sin(angles[:, 0]) + 0.2 * angles[:, 0] ** 2


def learnt_bank(angles, c, cfg=CFG):
    bank = PoseModelBank(1, angles.shape[1], cfg)
    steps = [bank.update([ci], q) for q, ci in zip(angles, c, strict=True)]
    return bank, steps


@settings(max_examples=12, deadline=None)
@given(
    phase=st.floats(0, 6.2),
    offset=st.floats(0.8, 3.0),
    duration=st.integers(CFG.epsilon + 5, CFG.epsilon + CFG.gamma // 2),
    seed=st.integers(0, 2**16),
)
@example(phase=2.875, offset=0.8125, duration=23, seed=2).xfail(
    raises=AssertionError,
    reason="known shortfall: the candidate that learnt 13 samples of the object races the old fit "
    "once it is gone and is adopted (events at 900, 1011, 1059, 1123; README, known failures)",
)
def test_temporary_object_keeps_old_model(phase, offset, duration, seed):
    """Objects gone within eps + 4 samples race two good fits (a local candidate can win); see report."""
    n0, n = 900, 1400
    angles = sweep(n, phase)
    truth = env_pf(angles)
    c = truth + np.random.default_rng(seed).normal(0, 0.005, n)
    c[n0 : n0 + duration] += offset
    bank, steps = learnt_bank(angles, c)
    events = [(i, int(s.event[0])) for i, s in enumerate(steps) if s.event[0]]
    assert events[0] == (n0, EVENT_TRIGGER)
    assert events[1][1] == EVENT_KEPT, events
    assert all(e != EVENT_ADOPTED for _, e in events)
    after = np.array([s.ref_pf[0] for s in steps[n0 + duration + 2 * CFG.gamma :]])
    assert np.max(np.abs(after - truth[n0 + duration + 2 * CFG.gamma :])) < 0.05


@pytest.mark.parametrize("margin", [0.0, 0.01])
def test_a_tie_margin_keeps_the_old_fit_against_a_racing_candidate(margin):
    """The known failure above: once the object is gone, old fit and candidate are both within noise
    of the readings and race sample by sample; with `tie_margin_pf` a tie is the old fit's point."""
    n0, n, duration = 900, 1400, 23
    angles = sweep(n, 2.875)
    truth = env_pf(angles)
    c = truth + np.random.default_rng(2).normal(0, 0.005, n)
    c[n0 : n0 + duration] += 0.8125
    _, steps = learnt_bank(angles, c, replace(CFG, tie_margin_pf=margin))
    events = [int(s.event[0]) for s in steps if s.event[0]]
    assert events[0] == EVENT_TRIGGER
    assert (events[1] == EVENT_KEPT and EVENT_ADOPTED not in events) == (margin > 0), events


@settings(max_examples=12, deadline=None)
@given(phase=st.floats(0, 6.2), offset=st.floats(0.8, 3.0), seed=st.integers(0, 2**16))
def test_permanent_change_adopted_after_gamma(phase, offset, seed):
    n0, n = 900, 1600
    angles = sweep(n, phase)
    truth = env_pf(angles)
    truth[n0:] += offset
    c = truth + np.random.default_rng(seed).normal(0, 0.005, n)
    bank, steps = learnt_bank(angles, c)
    events = [(i, int(s.event[0])) for i, s in enumerate(steps) if s.event[0]]
    assert events[0] == (n0, EVENT_TRIGGER)
    i_adopt, ev = events[1]
    assert ev == EVENT_ADOPTED, events
    earliest = n0 + CFG.epsilon + CFG.gamma + 1  # candidate starts at i_e^+, must score gamma + 1
    assert earliest <= i_adopt <= earliest + 10
    assert bank.i_s[0] == n0 + CFG.epsilon
    while_split = steps[n0 + 1 : i_adopt]
    assert all(s.arbitrating[0] for s in while_split)
    # the old fit stays in charge during arbitration: the change shows as proximity, not as a new base
    assert all(
        abs(s.ref_pf[0] - env_pf(angles[j : j + 1])[0]) < 0.05 for j, s in enumerate(while_split, n0 + 1)
    )


def test_draw_restarts_the_candidate():
    n0, n = 900, 1200
    angles = sweep(n)
    c = env_pf(angles)
    c[n0:] += 2.0 + 1.0 * (-1.0) ** np.arange(n - n0)  # alternating: neither fit gets within beta
    bank, steps = learnt_bank(angles, c)
    draws = [i for i, s in enumerate(steps) if s.event[0] == EVENT_DRAW]
    assert draws and draws[0] == n0 + CFG.epsilon + CFG.gamma + 1
    d = draws[0]
    nxt = steps[d + 1]
    assert nxt.arbitrating[0] and nxt.n_candidate[0] == 1  # restarted at i_e^{++} = d with that sample
    assert nxt.score_old[0] == nxt.score_new[0] == 0 and nxt.score_draw[0] <= 1
    assert not any(s.event[0] in (EVENT_ADOPTED, EVENT_KEPT) for s in steps[n0 + 1 :])


@st.composite
def scenario(draw):
    n_joints = draw(st.integers(1, 2))
    seed = draw(st.integers(0, 2**32 - 1))
    cfg = ModelConfig(
        degree=draw(st.integers(0, 2)),
        epsilon=draw(st.integers(1, 4)),
        gamma=draw(st.integers(2, 12)),
        min_samples=draw(st.integers(1, 12)),
        min_seen=draw(st.integers(0, 3)),
        coverage_bins=draw(st.integers(1, 16)),
        leverage_max=draw(st.sampled_from([0.0, 3.0, 10.0])),
        rise_band_pf=draw(st.sampled_from([0.0, 0.1])),
        rise_every=draw(st.integers(1, 5)),
    )
    n = draw(st.integers(20, 160))
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    angles = 2.5 * np.sin(np.outer(t, rng.uniform(0.01, 0.1, n_joints)) + rng.uniform(0, 6, n_joints))
    k = 3
    c = 60 + np.sin(angles @ rng.normal(0, 1, (n_joints, k))) + rng.normal(0, 0.05, (n, k))
    for _ in range(draw(st.integers(0, 4))):  # steps and bumps, some permanent
        a = int(rng.integers(0, n))
        b = a + int(rng.integers(1, n))
        c[a:b, int(rng.integers(0, k))] += rng.choice([-1, 1]) * rng.uniform(0.6, 3)
    c[rng.random(c.shape) < 0.03] = np.nan
    return cfg, angles, c


@settings(max_examples=40, deadline=None)
@given(scenario())
def test_bank_makes_the_same_decisions_as_the_direct_method(case):
    cfg, angles, c = case
    bank = PoseModelBank(c.shape[1], angles.shape[1], cfg)
    direct = DirectPaperModel(c.shape[1], angles.shape[1], cfg)
    for i, (q, ci) in enumerate(zip(angles, c, strict=True)):
        a, b = bank.update(ci, q), direct.update(ci, q)
        for name in (
            "event",
            "arbitrating",
            "score_old",
            "score_new",
            "score_draw",
            "ready",
            "seen",
            "valid",
        ):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=f"{name} at frame {i}")
        np.testing.assert_array_equal(a.n_fit, b.n_fit, err_msg=f"n_fit at {i}")
        np.testing.assert_array_equal(a.n_candidate, b.n_candidate, err_msg=f"n_candidate at {i}")
        np.testing.assert_allclose(a.ref_pf, b.ref_pf, atol=1e-7, err_msg=f"ref at {i}")
        np.testing.assert_allclose(a.candidate_pf, b.candidate_pf, atol=1e-7, err_msg=f"candidate at {i}")


def test_gamma_and_epsilon_in_seconds_follow_the_sample_period():
    cfg = ModelConfig(gamma_s=0.3, epsilon_s=0.05)
    bank = PoseModelBank(1, 1, cfg, period_s=0.01)
    assert (bank.config.gamma, bank.config.epsilon) == (30, 5)
    assert PoseModelBank(1, 1, cfg, period_s=0.15).config.gamma == 2  # the paper's period
    n0, n = 900, 1100
    angles = sweep(n)
    truth = env_pf(angles)
    truth[n0:] += 1.5
    events = [
        (i, int(bank.update([c], q).event[0])) for i, (q, c) in enumerate(zip(angles, truth, strict=True))
    ]
    events = [e for e in events if e[1]]
    assert events[0] == (n0, EVENT_TRIGGER)
    assert events[1] == (n0 + 5 + 30 + 1, EVENT_ADOPTED)  # i_e^+ = n0 + eps, then gamma + 1 wins
    with pytest.raises(ValueError, match="period_s"):
        PoseModelBank(1, 1, cfg)
    with pytest.raises(ValueError, match="gamma_s"):
        ModelConfig(gamma_s=-1.0)


def test_a_held_candidate_is_not_adopted_and_the_old_fit_is_kept_after():
    """hold_candidate (Fusion: while it reports contact): a hand resting on the moving link for
    400 samples is never adopted (without the hold it is, after epsilon + gamma), and when the hand
    leaves the old fit wins back."""
    n0, hold, n = 900, 400, 1700
    angles = sweep(n, 0.3)
    truth = env_pf(angles)
    c = truth + np.random.default_rng(2).normal(0, 0.005, n)
    c[n0 : n0 + hold] += 1.8
    bank = PoseModelBank(1, 1, CFG)
    held = [
        bank.update([ci], q, hold_candidate=np.array([n0 <= i < n0 + hold]))
        for i, (q, ci) in enumerate(zip(angles, c, strict=True))
    ]
    events = [int(s.event[0]) for s in held if s.event[0]]
    assert EVENT_ADOPTED not in events and events[:2] == [EVENT_TRIGGER, EVENT_KEPT], events
    after = np.array([s.ref_pf[0] for s in held[n0 + hold + 2 * CFG.gamma :]])
    assert np.max(np.abs(after - truth[n0 + hold + 2 * CFG.gamma :])) < 0.05
    _, plain = learnt_bank(angles, c)
    assert EVENT_ADOPTED in [int(s.event[0]) for s in plain]  # the paper's rule takes the hand in
