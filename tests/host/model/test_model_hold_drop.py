"""ModelConfig.hold_drop: a learning fit leaves a first drop out and learns a second in a row.

A single negative spike at a pose the model has not seen, learnt at once, pulls the young fit down
(with the leverage of a new pose, by more than the spike); the samples after it then read as a rise
and are held, and the fit reads low for seconds: a false contact (moving family seed 16, session 8).
"""

from __future__ import annotations

import functools

import numpy as np
from capskin.config import loads_config
from capskin.model import ModelConfig, PoseModelBank
from capskin.model.config import FusionConfig, configs_from_mapping
from capskin.model.fusion import Fusion
from hypothesis import given, settings
from hypothesis import strategies as st
from test_model_fusion_kernel import SMALL
from test_model_fusion_kernel import _run as fusion_frames
from test_model_kernel import run_pair, same_step

N = 400
PERIOD_S = 0.01
HOLD_PF = 0.5  # Fusion's hold_above_pf (beta)
_i = np.arange(N)
POSES = np.where(_i < N // 2, -1.5 + 0.01 * _i, 0.5 - 0.01 * (_i - N // 2))  # out and back, rad


def truth_pf(q: np.ndarray | float) -> np.ndarray | float:
    """The environment along the pose (a curve the degree-4 basis holds exactly)."""
    return 68.0 + 0.4 * q + 0.2 * q * q


def readings(seed: int, low_from: int = -1, frames: int = 0, drop_pf: float = 0.0) -> np.ndarray:
    """c per frame: truth plus noise, drop_pf lower over `frames` frames from `low_from`."""
    c = truth_pf(POSES) + np.random.default_rng(seed).normal(0.0, 0.01, N)
    c[max(low_from, 0) : max(low_from, 0) + frames] -= drop_pf
    return c


def fusion_run(c: np.ndarray, hold_drop: bool, kernel: str) -> list:
    """Fusion (no device: the arm moves, the pose model alone) over the frames; its Decisions."""
    f = Fusion(1, 1, ModelConfig(hold_drop=hold_drop), kernel=kernel, period_s=PERIOD_S)
    return [f.step(PERIOD_S * i, c[i : i + 1], POSES[i : i + 1], None) for i in range(N)]


@functools.cache
def learning_frames(kernel: str) -> tuple[int, ...]:
    """Frames of the spike-free run where the fit in charge learns unjudged (not ready or the pose
    not seen, a sample learnt before): where hold_above_pf, and hold_drop, apply. A frame's flags
    come from the frames before it, so a spike there finds the fit as this run does."""
    out = []
    for i, d in enumerate(fusion_run(readings(1), True, kernel)):
        m = d.model
        if m.valid[0] and not m.arbitrating[0] and not (m.ready[0] and m.seen[0]) and m.n_fit[0] > 0:
            out.append(i)
    return tuple(out)


def test_the_run_learns_at_many_unseen_poses():
    frames = learning_frames("compiled")
    assert frames == learning_frames("numpy")
    assert len(frames) > 20 and max(frames) > N // 3  # not only at the start


@settings(max_examples=20, deadline=None)
@given(
    spike_pf=st.floats(0.6, 3.0),  # below the fit by more than hold_above_pf (0.5)
    where=st.integers(0, 10**6),  # which learning frame (so which unseen pose)
    kernel=st.sampled_from(["compiled", "numpy"]),
)
def test_a_negative_spike_at_an_unseen_pose_is_not_learnt(spike_pf, where, kernel):
    frames = learning_frames(kernel)
    i0 = frames[where % len(frames)]
    decisions = fusion_run(readings(1, i0, 1, spike_pf), True, kernel)
    ref = np.array([d.model.ref_pf[0] for d in decisions])
    err = ref[i0 + 1 :] - truth_pf(POSES[i0 + 1 :])
    assert np.max(np.abs(err)) <= 0.1, (i0, POSES[i0], float(np.max(np.abs(err))))
    assert not any(bool(d.contact[0]) for d in decisions), i0
    assert decisions[i0 + 1].model.n_fit[0] == decisions[i0].model.n_fit[0]  # the spike: not learnt


def bank_steps(c: np.ndarray, cfg: ModelConfig, kernel: str, skip: int = -1) -> list:
    """A bank's steps over the frames with hold_above_pf; frame `skip` evaluated, not learnt."""
    bank = PoseModelBank(1, 1, cfg, kernel=kernel, period_s=PERIOD_S)
    return [
        bank.update(c[i : i + 1], POSES[i : i + 1], learn=i != skip, hold_above_pf=HOLD_PF) for i in range(N)
    ]


# never trusted (no pose is ever seen): every frame is a learning frame, judged by hold_above_pf alone
LEARNING = ModelConfig(min_seen=10**6, hold_drop=False)


@settings(max_examples=20, deadline=None)
@given(
    drop_pf=st.floats(0.6, 3.0),
    start=st.integers(1, N - 3),
    frames=st.integers(2, N),  # (up to the end of the run)
    kernel=st.sampled_from(["compiled", "numpy"]),
)
def test_a_drop_of_two_frames_or_more_is_learnt_from_its_second(drop_pf, start, frames, kernel):
    """With hold_drop a drop lasting >= 2 frames is learnt as the bank without it learns it with
    only its first frame left out (every step the same while the drop lasts more than
    hold_above_pf below the fit, and at the frame after): the reference follows the drop one frame
    later and no more. (After it, a sample below the fit by more than that starts a drop again.)"""
    c = readings(2, start, frames, drop_pf)
    held = bank_steps(c, ModelConfig(**{**LEARNING.__dict__, "hold_drop": True}), kernel)
    first_left_out = bank_steps(c, LEARNING, kernel, skip=start)
    end = min(start + frames, N)  # the first frame after the drop
    below = [held[i].ref_pf[0] - c[i] > HOLD_PF for i in range(start + 1, end)]
    last = start + 1 + below.index(False) if False in below else end  # still a drop run through here
    for i in range(min(last + 1, N)):
        same_step(held[i], first_left_out[i], f"frame {i}")
    assert held[start + 1].n_fit[0] == held[start].n_fit[0]  # the first frame left out
    assert held[start + 2].n_fit[0] == held[start].n_fit[0] + 1  # the second learnt


def test_on_by_default_and_read_from_the_model_table():
    assert ModelConfig().hold_drop
    assert configs_from_mapping({"hold_drop": False})[0].hold_drop is False
    board = '[[boards]]\nport = "/dev/null"\n[[boards.sensors]]\nname = "s0"\nchannel = 0\n'
    assert loads_config(board + "[model]\nhold_drop = false\n").model == {"hold_drop": False}


def test_off_learns_the_first_drop_and_the_equivalence_runs_meet_first_drops(monkeypatch):
    """Off, the bank learns a drop at once (as before the option); and the random runs of the kernel
    equivalence tests (test_model_kernel.run_pair, test_model_fusion_kernel._run) with the option on
    meet first drops, so they check the compiled and numpy paths hold them alike."""
    c = readings(2, 100, 1, 1.0)
    steps = bank_steps(c, LEARNING, "compiled")
    assert steps[101].n_fit[0] == steps[100].n_fit[0] + 1
    first_drops = [0]
    update = PoseModelBank.update

    def counted(self, *a, **kw):  # noqa: ANN001, ANN002, ANN003, ANN202
        before = self.dropped.copy()
        step = update(self, *a, **kw)
        first_drops[0] += int(np.sum(self.dropped & ~before)) if self._compiled else 0
        return step

    monkeypatch.setattr(PoseModelBank, "update", counted)
    cfg = ModelConfig(degree=3, gamma=20, epsilon=4, min_samples=8, hold_drop=True)
    run_pair(1, 4, 2, 800, cfg, None)
    assert first_drops[0] > 0
    first_drops[0] = 0
    model = ModelConfig(**{**SMALL.__dict__, "hold_drop": True})
    f = Fusion(3, 2, model, FusionConfig(settle_s=0.3, still_hold_s=0.1, learning_floor_s=0.2))
    for t, ci, q, device in fusion_frames(5, 3, 2, 400, True, True):
        before = f.bank.dropped.copy()
        f.step(t, ci, q, device)
        first_drops[0] += int(np.sum(f.bank.dropped & ~before))
    assert first_drops[0] > 0
