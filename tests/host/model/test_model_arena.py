"""The bank's arena (one buffer per dtype for the kernels' state): the kernels' views are the
bank's arrays, they stay so through rebase, regrouping and load_state, and the trigger frame's
batched kernel steps like the numpy path across several blocks of sensors."""

from __future__ import annotations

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
