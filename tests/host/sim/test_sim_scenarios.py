"""Scenarios: every one builds, is reproducible by seed, and scripts what its name says."""

from __future__ import annotations

import numpy as np
import pytest
from capskin.sim import scenarios
from capskin.sim.physics import CONTACT, record


@pytest.mark.parametrize("name", scenarios.names())
def test_scenario_is_reproducible_by_seed(name: str) -> None:
    a, b = scenarios.get(name, 11), scenarios.get(name, 11)
    assert a.electrode_names and len(a.electrode_links) == len(a.electrode_names)
    assert len(a.joint_names) == len(a.sample(0.0).angles_rad)
    t = np.arange(0.0, a.duration_s, a.duration_s / 200)
    ta, tb = record(a, t), record(b, t)
    np.testing.assert_array_equal(ta.c_pf, tb.c_pf)
    np.testing.assert_array_equal(ta.state, tb.state)
    tc = record(scenarios.get(name, 12), t)
    assert not np.array_equal(ta.c_pf, tc.c_pf)


def test_unknown_scenario_names_the_known_ones() -> None:
    with pytest.raises(KeyError, match="fig12a"):
        scenarios.get("nope")


def _contact_onsets(name: str, electrode: int) -> list[float]:
    tr = record(scenarios.get(name, 0))
    c = tr.state[:, electrode] == CONTACT
    return [float(tr.t_s[i]) for i in np.flatnonzero(c[1:] & ~c[:-1]) + 1]


def test_fig12a_contact_starts_when_the_paper_says() -> None:
    (onset,) = _contact_onsets("fig12a", 0)
    assert abs(onset - 55.6) <= 0.15
    assert _contact_onsets("fig12a", 1) == []


def test_fig13a_touches_link1_several_times_while_moving() -> None:
    tr = record(scenarios.get("fig13a", 0))
    assert len(_contact_onsets("fig13a", 0)) == 4
    assert tr.moving[tr.state[:, 0] == CONTACT].all()


def test_block_scenarios_raise_the_reference_of_their_link() -> None:
    for name, link in (("fig12b", 0), ("fig12d", 1)):
        tr = record(scenarios.get(name, 0))
        step = tr.ref_pf[-1] - tr.ref_pf[0]
        assert 0.5 < step[link] < 1.0  # over c_max, under c_touch (the paper reports no contact)
        assert step[1 - link] < step[link]
        assert not (tr.state == CONTACT).any()


def test_drift_large_exceeds_the_touch_offset() -> None:
    tr = record(scenarios.get("drift_large", 0))
    assert np.all(tr.ref_pf[-1] - tr.ref_pf[0] > 1.0)


def test_demo_runs_at_the_firmware_period_for_under_a_minute() -> None:
    src = scenarios.get("demo", 0)
    assert src.period_s == 0.01 and 30.0 <= src.duration_s <= 60.0
