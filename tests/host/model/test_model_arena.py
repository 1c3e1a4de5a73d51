"""The bank's arena (one buffer per dtype for the kernels' state): the kernels' views are the
bank's arrays, they stay so through rebase, regrouping and load_state, and the trigger frame's
batched kernel steps like the numpy path across several blocks of sensors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from capskin.model import ModelConfig, PoseModelBank
from capskin.model import kernel as compiled
from capskin.model.arena import Slot
from capskin.model.bank import _BOUND, EVENT_TRIGGER
from capskin.model.fits import _unique_rows
from hypothesis import given, settings
from hypothesis import strategies as st
from test_model_kernel import same_step


def owners(bank: PoseModelBank) -> dict[str, object]:
    return {"": bank, "fits": bank.fits, "old": bank.old}


def assert_bound(bank: PoseModelBank) -> None:
    """Every bound attribute is still its arena view, and `_state`'s views are the arena's."""
    arena, own = bank._arena, owners(bank)
    for name, (owner, attr) in _BOUND.items():
        assert arena.bound(own[owner], attr, name), (owner, attr)
    got = compiled.state_layout(*arena.buffers)
    for i, (name, _) in enumerate(compiled.STATE_FIELDS):
        v = arena.views[name]
        assert tuple(got[i]) == (v.ctypes.data, v.size, v.ndim), name


def frames(seed: int, n: int, k: int):
    rng = np.random.default_rng(seed)
    for i in range(n):
        q = np.array([2.0 * np.sin(0.013 * i), 1.5 * np.cos(0.007 * i)])
        level = 1.5 if (i // 150) % 2 else 0.0  # steps on every sensor at once: all trigger together
        yield 68 + 0.3 * np.sin(q[0]) + level + rng.normal(0, 0.01, k), q


def test_the_kernels_see_the_bank_arrays_through_rebase_triggers_and_load():
    bank = PoseModelBank(3, 2, ModelConfig(degree=3, gamma=10, epsilon=3))
    assert_bound(bank)
    for c, q in frames(0, 400, 3):  # the fit range grows (rebase), splits open and close
        bank.update(c, q)
    assert bank.basis.n_rebases > 0
    assert_bound(bank)
    other = PoseModelBank(3, 2, ModelConfig(degree=3, gamma=10, epsilon=3))
    other.load_state(bank.state())
    assert_bound(other)
    np.testing.assert_array_equal(other.fits.gpinv, bank.fits.gpinv)


@pytest.mark.parametrize("k", [1, 9, 19])  # one, two and three blocks of compiled.LANES sensors
def test_all_sensors_triggering_at_once_step_like_the_numpy_path(k):
    cfg = ModelConfig(degree=4, gamma=12, epsilon=4, min_samples=20)
    banks = [PoseModelBank(k, 2, cfg, kernel=kern) for kern in ("compiled", "numpy")]
    for b in banks:
        b.fits._regroup(np.arange(k), by_mask=False)  # one group each, as the benchmark's worst case
    triggered = 0
    for i, (c, q) in enumerate(frames(1, 700, k)):
        steps = [b.update(c, q) for b in banks]
        same_step(steps[0], steps[1], f"frame {i}")
        triggered = max(triggered, int(np.count_nonzero(steps[0].event == EVENT_TRIGGER)))
    assert triggered == k
    assert_bound(banks[0])


def test_a_slot_copies_into_its_storage():
    class Holder:
        x = Slot()

    h = Holder()
    h.x = first = np.zeros(3)
    h.x = np.arange(3.0)
    assert h.x is first and np.array_equal(first, [0.0, 1.0, 2.0])
    h.x += 1  # an augmented assignment hands back the array itself
    assert h.x is first and np.array_equal(first, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        h.x = np.zeros(4)
    assert vars(h)["x"] is first  # an ordinary attribute for the state walk


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 40), p=st.integers(1, 60), binary=st.booleans())
def test_unique_rows_is_numpys_unique_over_rows(seed, m, p, binary):
    rng = np.random.default_rng(seed)
    rows = (rng.random((m, p)) < 0.5).astype(np.float64)
    rows[rng.random(m) < 0.5] = rows[0]  # repeats
    if not binary:
        rows[0, 0] = 0.5  # not a 0/1 mask: numpy's own unique
    masks, which = _unique_rows(rows)
    want, inv = np.unique(rows, axis=0, return_inverse=True)
    np.testing.assert_array_equal(masks, want)
    np.testing.assert_array_equal(which, inv.reshape(m))


def left_looking(a: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The factor and solve one lane had before the right-looking kernel, in plain Python floats
    (IEEE doubles, no fused multiply-add): L by dot products in the order m = 0, 1, .., scaled by
    1 / diag; then L y = r and L^T x = y, each by its row's terms in ascending m."""
    p = a.shape[0]
    low, inv = np.zeros((p, p)), np.zeros(p)
    for j in range(p):
        for i in range(j, p):
            v = float(a[i, j])
            for m in range(j):
                v -= float(low[i, m]) * float(low[j, m])
            if i == j:
                low[j, j] = math.sqrt(v)
                inv[j] = 1.0 / low[j, j]
            else:
                low[i, j] = v * inv[j]
    y = np.zeros(p)
    for i in range(p):
        v = float(r[i])
        for m in range(i):
            v -= float(low[i, m]) * float(y[m])
        y[i] = v * inv[i]
    x = np.zeros(p)
    for i in range(p - 1, -1, -1):
        v = float(y[i])
        for m in range(i + 1, p):
            v -= float(low[m, i]) * float(x[m])
        x[i] = v * inv[i]
    return low, x


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), p=st.integers(1, 16), nl=st.integers(1, compiled.LANES))
def test_lane_factors_and_solves_are_the_left_looking_ones_to_the_bit(seed, p, nl):
    """split_off_packed's right-looking Cholesky and solve over nl lanes give, lane by lane, the
    left-looking factor and solve of that lane's matrix alone, to the bit (so the frozen fits,
    and every decision from them, are what they were)."""
    rng = np.random.default_rng(seed)
    mats = []
    for _ in range(nl):
        x = rng.normal(size=(rng.integers(1, 3 * p + 1), p))
        mats.append(x.T @ x + rng.uniform(1e-3, 1.0) * np.eye(p))
    r = rng.normal(size=(p, nl))
    lanes = np.full((p, p, compiled.LANES), np.nan)  # lanes past nl are not read
    lanes[:, :, :nl] = np.stack(mats, axis=2)
    lane_r = np.full((p, compiled.LANES), np.nan)
    lane_r[:, :nl] = r
    inv_d = np.empty((p, compiled.LANES))
    assert compiled._cholesky_lanes(lanes, inv_d, nl)
    compiled._solve_lanes(lanes, inv_d, lane_r, np.empty(compiled.LANES), nl)
    for b, a in enumerate(mats):
        low, theta = left_looking(a, r[:, b])
        np.testing.assert_array_equal(np.tril(lanes[:, :, b]), low)
        np.testing.assert_array_equal(lane_r[:, b], theta)
        np.testing.assert_allclose(
            a @ theta, r[:, b], atol=1e-8 * np.linalg.cond(a) * max(1.0, np.abs(r).max())
        )


