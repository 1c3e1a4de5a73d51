"""Host contact is debounced and has hysteresis like the device's (firmware/DESIGN.md (b))."""

from __future__ import annotations

import numpy as np
import pytest
from capskin.model import FusionConfig, ModelConfig
from capskin.model.contact import ContactDebouncer
from capskin.model.fusion import MODE_LEARNING, DeviceResult, Fusion
from capskin.pipeline.offline import OfflinePipeline
from hypothesis import given, settings
from hypothesis import strategies as st

PERIOD_S = 0.01


@settings(max_examples=60, deadline=None)
@given(
    debounce=st.integers(1, 6),
    hysteresis_pf=st.floats(0.0, 0.9),
    dc=st.lists(st.floats(-1.0, 3.0), min_size=1, max_size=80),
    usable=st.lists(st.booleans(), min_size=80, max_size=80),
)
def test_debouncer_rules(debounce, hysteresis_pf, dc, usable):
    """Contact starts only after `debounce` consecutive usable samples above touch (unusable ones
    neither count nor break the run) and ends only at a usable sample at or below touch - hysteresis."""
    cfg = FusionConfig(debounce=debounce, hysteresis_pf=hysteresis_pf)
    deb = ContactDebouncer(1, cfg)
    prev = False
    usable_dc: list[float] = []
    for x, ok in zip(dc, usable, strict=False):
        now = bool(deb.update(np.array([68.0 + x]), np.array([68.0]), np.array([ok]))[0])
        if ok:
            usable_dc.append(x)
        if not ok:
            assert now == prev, "an unusable sample must hold the state"
        elif now and not prev:
            run = usable_dc[-debounce:]
            assert len(run) == debounce and all(v > cfg.touch_offset_pf for v in run)
        elif prev and not now:
            assert x <= cfg.touch_offset_pf - hysteresis_pf
        elif prev and now:
            assert x > cfg.touch_offset_pf - hysteresis_pf
        prev = now


@settings(max_examples=10, deadline=None)
@given(
    spikes=st.lists(st.integers(60, 189), min_size=1, max_size=12),  # x 10 samples: apart
    width=st.integers(1, 2),
    height_pf=st.floats(1.2, 5.0),
)
def test_short_spikes_while_moving_are_not_contact(spikes, width, height_pf):
    """While moving the host decides; spikes shorter than `debounce` are never contact where the pose
    model is trusted; one that lasts `prox_debounce` (2) samples is proximity from its second sample.
    Where it is "learning" after a local candidate won, a contact can come from the new fit's
    extrapolation (the known case below)."""
    _spikes_run(spikes, width, height_pf, learning_contact_ok=True)


def _spikes_run(spikes, width, height_pf, learning_contact_ok):
    fusion = Fusion(1, 1, ModelConfig(), FusionConfig(debounce=3))
    t = np.arange(2000) * PERIOD_S
    q = 2.0 * np.sin(1.3 * t)
    c = 68 + 0.6 * np.sin(q)
    starts = sorted({10 * s for s in spikes})
    for s in starts:
        c[s : s + width] += height_pf
    ends = [s + width for s in starts]
    for i in range(t.size):
        d = fusion.step(t[i], [c[i]], [q[i]])
        if i >= 600:
            assert d.moving  # the host decides (pose model, or learning after a local candidate won)
            into = [i - s for s, e in zip(starts, ends, strict=True) if s <= i < e]  # samples into a spike
            if not (learning_contact_ok and d.mode[0] == MODE_LEARNING):
                assert not d.contact[0], f"contact at sample {i} ({d.mode[0]}) from spikes at {starts}"
            if into and into[0] >= 1:  # (its first sample is the entry debounce's: see the test below)
                assert d.proximity[0] > 0.5 and not d.all_clear[0]


def test_spikes_that_let_a_local_candidate_win_give_no_contact_while_learning():
    """Found by hypothesis: spikes at 14.8/16/16.7/17.1 s; the one at 16 s splits the fit, a local
    candidate wins at 17.06 s, and 0.5 s later it is read at poses it has not seen. Its degree-4
    extrapolation there was 1 pF low ("learning" reported a contact for ~10 samples, a strict xfail
    until the fits were read inside the box of the poses they learnt: basis.py, bank.py)."""
    _spikes_run([148, 160, 167, 171], 1, 3.0, learning_contact_ok=False)


def test_held_touch_while_moving_is_contact_after_debounce():
    fusion = Fusion(1, 1, ModelConfig(), FusionConfig(debounce=4))
    t = np.arange(1000) * PERIOD_S
    q = 2.0 * np.sin(1.3 * t)
    c = 68 + 0.6 * np.sin(q)
    c[800:] += 1.5
    contact = [bool(fusion.step(t[i], [c[i]], [q[i]]).contact[0]) for i in range(t.size)]
    assert not any(contact[:803]) and all(contact[803 : 803 + 20])


