"""units: counts_to_pf against the datasheet formula, and its inverse pf_to_counts (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from capskin.protocol import ChannelConfig, counts_to_pf, pf_to_counts
from capskin.protocol.units import pf_per_count
from hypothesis import given, settings
from hypothesis import strategies as st

channels = st.builds(
    ChannelConfig,
    st.just("e"),
    st.integers(1_000, 1_000_000),  # 1 uH .. 1 mH
    st.integers(1_000, 1_000_000),  # 1 pF .. 1 nF
    st.integers(1_000_000, 43_400_000),
    st.sampled_from([1, 2]),
)
REF = ChannelConfig("e0", 18000, 33000, 40_000_000, 1)


def formula_pf(raw: int, ch: ChannelConfig) -> float:
    """The contract's formula written out independently."""
    f_sensor = ch.fin_sel * ch.f_ref_hz * raw / 2**28
    c_total_f = 1 / ((ch.l_nh * 1e-9) * (2 * math.pi * f_sensor) ** 2)
    return c_total_f * 1e12 - ch.c_tank_ff / 1000


@settings(max_examples=200)
@given(channels, st.integers(1, 2**28 - 1))
def test_counts_to_pf_is_the_formula(ch, raw):
    assert counts_to_pf(raw, ch) == pytest.approx(formula_pf(raw, ch), rel=1e-12, abs=1e-9)
    assert counts_to_pf(np.array([raw, raw]), ch) == pytest.approx(
        [formula_pf(raw, ch)] * 2, rel=1e-12, abs=1e-9
    )


@settings(max_examples=200)
@given(channels, st.integers(1000, 2**28 - 1))
def test_counts_round_trip_exactly(ch, raw):
    c = counts_to_pf(raw, ch)
    if c + ch.c_tank_ff * 1e-3 <= 0:
        return
    assert pf_to_counts(c, ch) == raw
    assert pf_to_counts(np.array([c]), ch).tolist() == [raw]


@settings(max_examples=200)
@given(st.floats(0.0, 500.0))
def test_pf_round_trip_within_one_count(c_pf):
    raw = pf_to_counts(c_pf, REF)
    assert abs(counts_to_pf(raw, REF) - c_pf) <= 0.5 * pf_per_count(raw, REF) * 1.001


def test_capacitance_rises_as_the_count_falls_and_edges():
    raws = np.array([38_000_000, 38_100_000, 38_200_000])
    c = counts_to_pf(raws, REF)
    assert np.all(np.diff(c) < 0)
    assert counts_to_pf(0, REF) == math.inf
    assert counts_to_pf(np.array([0]), REF)[0] == np.inf
    with pytest.raises(ValueError, match="positive"):
        pf_to_counts(-40.0, REF)
    assert pf_to_counts(0.0, ChannelConfig("x", 1, 1, 1_000_000, 1)) == 2**28 - 1  # clipped at full scale


def _counts_to_pf_with_errstate(raw, channel):
    """counts_to_pf as it was written before the np.errstate block was removed (the reference)."""
    l_h = channel.l_nh * 1e-9
    r = np.asarray(raw, dtype=np.float64)
    with np.errstate(divide="ignore"):
        w = 2.0 * np.pi * (channel.fin_sel * channel.f_ref_hz * r / float(1 << 28))
        return np.where(r > 0, 1e12 / (l_h * w * w), np.inf) - channel.c_tank_ff * 1e-3


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.integers(-5, (1 << 28) - 1) | st.sampled_from([0, 1, (1 << 28) - 1]), min_size=1),
    st.integers(100, 100_000_000),
    st.integers(0, 100_000_000),
    st.integers(1_000, 60_000_000),
    st.sampled_from([1, 2]),
)
def test_array_conversion_is_bit_identical_to_the_errstate_form(raw, l_nh, c_tank_ff, f_ref_hz, fin_sel):
    ch = ChannelConfig("e", l_nh, c_tank_ff, f_ref_hz, fin_sel)
    got = counts_to_pf(np.array(raw), ch)
    want = _counts_to_pf_with_errstate(raw, ch)
    assert got.tobytes() == want.tobytes()


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-40.0, 1e4, allow_nan=False) | st.sampled_from([0.0, -33.0, 1e-9, 1e300]),
    st.integers(100, 100_000_000),
    st.integers(0, 100_000_000),
    st.integers(1_000, 60_000_000),
    st.sampled_from([1, 2]),
)
def test_scalar_pf_to_counts_equals_the_array_path(c_pf, l_nh, c_tank_ff, f_ref_hz, fin_sel):
    ch = ChannelConfig("e", l_nh, c_tank_ff, f_ref_hz, fin_sel)
    try:
        want = int(pf_to_counts(np.array([c_pf]), ch)[0])
    except ValueError:
        with pytest.raises(ValueError):
            pf_to_counts(c_pf, ch)
        return
    got = pf_to_counts(c_pf, ch)
    assert type(got) is int and got == want
