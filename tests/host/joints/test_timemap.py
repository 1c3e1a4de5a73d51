"""Device-time unwrapping and mapping onto host time (offset, drift, 2^30 µs wrap, delay jitter)."""

from __future__ import annotations

import numpy as np
import pytest
from capskin.joints import T_WRAP_US, DeviceClock, TickUnwrapper
from hypothesis import given, settings
from hypothesis import strategies as st


@settings(max_examples=200, deadline=None)
@given(
    start=st.integers(0, T_WRAP_US - 1), steps=st.lists(st.integers(-1000, T_WRAP_US // 2 - 1), max_size=50)
)
def test_unwrap_recovers_the_continuous_count(start, steps):
    u = TickUnwrapper()
    assert u.unwrap(start) == start
    total = start
    for s in steps:
        total += s
        assert u.unwrap(total % T_WRAP_US) == total


def test_unwrap_rejects_out_of_range():
    with pytest.raises(ValueError, match="outside"):
        TickUnwrapper().unwrap(T_WRAP_US)


@settings(max_examples=40, deadline=None)
@given(
    offset_s=st.floats(-1e6, 2e9),
    drift_ppm=st.floats(-500, 500),
    start_us=st.integers(0, T_WRAP_US - 1),
    max_delay_ms=st.floats(0.0, 5.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_mapping_follows_offset_and_drift_through_the_wrap(offset_s, drift_ppm, start_us, max_delay_ms, seed):
    """After a warm-up the mapped time is within the delay jitter of the true sampling time."""
    rng = np.random.default_rng(seed)
    clock = DeviceClock(window=256)
    period_us = 10_000
    n = 3000  # 30 s of frames; with start near the wrap this crosses it
    worst = 0.0
    prev = 0.0
    for k in range(n):
        dev_us = start_us + k * period_us
        true_host = offset_s + (1 + drift_ppm * 1e-6) * dev_us * 1e-6
        delay = rng.uniform(0, max_delay_ms * 1e-3)
        if k % 50 == 0:
            delay = 0.0  # some frames arrive with the minimum delay (as USB does often)
        mapped = clock.update(dev_us % T_WRAP_US, true_host + delay)
        assert k == 0 or mapped > prev  # frames stay in order whatever the delays
        prev = mapped
        if k > 500:
            worst = max(worst, abs(mapped - true_host))
    assert worst <= max_delay_ms * 1e-3 + 2e-4
    assert clock.drift == pytest.approx(drift_ppm * 1e-6, abs=1e-4 + max_delay_ms * 1e-4)


def test_reset_forgets_the_old_board():
    clock = DeviceClock()
    for k in range(100):
        clock.update(5_000_000 + k * 10_000, 1000.0 + k * 0.01)
    clock.reset()  # board restarted: device time begins at 0 again
    t = clock.update(0, 2000.0)
    assert t == pytest.approx(2000.0)


@settings(max_examples=30, deadline=None)
@given(
    speed=st.floats(0.5, 20.0),
    start_us=st.integers(0, T_WRAP_US - 1),
    arrival0_s=st.floats(0.0, 1e6),
    seed=st.integers(0, 2**32 - 1),
)
def test_own_time_is_the_boards_time_from_its_first_frame(speed, start_us, arrival0_s, seed):
    """own_time (a simulated board, --fast): frames 10 ms apart in device time are 10 ms apart on
    the output, through the 2^30 µs wrap, whatever the arrival times (here `speed` x the wall clock,
    with jitter); the host-time fit instead follows the arrivals, so at speed 5 it compresses."""
    rng = np.random.default_rng(seed)
    own, host = DeviceClock(own_time=True), DeviceClock()
    out_own, out_host = [], []
    for i in range(2000):
        dev_us = start_us + i * 10_000
        arrival = arrival0_s + i * 0.01 / speed + rng.uniform(0, 2e-3)
        out_own.append(own.update(dev_us % T_WRAP_US, arrival))
        out_host.append(host.update(dev_us % T_WRAP_US, arrival))
    assert out_own[0] == pytest.approx(arrival0_s, abs=3e-3)
    assert np.allclose(np.diff(out_own), 0.01, atol=1e-6)
    span_host = out_host[-1] - out_host[0]
    if speed > 5.0:
        assert span_host < 0.5 * (out_own[-1] - out_own[0])  # what the demo figures showed before