def test_device_contact_wins_when_it_says_contact():
    fusion = Fusion(1, 1, config=FusionConfig(settle_s=0.0, debounce=5))
    base = np.array([68.0])
    quiet = DeviceResult(base, np.zeros(1), np.zeros(1, bool), np.zeros(1, bool))
    for i in range(300):
        fusion.step(i * PERIOD_S, base, [0.2], quiet)
    touch = DeviceResult(base, np.ones(1), np.ones(1, bool), np.zeros(1, bool))
    d = fusion.step(3.0, base + 1.5, [0.2], touch)  # first sample above touch on the host
    assert d.contact[0] and d.proximity[0] == 1.0


def test_pipeline_takes_the_device_debounce_and_bad_values_are_named():
    pipe = OfflinePipeline(["a"], ["j"], PERIOD_S, standstill_params={"debounce": 7, "hysteresis_ff": 200})
    assert pipe.fusion._contact.debounce == 7
    assert pipe.fusion._contact.clear_pf == pytest.approx(1.0 - 0.2)
    own = OfflinePipeline(
        ["a"], ["j"], PERIOD_S, fusion=FusionConfig(debounce=2), standstill_params={"debounce": 7}
    )
    assert own.fusion._contact.debounce == 2  # an explicit host setting is kept
    assert Fusion(1, 1)._contact.debounce == 3  # no device: the contract's default
    with pytest.raises(ValueError, match="debounce"):
        FusionConfig(debounce=0)
    with pytest.raises(ValueError, match="hysteresis_pf"):
        FusionConfig(hysteresis_pf=1.0)


@settings(max_examples=30, deadline=None)
@given(max_ff=st.integers(100, 5000), extra_ff=st.integers(1, 5000))
def test_thresholds_follow_the_device_unless_told_otherwise(max_ff, extra_ff):
    params = {"max_offset_ff": max_ff, "touch_offset_ff": max_ff + extra_ff, "hysteresis_ff": 0}
    cfg = FusionConfig().with_device_params(params)
    assert cfg.max_offset_pf == pytest.approx(max_ff * 1e-3)
    assert cfg.touch_offset_pf == pytest.approx((max_ff + extra_ff) * 1e-3)
    own = FusionConfig(thresholds_from_device=False, touch_offset_pf=2.0).with_device_params(params)
    assert (own.max_offset_pf, own.touch_offset_pf) == (0.5, 2.0)


@settings(max_examples=200, deadline=None)
@given(
    levels=st.lists(st.lists(st.floats(0.0, 1.0), min_size=2, max_size=2), min_size=1, max_size=40),
    samples=st.integers(1, 4),
)
def test_proximity_debounce_reports_the_smallest_of_the_last_samples(levels, samples):
    """Invariant: the reported level is min(level[t - samples + 1 .. t]) per sensor (fewer at the
    start), so it is never above the sample's own level and stays in [0, 1]."""
    from capskin.model.contact import ProximityDebouncer

    deb = ProximityDebouncer(2, samples)
    x = np.array(levels)
    for t in range(len(x)):
        out = deb.update(x[t])
        expect = x[max(0, t - samples + 1) : t + 1].min(axis=0)
        if t < samples - 1:  # the levels before the first sample count as 0 (nothing reported yet)
            expect = np.zeros(2)
        assert np.array_equal(out, expect) and np.all((0.0 <= out) & (out <= x[t]))


def test_a_one_sample_spike_is_no_proximity_a_real_rise_is_one_sample_late():
    fusion = Fusion(1, 1, config=FusionConfig(settle_s=0.0))
    q = np.array([0.2])
    quiet = DeviceResult(np.array([68.0]), np.zeros(1), np.zeros(1, bool), np.zeros(1, bool))
    for i in range(300):
        fusion.step(i * 0.01, [68.0], q, quiet)
    spiky = DeviceResult(np.array([68.0]), np.ones(1), np.zeros(1, bool), np.zeros(1, bool))
    d = fusion.step(3.00, [70.5], q, spiky)  # one conversion hit: 2.5 pF (the device says prox 1)
    assert d.proximity[0] == 0.0 and not d.contact[0]
    d = fusion.step(3.01, [68.0], q, quiet)
    assert d.proximity[0] == 0.0
    near = DeviceResult(np.array([68.0]), np.array([0.6]), np.zeros(1, bool), np.zeros(1, bool))
    first = fusion.step(3.02, [68.3], q, near)
    second = fusion.step(3.03, [68.3], q, near)
    assert first.proximity[0] == 0.0 and second.proximity[0] == pytest.approx(0.6)
    plain = Fusion(1, 1, config=FusionConfig(settle_s=0.0, prox_debounce=1))  # off: the spike shows
    for i in range(300):
        plain.step(i * 0.01, [68.0], q, quiet)
    assert plain.step(3.00, [70.5], q, spiky).proximity[0] == 1.0
