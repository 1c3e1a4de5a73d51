"""Scorer metrics on constructed cases: events, latency, false contacts, rates, reference error."""

from __future__ import annotations

import math

import numpy as np
import pytest
from capskin.score.metrics import (
    CONTACT_GRACE_S,
    DETECT_LEVEL,
    SETTLED_ALLOW_S,
    UPDATE_HOLD_S,
    Bounds,
    runs,
    score,
)
from capskin.sim.physics import CONTACT, NONE, PROXIMITY
from hypothesis import given, settings
from hypothesis import strategies as st

DT = 0.1


def _case(n: int = 200):
    t = np.arange(n) * DT
    state = np.zeros((n, 1), dtype=np.int8)
    human = np.zeros((n, 1))
    ref = np.full((n, 1), 68.0)
    return t, state, human, ref


@given(st.lists(st.booleans(), max_size=60))
def test_runs_cover_exactly_the_true_samples(mask: list[bool]) -> None:
    m = np.array(mask, dtype=bool)
    out = np.zeros(len(m), dtype=bool)
    for a, b in runs(m):
        assert a <= b and not out[a : b + 1].any()
        out[a : b + 1] = True
    np.testing.assert_array_equal(out, m)
    assert all(b2 > b1 + 1 for (_, b1), (b2, _) in zip(runs(m), runs(m)[1:], strict=False))


@settings(max_examples=60, deadline=None)
@given(
    st.integers(20, 120),  # onset sample
    st.integers(3, 40),  # length
    st.integers(0, 8),  # detection delay in samples
)
def test_latency_is_first_report_minus_onset(onset: int, length: int, delay: int) -> None:
    t, state, human, ref = _case()
    state[onset : onset + length] = CONTACT
    contact = np.zeros((len(t), 1), dtype=bool)
    contact[onset + delay : onset + length] = True
    s = score(t, state, human, ref, ref.copy(), np.zeros_like(ref), contact)
    assert s.contact_events == 1
    if delay < length:
        assert s.contact_detected == 1 and s.false_contacts == 0
        assert math.isclose(s.latency_max_s, delay * DT, abs_tol=1e-9)
    else:
        assert s.contact_detected == 0 and s.contact_recall == 0.0


def test_false_contact_events_are_runs_outside_every_truth_window() -> None:
    t, state, human, ref = _case()
    state[50:60] = CONTACT
    contact = np.zeros((len(t), 1), dtype=bool)
    contact[50:60] = True  # the real one
    contact[61:63] = True  # chatter just after release: inside the release grace, not false
    contact[100:101] = True  # a spike: false
    contact[150:155] = True  # another: false
    s = score(t, state, human, ref, ref.copy(), np.zeros_like(ref), contact)
    assert (s.contact_detected, s.false_contacts) == (1, 2)


def test_report_after_the_grace_does_not_count_as_detection() -> None:
    t, state, human, ref = _case()
    state[50:55] = CONTACT
    contact = np.zeros((len(t), 1), dtype=bool)
    late = 54 + int(round(CONTACT_GRACE_S / DT)) + 1
    contact[late : late + 3] = True
    s = score(t, state, human, ref, ref.copy(), np.zeros_like(ref), contact)
    assert s.contact_detected == 0


def test_proximity_rates_count_the_defined_samples() -> None:
    t, state, human, ref = _case(100)
    state[10:30] = PROXIMITY
    human[10:20] = 0.05  # too far to count for recall
    human[20:30] = 0.3  # counted: 10 samples
    prox = np.zeros((100, 1))
    prox[25:30] = 1.0  # detects 5 of the 10
    prox[80:84] = DETECT_LEVEL  # 4 false samples among the 80 NONE ones
    prox[90] = DETECT_LEVEL * 0.99  # below the level: not a report
    s = score(t, state, human, ref, ref.copy(), prox, np.zeros((100, 1), dtype=bool))
    assert s.prox_recall == 0.5
    assert s.prox_false_rate == 4 / 80
    assert (state == NONE).sum() == 80


@given(st.floats(-2.0, 2.0), st.integers(0, 50))
def test_reference_error_is_rms_over_valid_samples(offset_pf: float, n_invalid: int) -> None:
    t, state, human, ref = _case(100)
    base = ref + offset_pf
    base[:n_invalid] = np.nan
    s = score(t, state, human, ref, base, np.zeros_like(ref), np.zeros((100, 1), dtype=bool))
    assert math.isclose(s.ref_rms_pf, abs(offset_pf), abs_tol=1e-9)


def test_bounds_name_what_failed() -> None:
    t, state, human, ref = _case()
    state[50:60] = CONTACT
    contact = np.zeros((len(t), 1), dtype=bool)
    contact[100] = True
    s = score(t, state, human, ref, ref + 0.5, np.zeros_like(ref), contact)
    fails = Bounds().failures(s)
    assert any("contact recall" in f for f in fails)
    assert any("false contacts" in f for f in fails)
    assert any("ref RMS" in f for f in fails)
    ok = score(t, state, human, ref, ref.copy(), np.zeros_like(ref), state == CONTACT)
    assert Bounds().failures(ok) == []


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 250), st.floats(0.2, 1.5))
def test_update_delay_is_time_from_settling_to_a_lasting_update(delay: int, step_pf: float) -> None:
    """A standstill reference that jumps to the new truth `delay` samples after the change settled."""
    t, state, human, ref = _case(400)
    settle = 100
    ref[settle:] += step_pf
    base = np.full_like(ref, 68.0)
    base[settle + delay :] = ref[settle + delay :]
    s = score(
        t, state, human, ref, base, np.zeros_like(ref), np.zeros((400, 1), dtype=bool), settled_s=[t[settle]]
    )
    assert s.update_delays_s == (pytest.approx(delay * DT),)
    if t[settle + delay] <= t[settle] + SETTLED_ALLOW_S + 1e-9:  # updated before the settled span
        assert math.isclose(s.settled_rms_pf, 0.0, abs_tol=1e-9)
    else:
        assert s.settled_rms_pf > 0.0


