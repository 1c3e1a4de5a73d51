"""Scenario families: deterministic per seed, within the stated ranges, and covering them."""

from __future__ import annotations

import math

import numpy as np
import pytest
from capskin.sim import families
from capskin.sim.physics import CONTACT, PROXIMITY, record
from hypothesis import given, settings
from hypothesis import strategies as st

seeds = st.integers(min_value=0, max_value=2**31 - 1)
family_names = st.sampled_from(families.names())


@settings(max_examples=25, deadline=None)
@given(family_names, seeds)
def test_a_seed_draws_the_same_scenario_every_time(family: str, seed: int) -> None:
    d1, s1 = families.draw(family, seed)
    d2, s2 = families.draw(family, seed)
    assert d1 == d2
    t = np.arange(0.0, s1.duration_s, 0.37)
    a, b = record(s1, t), record(s2, t)
    assert np.array_equal(a.c_pf, b.c_pf) and np.array_equal(a.state, b.state)


@settings(max_examples=60, deadline=None)
@given(family_names, seeds)
def test_every_draw_is_within_the_family_ranges(family: str, seed: int) -> None:
    d, src = families.draw(family, seed)
    assert 1 <= d.n_joints <= 3 and len(src.joint_names) == d.n_joints
    assert d.period_s in families.PERIODS_S and src.period_s == d.period_s
    assert 0.01 <= d.noise_pf <= 0.05
    assert (
        d.direction_frac == 0.0
        or families.DIRECTION_FRAC[0] <= d.direction_frac <= families.DIRECTION_FRAC[1]
    )
    for lo, hi in zip(d.lo_rad, d.hi_rad, strict=True):
        half = (hi - lo) / 2
        assert -math.pi - 1e-9 <= lo <= hi <= math.pi + 1e-9
        if family != "still":
            assert families.HALF_SWING_RAD[0] - 1e-12 <= half <= families.HALF_SWING_RAD[1] + 1e-12
    for v in d.speeds_rad_s:
        assert families.SPEED_RAD_S[0] <= v <= families.SPEED_RAD_S[1]
    for b in d.bumps:
        assert families.BUMP_WIDTH_RAD[0] <= b.width_rad <= families.BUMP_WIDTH_RAD[1]
        assert families.BUMP_PF[0] <= abs(b.amplitude_pf) <= families.BUMP_PF[1]
    t = np.arange(0.0, src.duration_s, src.period_s)
    q = np.stack([j.at_many(t) for j in src.joints], axis=1)
    assert np.all(q >= np.array(d.lo_rad) - 1e-9) and np.all(q <= np.array(d.hi_rad) + 1e-9)
    # the first sweep covers the range, and no hand comes before it is over
    assert all(h.t_s[0] >= d.first_sweep_s for h in d.hands)
    assert d.first_sweep_s < src.duration_s


def test_the_family_covers_its_stated_ranges_over_seeds() -> None:
    """Over 150 seeds of each family every stated condition occurs, at both ends of each range."""
    draws = {f: [families.draw(f, s)[0] for s in range(150)] for f in families.names()}
    moving = draws["moving"]
    assert {d.n_joints for f in draws.values() for d in f} == {1, 2, 3}
    assert {d.period_s for d in moving} == set(families.PERIODS_S)
    halves = [(h - lo) / 2 for d in moving for lo, h in zip(d.lo_rad, d.hi_rad, strict=True)]
    assert min(halves) < 0.1 and max(halves) > 2.5  # +-0.05 rad to +-pi
    centres = [(h + lo) / 2 for d in moving for lo, h in zip(d.lo_rad, d.hi_rad, strict=True)]
    assert min(centres) < -2.0 and max(centres) > 2.0  # centred anywhere
    speeds = [v for d in moving for v in d.speeds_rad_s]
    assert min(speeds) < 0.2 and max(speeds) > 2.5
    widths = [b.width_rad for d in moving for b in d.bumps]
    amps = [abs(b.amplitude_pf) for d in moving for b in d.bumps]
    assert min(widths) < 0.15 and max(widths) > 0.85  # sharp and gentle
    assert max(amps) > 2.5 and min(amps) < 0.2
    assert {b.shape for d in moving for b in d.bumps} == {"gauss", "cosine", "edge"}
    assert any(len(set(b.weights)) == 1 and sum(b.weights) > 1 for d in moving for b in d.bumps)  # two joints
    kinds = {k for d in moving for k in d.touch_kinds}
    assert {"moving", "turn", "pause"} <= kinds
    assert {"still", "moving", "turn", "pause"} <= {k for d in draws["mixed"] for k in d.touch_kinds}
    assert any(d.pauses_s for d in moving)
    for f in ("moving", "still", "mixed"):
        ds = draws[f]
        assert any(d.blocks for d in ds) and any(d.spikes_hz for d in ds) and any(d.drift_pf for d in ds)
        assert any(d.direction_frac for d in ds) and any(not d.direction_frac for d in ds)
        assert all(len(d.touch_kinds) >= 1 for d in ds), f
        assert sum(d.hovers >= 1 for d in ds) >= 0.95 * len(ds), f  # a hover that does not fit is left out


@pytest.mark.parametrize("family", families.names())
def test_a_drawn_scenario_has_contacts_and_proximity_in_its_truth(family: str) -> None:
    _, src = families.draw(family, 3)
    tr = record(src)
    assert (tr.state == CONTACT).any() and (tr.state == PROXIMITY).any()
    assert family == "still" or tr.moving.mean() > 0.1


def test_unknown_family_is_named() -> None:
    with pytest.raises(KeyError, match="unknown family 'walking'; known: moving, still, mixed"):
        families.draw("walking", 0)


@settings(max_examples=15, deadline=None)
@given(family_names, seeds, st.floats(1.0, 40.0))
def test_recording_at_once_equals_sampling_one_by_one(family: str, seed: int, span_s: float) -> None:
    _, a = families.draw(family, seed)
    _, b = families.draw(family, seed)
    t = np.arange(0.0, min(span_s, a.duration_s), a.period_s)
    whole = record(a, t)
    one_by_one = [b.sample(float(x)) for x in t]
    assert np.allclose(whole.c_pf, [s.c_pf for s in one_by_one], rtol=0, atol=1e-12)
    assert np.array_equal(whole.state, [s.state for s in one_by_one])
    assert np.array_equal(whole.moving, [s.moving for s in one_by_one])
