"""OfflinePipeline's compiled pF <-> counts (pipeline/counts_kernel.py) equal protocol.units bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from capskin.pipeline import counts_kernel
from capskin.pipeline.device_view import channel_arrays
from capskin.pipeline.offline import OfflinePipeline
from capskin.pipeline.policy import RESULT_BITS, device_result, device_result_of_rows
from capskin.protocol import ChannelConfig
from capskin.protocol.keys import PROX_SCALE
from capskin.protocol.units import RAW_FULL_SCALE, counts_to_pf, pf_to_counts
from hypothesis import given, settings
from hypothesis import strategies as st

channels = st.builds(
    ChannelConfig,
    st.just("e"),
    st.integers(100, 100_000_000),
    st.integers(0, 100_000_000),
    st.integers(1_000, 60_000_000),
    st.sampled_from([1, 2]),
)
capacitance = st.floats(-40.0, 1e4, allow_nan=False) | st.sampled_from(
    [0.0, -33.0, 1e-9, 1e300, math.nan, math.inf, -math.inf]
)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(channels, capacitance, st.integers(0, RAW_FULL_SCALE)), min_size=1, max_size=8))
def test_to_counts_is_pf_to_counts_of_each_fresh_channel(cases):
    chans = [ch for ch, _, _ in cases]
    c = np.array([v for _, v, _ in cases])
    last = np.array([r for _, _, r in cases], dtype=np.int64)
    raw, fresh = last.copy(), np.zeros(len(cases), dtype=bool)
    a = channel_arrays(chans)
    ok = counts_kernel.to_counts(c, counts_kernel.channel_table(a), raw, fresh)
    want_ok = True
    for j, (ch, v) in enumerate(zip(chans, c.tolist(), strict=True)):
        assert fresh[j] == (math.isfinite(v) and v + ch.c_tank_ff * 1e-3 > 0)
        if not fresh[j]:
            assert raw[j] == last[j]  # no conversion: the count is repeated
            continue
        try:
            assert raw[j] == int(pf_to_counts(np.array([v]), ch)[0]) == pf_to_counts(v, ch)
        except ValueError:
            want_ok = False
    assert ok == want_ok


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(channels, st.integers(-5, RAW_FULL_SCALE), st.integers(-5, RAW_FULL_SCALE), st.booleans()),
        min_size=1,
        max_size=8,
    )
)
def test_to_pf_is_counts_to_pf_where_there_is_a_count(cases):
    chans = [ch for ch, _, _, _ in cases]
    raw = np.array([r for _, r, _, _ in cases], dtype=np.int64)
    base = np.array([b for _, _, b, _ in cases], dtype=np.int64)
    fresh = np.array([f for _, _, _, f in cases])
    seen_pf, base_pf = np.empty(len(cases)), np.empty(len(cases))
    a = channel_arrays(chans)
    counts_kernel.to_pf(raw, base, fresh, a.l_nh, a.c_tank_ff, a.f_ref_hz, a.fin_sel, seen_pf, base_pf)
    for j, ch in enumerate(chans):
        want_seen = counts_to_pf(np.array([raw[j]]), ch)[0] if fresh[j] and raw[j] > 0 else math.nan
        want_base = counts_to_pf(np.array([base[j]]), ch)[0] if base[j] > 0 else math.nan
        assert np.array_equal([seen_pf[j], base_pf[j]], [want_seen, want_base], equal_nan=True)
        if fresh[j] and raw[j] > 0:
            assert seen_pf[j] == counts_to_pf(int(raw[j]), ch)  # the scalar path too


def test_offline_pipeline_refuses_a_capacitance_the_chip_cannot_count():
    pipe = OfflinePipeline(["a"], ["j"], channels=[ChannelConfig("a", 18000, 0, 40_000_000, 2)])
    with pytest.raises(ValueError, match="electrode \\+ tank capacitance must be positive"):
        pipe.step(0.0, [1e-320], [0.0])


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            channels,
            st.integers(-5, RAW_FULL_SCALE),
            st.integers(-5, RAW_FULL_SCALE),
            st.integers(0, PROX_SCALE),
            st.integers(0, 0xFFFF),
            st.booleans(),
        ),
        min_size=1,
        max_size=8,
    ),
    st.lists(st.booleans(), min_size=8, max_size=8),
)
def test_device_frame_is_to_pf_and_device_result(cases, justified):
    """OfflinePipeline's one-pass device result equals to_pf, prox / PROX_SCALE and policy.device_result."""
    k = len(cases)
    chans = [c[0] for c in cases]
    raw, base, prox, flags = (np.array([c[i] for c in cases], dtype=np.int64) for i in range(1, 5))
    fresh = np.array([c[5] for c in cases])
    a = channel_arrays(chans)
    want_seen, want_base = np.empty(k), np.empty(k)
    counts_kernel.to_pf(raw, base, fresh, a.l_nh, a.c_tank_ff, a.f_ref_hz, a.fin_sel, want_seen, want_base)
    just = np.array(justified[:k])
    want = device_result(flags, want_base, prox / PROX_SCALE, just)
    seen_pf, dev, bits = np.empty(k), np.empty((2, k)), np.empty((len(RESULT_BITS), k), dtype=bool)
    state = np.array((raw, base, prox, flags), dtype=np.int64)
    table = counts_kernel.channel_table(a)
    counts_kernel.device_frame(state, fresh, table, PROX_SCALE, RESULT_BITS, seen_pf, dev, bits)
    got = device_result_of_rows(dev[0], dev[1], bits, just)
    assert np.array_equal(seen_pf, want_seen, equal_nan=True)
    for field in ("base_pf", "proximity", "contact", "degraded", "ref_degraded", "justified"):
        w, g = getattr(want, field), getattr(got, field)
        assert g.dtype == w.dtype and np.array_equal(g, w, equal_nan=True), field
