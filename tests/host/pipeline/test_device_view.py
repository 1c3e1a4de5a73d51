"""The vectorised DeviceView gives the scalar per-channel counts_to_pf results bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from capskin.config import SensorConfig
from capskin.pipeline.device_view import DeviceView, device_view
from capskin.pipeline.policy import device_result, device_result_of_view
from capskin.protocol import ChannelConfig, Hello, Sample, counts_to_pf
from capskin.protocol.keys import PROX_SCALE
from hypothesis import given, settings
from hypothesis import strategies as st

RAW_MAX = (1 << 28) - 1

channel_st = st.builds(
    ChannelConfig,
    name=st.just("e"),
    l_nh=st.integers(100, 10_000_000),
    c_tank_ff=st.integers(1000, 100_000_000),
    f_ref_hz=st.integers(1000, 55_000_000),
    fin_sel=st.integers(1, 2),
)


def _hello(channels) -> Hello:
    return Hello("t", "t", 0x5449, 0x3055, tuple(channels), 10000, {}, 2060)


def _scalar(hello: Hello, sample: Sample, sensors) -> dict[str, np.ndarray]:
    """The per-channel loop the pipeline used before (the reference for the vectorised path)."""
    idx = [s.channel for s in sensors]
    return {
        "c_pf": np.array([counts_to_pf(sample.raw[i], hello.channels[i]) for i in idx]),
        "base_pf": np.array(
            [counts_to_pf(sample.base[i], hello.channels[i]) if sample.base[i] else np.nan for i in idx]
        ),
        "prox": np.array([min(sample.prox[i], PROX_SCALE) / PROX_SCALE for i in idx]),  # never above 1
        "flags": np.array([sample.flags[i] for i in idx], dtype=np.int64),
    }


@st.composite
def frames(draw):
    n = draw(st.integers(1, 64))
    channels = draw(st.lists(channel_st, min_size=n, max_size=n))
    counts = st.lists(st.one_of(st.just(0), st.integers(0, RAW_MAX)), min_size=n, max_size=n)
    raw, base = draw(counts), draw(counts)
    prox = draw(st.lists(st.integers(0, 0xFFFF), min_size=n, max_size=n))  # the wire allows 0xFFFF
    flags = draw(st.lists(st.integers(0, 0xFFFF), min_size=n, max_size=n))
    chans = draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=n, unique=True))
    sample = Sample(0, 0, tuple(raw), tuple(base), tuple(prox), tuple(flags))
    sensors = [SensorConfig(f"s{i}", ch) for i, ch in enumerate(chans)]
    return _hello(channels), sample, sensors


@settings(max_examples=300, deadline=None)
@given(frames())
def test_vectorised_equals_scalar_bit_for_bit(case):
    hello, sample, sensors = case
    got, want = DeviceView(hello, sensors)(sample), _scalar(hello, sample, sensors)
    for key in want:
        assert got[key].shape == want[key].shape and got[key].dtype == want[key].dtype, key
        # same bits: equal values, NaN where NaN, inf where inf (raw 0 = no oscillation)
        assert got[key].tobytes() == want[key].tobytes(), key


def test_a_sensor_beyond_the_board_or_the_frame_is_an_error():
    ch = ChannelConfig("e", 18000, 33000, 40_000_000, 2)
    with pytest.raises(ValueError, match="board has 4 channels, sensors need channel 5"):
        DeviceView(_hello([ch] * 4), [SensorConfig("s0", 5)])
    short = Sample(0, 0, (1, 2), (1, 2), (0, 0), (0, 0))
    with pytest.raises(ValueError, match="sample has 2 channels, sensors need channel 3"):
        device_view(_hello([ch] * 4), short, [SensorConfig("s0", 3)])


@settings(max_examples=300, deadline=None)
@given(frames(), st.booleans())
def test_the_device_result_made_with_the_view_is_device_results(case, with_justified):
    """policy.device_result_of_view (the rows DeviceView makes in its compiled pass) gives the
    arrays policy.device_result makes from the view's flags, base_pf and prox: values, NaNs, dtypes."""
    hello, sample, sensors = case
    v = DeviceView(hello, sensors)(sample)
    justified = np.arange(len(sensors)) % 2 == 0 if with_justified else None
    got = device_result_of_view(v, justified)
    want = device_result(v["flags"], v["base_pf"], v["prox"], justified)
    for name in ("base_pf", "proximity", "contact", "degraded", "ref_degraded"):
        a, b = getattr(got, name), getattr(want, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert np.array_equal(a, b, equal_nan=True), name
    assert got.justified is justified and type(got) is type(want)