def test_lane_factor_refuses_an_indefinite_lane():
    lanes = np.zeros((2, 2, compiled.LANES))
    lanes[:, :, :3] = np.eye(2)[:, :, None]
    lanes[1, 1, 2] = -1.0
    assert not compiled._cholesky_lanes(lanes, np.empty((2, compiled.LANES)), 3)


@pytest.mark.parametrize("k", [3, compiled.LANES + 6, 2 * compiled.LANES + 2])
def test_the_frozen_g_left_for_the_gap_frames_is_the_numpy_paths(k):
    """All sensors trigger together (one, two and three blocks of LANES): the compiled bank leaves
    old_gd for the frames after the trigger; its steps, and the frozen G whenever it is read
    (state() part-way through the gap, after it, at the end), match the numpy path's."""
    cfg = ModelConfig(degree=3, gamma=12, epsilon=5, min_samples=20)
    banks = [PoseModelBank(k, 2, cfg, kernel=kern) for kern in ("compiled", "numpy")]
    for b in banks:
        b.fits._regroup(np.arange(k), by_mask=False)
    deferred, looked = 0, 0
    for i, (c, q) in enumerate(frames(2, 700, k)):
        steps = [b.update(c, q) for b in banks]
        same_step(steps[0], steps[1], f"frame {i}")
        if banks[0]._pend is not None:
            deferred += 1
            if i % 3 == 0:  # state() writes what is left; on the other frames the share per frame does
                looked += 1
                gd = [b.state()["old.gd"] for b in banks]
                np.testing.assert_allclose(gd[0], gd[1], rtol=1e-9, atol=1e-9)
                assert banks[0]._pend is None
    assert deferred and looked
    gd = [b.state()["old.gd"] for b in banks]
    np.testing.assert_allclose(gd[0], gd[1], rtol=1e-9, atol=1e-9)