def test_update_delay_needs_the_update_to_last_and_never_is_infinite() -> None:
    t, state, human, ref = _case(400)
    ref[100:] += 0.8
    base = np.full_like(ref, 68.0)
    base[150:160] = ref[150:160]  # right for 1 s only: not an update (UPDATE_HOLD_S)
    base[250:] = ref[250:]
    args = (np.zeros_like(ref), np.zeros((400, 1), dtype=bool))
    s = score(t, state, human, ref, base, *args, settled_s=[t[100]])
    assert s.update_delays_s == (pytest.approx(15.0),)
    assert UPDATE_HOLD_S > 1.0
    never = score(t, state, human, ref, np.full_like(ref, 68.0), *args, settled_s=[t[100]])
    assert never.update_delays_s == (math.inf,) and math.isclose(never.settled_rms_pf, 0.8)
    assert "reference never updated" in Bounds().failures(never)
    no_need = score(t, state, human, ref, ref.copy(), *args, settled_s=[t[100]])
    assert no_need.update_delays_s == ()  # already right at settling: nothing to update
    assert math.isnan(score(t, state, human, ref, ref.copy(), *args).settled_rms_pf)  # no change


def test_unsure_samples_are_counted_apart_and_not_scored_as_reference_or_alarm() -> None:
    t, state, human, ref = _case(100)
    base = ref.copy()
    base[:10] = np.nan  # no reference yet
    unsure = np.zeros((100, 1), dtype=bool)
    unsure[40:60] = True  # "learning": a reference exists but is not trusted
    base[40:60] += 3.0  # whatever it is, it is not scored
    prox = np.zeros((100, 1))
    s = score(t, state, human, ref, base, prox, np.zeros((100, 1), dtype=bool), unsure=unsure)
    assert s.unsure_frac == 0.3
    assert s.ref_rms_pf == 0.0 and s.prox_false_rate == 0.0
    prox[40:60] = 1.0  # unsure AND reporting proximity: that is an alarm
    s2 = score(t, state, human, ref, base, prox, np.zeros((100, 1), dtype=bool), unsure=unsure)
    assert s2.prox_false_rate == 0.2 and s2.unsure_frac == 0.3


def test_a_change_allowance_excuses_the_hold_and_nothing_after_it() -> None:
    """A block carried in over 5-10 s (+0.8 pF): a method that holds its old reference and reports
    proximity until 25 s (within the allowance, settled + SETTLED_ALLOW_S = 30 s) meets the bounds
    outside the change; one that is still wrong after the allowance does not."""
    n = 500
    t, state, human, ref = _case(n)
    ref[50:100, 0] += np.linspace(0.0, 0.8, 50)
    ref[100:] += 0.8
    changes = [(t[50], t[100])]

    def held_until(t_update_s: float):
        """The old reference (68 pF, so proximity) until t_update_s, then the true one."""
        base = np.where(t[:, None] < t_update_s, 68.0, ref)
        prox = (base < ref - 0.2).astype(float)
        contact = np.zeros((n, 1), dtype=bool)
        return score(t, state, human, ref, base, prox, contact, settled_s=[t[100]], changes_s=changes)

    s = held_until(25.0)  # updated 15 s after the block is set down
    assert s.prox_false_rate > 0.2 and s.prox_false_outside == 0.0 and s.ref_rms_outside_pf == 0.0
    assert s.update_delays_s == (pytest.approx(15.0),)
    assert Bounds().failures(s) == []
    s = held_until(10.0 + SETTLED_ALLOW_S + 5.0)  # 5 s after the allowance
    assert s.prox_false_outside == pytest.approx(5.0 / (n * DT - 25.0), abs=0.01)
    fails = Bounds().failures(s)
    assert any(f.startswith("prox false outside changes") for f in fails) and any(
        "update delay" in f for f in fails
    )
    no_changes = score(t, state, human, ref, ref.copy(), np.zeros((n, 1)), np.zeros((n, 1), dtype=bool))
    assert math.isnan(no_changes.prox_false_outside) and math.isnan(no_changes.ref_rms_outside_pf)


def test_contact_time_is_the_share_of_each_touch_reported_as_contact() -> None:
    t, state, human, ref = _case(400)
    state[100:300, 0] = CONTACT  # a 20 s touch
    contact = np.zeros((400, 1), dtype=bool)
    contact[101:200, 0] = True  # reported for its first half only (the reference took the hand in)
    s = score(t, state, human, ref, ref.copy(), np.zeros((400, 1)), contact)
    lasting = 300 - (100 + int(CONTACT_GRACE_S / DT))
    assert s.contact_recall == 1.0 and s.contact_time == pytest.approx((200 - 105) / lasting)
    assert any(f.startswith("contact time 0.49 < 0.90") for f in Bounds().failures(s))
    contact[101:300, 0] = True
    assert score(t, state, human, ref, ref.copy(), np.zeros((400, 1)), contact).contact_time == 1.0
