"""Joint interpolation to frame times, and staleness (never extrapolated, never silently fresh)."""

from __future__ import annotations

import numpy as np
import pytest
from capskin.joints import JointBuffer
from capskin.joints.buffer import STAMP_TOL_S
from hypothesis import given, settings
from hypothesis import strategies as st

times = st.lists(st.floats(0, 1000, allow_nan=False), min_size=2, max_size=30, unique=True).map(sorted)


@settings(max_examples=150, deadline=None)
@given(ts=times, slope=st.floats(-5, 5), icpt=st.floats(-3, 3), frac=st.floats(0, 1))
def test_linear_signal_is_reproduced_exactly_between_samples(ts, slope, icpt, frac):
    buf = JointBuffer(2, max_age_s=1e9)
    for t in ts:
        buf.push(t, [slope * t + icpt, -slope * t])
    q = t_q = ts[0] + frac * (ts[-1] - ts[0])
    st_ = buf.at(t_q)
    assert not st_.stale
    np.testing.assert_allclose(
        st_.angles_rad, [slope * q + icpt, -slope * q], atol=1e-6 * (1 + abs(slope) * 1000)
    )


@settings(max_examples=150, deadline=None)
@given(ts=times, vals=st.lists(st.floats(-3, 3), min_size=30, max_size=30), t_q=st.floats(-10, 1010))
def test_interpolation_stays_between_neighbours_and_staleness_is_by_age(ts, vals, t_q):
    max_age = 5.0
    buf = JointBuffer(1, max_age_s=max_age)
    for t, v in zip(ts, vals, strict=False):
        buf.push(t, [v])
    s = buf.at(t_q)
    if t_q < ts[0]:
        assert s.stale == (ts[0] - t_q > STAMP_TOL_S)  # before the first: stale past a stamp's rounding
    elif t_q >= ts[-1]:
        assert s.angles_rad[0] == vals[len(ts) - 1]  # held, not extrapolated
        assert s.stale == (t_q - ts[-1] > max_age)
    else:
        i = int(np.searchsorted(ts, t_q, side="right"))
        lo, hi = sorted((vals[i - 1], vals[i]))
        assert lo - 1e-9 <= s.angles_rad[0] <= hi + 1e-9
        assert s.stale == (ts[i] - ts[i - 1] > max_age)


def test_empty_is_stale_and_out_of_order_is_counted():
    buf = JointBuffer(1, 0.1)
    assert buf.at(0.0).stale and buf.at(0.0).angles_rad is None
    buf.push(1.0, [0.0])
    buf.push(0.5, [1.0])
    assert buf.n_out_of_order == 1 and len(buf) == 1
    with pytest.raises(ValueError, match="expected 1"):
        buf.push(2.0, [0.0, 1.0])
    with pytest.raises(ValueError, match="non-finite"):
        buf.push(2.0, [float("nan")])


def test_a_first_sample_a_stamp_rounding_after_the_frame_is_fresh_but_not_a_later_one():
    """ROS 2 stamps (sec, nanosec) at epoch times come back up to ~0.5 us off the float they were
    made from: a recording's first joint sample must still cover the frame stamped with it."""
    from capskin.joints.buffer import JointBuffer
    from capskin.ros2 import cdr

    t = 1797453280.5379043
    st = cdr.stamp(t)
    back = st.sec + st.nanosec * 1e-9
    buf = JointBuffer(1, 0.1)
    buf.push(max(back, t + 4e-7), [0.5])  # at least as late as the worst rounding seen
    assert not buf.at(t).stale
    late = JointBuffer(1, 0.1)
    late.push(t + 1e-3, [0.5])
    assert late.at(t).stale  # a millisecond later is not the same sample: before the first, stale
