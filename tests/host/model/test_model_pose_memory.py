"""The pose memory of "learning" (model/pose_memory.py, `[model] learning_memory_rad`): the table
recalls each cell's lowest kept reading or forgets the cell, never another cell's; Fusion with it
reads a steep pose curve seen before as no touch, and still sees a touch there."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from capskin.model import ModelConfig
from capskin.model.config import FusionConfig
from capskin.model.fusion import Fusion
from capskin.model.pose_memory import EMPTY, PROBES, cell_key, recall, remember
from hypothesis import example, given, settings
from hypothesis import strategies as st

ops = st.lists(st.tuples(st.integers(0, 40), st.floats(-5, 5, allow_nan=False)), max_size=200)


@settings(max_examples=200, deadline=None)
@given(ops=ops, size=st.sampled_from([1, 2, 3, 8, 64]))
def test_a_cell_recalls_the_lowest_of_its_latest_readings_or_nothing(ops, size):
    """After any sequence of readings, a cell recalls NaN (forgotten: its chain was full) or the
    lowest of the readings kept since some point of its own history, never another cell's."""
    keys = np.full((2, size), EMPTY, dtype=np.int64)
    values = np.full((2, size), np.nan)
    history: dict[int, list[float]] = {}
    for key, value in ops:
        remember(keys, values, 1, key, value)
        history.setdefault(key, []).append(value)
        for k, seen in history.items():
            got = recall(keys, values, 1, k)
            assert math.isnan(got) or any(got == min(seen[j:]) for j in range(len(seen))), (k, got, seen)
    assert (keys[0] == EMPTY).all() and np.isnan(values[0]).all()  # the other sensor's row untouched


@settings(max_examples=100, deadline=None)
@given(ops=ops, size=st.integers(PROBES, 64))
def test_a_table_with_room_forgets_nothing(ops, size):
    """At most PROBES cells in a table of at least PROBES slots: every cell recalls its lowest."""
    cells = sorted({k for k, _ in ops})[:PROBES]
    keys = np.full((1, size), EMPTY, dtype=np.int64)
    values = np.full((1, size), np.nan)
    for key, value in ops:
        if key in cells:
            remember(keys, values, 0, key, value)
    for c in cells:
        assert recall(keys, values, 0, c) == min(v for k, v in ops if k == c)


@given(
    q=st.lists(st.floats(-4, 4, allow_nan=False), min_size=1, max_size=4),
    width=st.sampled_from([0.02, 0.1, 0.5]),
)
@example(q=[-1.0], width=0.5)  # cells -2 and -1: CPython's hash(-1) == hash(-2)
def test_poses_of_one_cell_share_its_key(q, width):
    key = cell_key(q, width)
    assert key >= 0
    inside = [(math.floor(x / width) + 0.5) * width for x in q]  # the cell's centre
    assert cell_key(inside, width) == key
    moved = [q[0] + width, *q[1:]]  # one cell along the first joint
    if math.floor(moved[0] / width) != math.floor(q[0] / width):
        assert cell_key(moved, width) != key


def test_no_cell_without_a_width_or_a_finite_pose():
    assert cell_key([0.3, 0.1], 0.0) == EMPTY
    assert cell_key([0.3, math.nan], 0.1) == EMPTY
    assert cell_key([math.inf], 0.1) == EMPTY


def test_a_cell_has_the_same_key_in_every_process():
    """A replay in worker processes (the scorer) and the daemon must keep the same cells: the key
    may not depend on Python's per-process hash salt."""
    code = "from capskin.model.pose_memory import cell_key; print(cell_key([0.31, -1.7, 2.2], 0.1))"
    got = {
        subprocess.run(
            [sys.executable, "-c", code], env=dict(os.environ, PYTHONHASHSEED=seed),
            capture_output=True, text=True, check=True,
        ).stdout.strip()
        for seed in ("0", "1", "12345")
    }  # fmt: skip
    assert got == {str(cell_key([0.31, -1.7, 2.2], 0.1))}


def _slow_then_fast(memory_rad: float, fusion_kernel: str):
    """Always "learning" (the fit never trusted, degree 1, so its guess never follows the curve): a
    2.5 pF bump of the link's curve (0.3 rad wide at 0.9 rad) crossed slowly (0.02 rad/s: the
    reading's own recent minimum follows it), then back and forth at 3 rad/s, with a 2 pF touch at
    8-9 s of the fast part. Returns (contact frames outside the touch in the fast part, the share
    of the touch reported as contact)."""
    model = ModelConfig(min_samples=10**6, gamma=10**5, degree=1)
    fu = Fusion(1, 1, model, FusionConfig(learning_memory_rad=memory_rad), fusion_kernel=fusion_kernel)
    dt = 0.01
    slow = np.arange(0.0, 1.8, 0.02 * dt)
    fast = 0.9 + 0.8 * np.sin(3.0 / 0.8 * np.arange(0, 12, dt))
    q = np.concatenate([slow, fast])
    t = np.arange(q.size) * dt
    t1 = t[slow.size]
    touch = (t >= t1 + 8) & (t < t1 + 9)
    c = 60 + 2.5 * np.exp(-(((q - 0.9) / 0.3) ** 2)) + np.where(touch, 2.0, 0.0)
    out = [fu.step(float(ti), [ci], [qi]) for ti, ci, qi in zip(t, c, q, strict=True)]
    assert all(d.mode == ("learning",) for d in out[1:])
    contact = np.array([d.contact[0] for d in out])
    assert not contact[t < t1].any()  # slowly, the floor alone keeps the curve from reading as contact
    return int(contact[(t >= t1) & ~touch].sum()), float(contact[touch].mean())


@pytest.mark.parametrize("fusion_kernel", ["compiled", "numpy"])
def test_a_steep_pose_curve_seen_before_is_no_touch_and_a_touch_there_still_is(fusion_kernel):
    false_off, touch_off = _slow_then_fast(0.0, fusion_kernel)
    assert false_off > 50  # without the memory, the fast crossings read as contact
    assert touch_off > 0.95
    false_on, touch_on = _slow_then_fast(0.05, fusion_kernel)
    assert false_on == 0
    assert touch_on > 0.95


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("learning_memory_rad", -0.1),
        ("learning_memory_rad", math.nan),
        ("learning_memory_rad", 7.0),
        ("learning_memory_cells", 0),
        ("learning_memory_cells", 1.5),
        ("learning_memory_cells", 10**6),
    ],
)
def test_a_bad_memory_setting_is_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        FusionConfig(**{field: value})


@pytest.mark.parametrize("value", [math.nan, math.inf, 101.0, True])
def test_a_bad_ceiling_is_refused_by_name(value):
    with pytest.raises(ValueError, match="learning_ceiling_pf"):
        FusionConfig(learning_ceiling_pf=value)
