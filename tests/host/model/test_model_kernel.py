"""The compiled per-frame path (model/kernel.py) against the bank's numpy path, frame by frame."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest
from capskin.model import ModelConfig, PoseModelBank
from capskin.model.bank import EVENT_ADOPTED, EVENT_DRAW, EVENT_KEPT, EVENT_TRIGGER, ModelStep
from capskin.model.kernel import spd_inverse, spd_solve
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

REL = 1e-9


def same_step(a: ModelStep, b: ModelStep, where: str) -> None:
    """Every field equal: decisions and counts exactly, floats within REL (relative, or absolute below 1)."""
    for f in fields(ModelStep):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if not isinstance(x, np.ndarray):
            assert x == y, (where, f.name, x, y)
            continue
        assert x.dtype == y.dtype and x.shape == y.shape, (where, f.name, x.dtype, y.dtype)
        if x.dtype.kind == "f":
            scale = np.maximum(1.0, np.abs(y))
            assert np.all(np.abs(x - y) <= REL * scale), (where, f.name, x, y)
        else:
            assert np.array_equal(x, y), (where, f.name, x, y)


def run_pair(seed: int, k: int, nj: int, n: int, cfg: ModelConfig, masks: np.ndarray | None):
    """Feed the same random frames (poses, NaN samples and poses, steps that trigger, per-sensor
    learn/hold flags) to a compiled and a numpy bank; compare every step. Returns the events seen."""
    rng = np.random.default_rng(seed)
    banks = [PoseModelBank(k, nj, cfg, joint_masks=masks, kernel=kern) for kern in ("compiled", "numpy")]
    assert banks[0]._compiled and not banks[1]._compiled
    phase = rng.uniform(0, 6, nj)
    rate = rng.uniform(0.005, 0.03, nj)
    level = np.zeros(k)
    events = set()
    for i in range(n):
        q = 2.5 * np.sin(rate * i + phase)
        if rng.random() < 0.02:
            q[rng.integers(nj)] = np.nan
        if rng.random() < 0.015:  # a step on some sensors: triggers, then kept/adopted/draw
            level = np.where(rng.random(k) < 0.5, rng.choice([0.0, 1.5, -2.0, 0.3], k), level)
        c = 68 + 0.4 * np.sin(q[0] if np.isfinite(q[0]) else 0.0) + level + rng.normal(0, 0.01, k)
        c[rng.random(k) < 0.03] = np.nan
        kw: dict = {}
        if rng.random() < 0.3:
            kw["learn"] = rng.random(k) < 0.9
        if rng.random() < 0.5:
            kw["hold_above_pf"] = 0.2 if rng.random() < 0.5 else rng.uniform(0.05, 0.5, k)
            kw["release"] = rng.random(k) < 0.5
        if rng.random() < 0.2:
            kw["hold_candidate"] = rng.random(k) < 0.3
        steps = [b.update(c, q, **kw) for b in banks]
        same_step(steps[0], steps[1], f"frame {i}")
        events.update(int(e) for e in steps[0].event)
    return events, banks


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    k=st.integers(1, 6),
    nj=st.integers(1, 3),
    degree=st.integers(0, 4),
    epsilon=st.integers(1, 6),
    gamma=st.integers(1, 30),
    masked=st.booleans(),
    leverage_max=st.sampled_from([0.0, 2.0, 10.0]),
    rise_band_pf=st.sampled_from([0.0, 0.02]),
    tie_margin_pf=st.sampled_from([0.0, 0.05]),
    hold_drop=st.booleans(),
)
def test_compiled_path_steps_like_the_numpy_path(  # noqa: PLR0913
    seed, k, nj, degree, epsilon, gamma, masked, leverage_max, rise_band_pf, tie_margin_pf, hold_drop
):
    cfg = ModelConfig(
        degree=degree,
        epsilon=epsilon,
        gamma=gamma,
        min_samples=8,
        beta_pf=0.5,
        leverage_max=leverage_max,
        rise_band_pf=rise_band_pf,
        rise_every=4,
        tie_margin_pf=tie_margin_pf,
        hold_drop=hold_drop,
    )
    masks = None
    if masked:
        masks = np.random.default_rng(seed).random((k, nj)) < 0.6
        masks[:, 0] = True
    run_pair(seed, k, nj, 500, cfg, masks)


def test_the_random_runs_reach_every_arbitration_outcome():
    """The equivalence runs exercise what they claim: triggers and all three outcomes."""
    events = set()
    for seed in range(4):
        got, _ = run_pair(seed, 4, 2, 1500, ModelConfig(degree=3, gamma=20, epsilon=4), None)
        events |= got
    assert {EVENT_TRIGGER, EVENT_KEPT, EVENT_ADOPTED, EVENT_DRAW} <= events


def test_compiled_state_restores_into_a_numpy_bank():
    """The two paths keep one state: a compiled bank's state loads into a numpy bank, which then
    steps like the compiled one."""
    cfg = ModelConfig(degree=3, gamma=20, epsilon=4)
    _, (fast, _) = run_pair(7, 3, 2, 600, cfg, None)
    slow = PoseModelBank(3, 2, cfg, kernel="numpy")
    slow.load_state(fast.state())
    rng = np.random.default_rng(1)
    for i in range(200):
        q = np.array([np.sin(0.02 * i), np.cos(0.01 * i)])
        c = 68 + rng.normal(0, 0.01, 3)
        same_step(fast.update(c, q), slow.update(c, q), f"frame {i}")


def test_strided_and_read_only_inputs_step_alike():
    """Inputs the caller holds as column views or read-only arrays: the same steps on both paths."""
    rng = np.random.default_rng(3)
    c_all = 68 + rng.normal(0, 0.01, (300, 8))[:, ::2]  # (300, 4), rows strided
    q_all = np.stack([np.sin(0.02 * np.arange(300)), np.cos(0.03 * np.arange(300))], axis=1)
    q_all.setflags(write=False)
    banks = [PoseModelBank(4, 2, ModelConfig(degree=2), kernel=kern) for kern in ("compiled", "numpy")]
    for i in range(300):
        steps = [b.update(c_all[i], q_all[i], learn=c_all[i] > 0) for b in banks]
        same_step(steps[0], steps[1], f"frame {i}")


@pytest.mark.parametrize("opt", [{"local_cell_rad": 0.2}, {"direction_terms": True}])
def test_opt_in_terms_run_on_the_numpy_path(opt):
    assert not PoseModelBank(2, 2, ModelConfig(**opt))._compiled
    assert PoseModelBank(2, 2, ModelConfig())._compiled


def test_unknown_kernel_is_refused():
    with pytest.raises(ValueError, match="kernel"):
        PoseModelBank(1, 1, kernel="fast")


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), p=st.integers(1, 20), ridge=st.floats(1e-3, 10.0))
def test_spd_inverse_matches_numpy(seed, p, ridge):
    x = np.random.default_rng(seed).normal(size=(3 * p, p))
    a = x.T @ x + ridge * np.eye(p)
    out = np.empty((p, p))
    assert spd_inverse(a, out)
    np.testing.assert_allclose(out @ a, np.eye(p), atol=1e-8 * np.linalg.cond(a))
    assert np.array_equal(out, out.T)
    r = np.random.default_rng(seed + 1).normal(size=p)
    theta = np.empty(p)
    assert spd_solve(a, r, np.empty((p, p)), np.empty(p), theta)
    np.testing.assert_allclose(a @ theta, r, atol=1e-8 * np.linalg.cond(a) * max(1.0, np.abs(r).max()))


def test_spd_inverse_refuses_an_indefinite_matrix():
    out = np.full((2, 2), 7.0)
    bad = np.array([[1.0, 2.0], [2.0, 1.0]])
    assert not spd_inverse(bad, out)
    assert not spd_solve(bad, np.ones(2), np.empty((2, 2)), np.empty(2), out[0])
    assert np.all(out == 7.0)
