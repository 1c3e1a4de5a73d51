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


def _block_step_pf(name: str) -> np.ndarray:
    """The scripted environment change alone, per pose of the run: reference with the blocks minus
    the same source's reference without them (T x K)."""
    from dataclasses import replace

    from capskin.sim.physics_world import Block

    src = scenarios.get(name, 0)
    bare = replace(src, world=[o for o in src.world if not isinstance(o, Block)])
    t = np.arange(max(src.env_settled_s), src.duration_s, 1.0)
    return np.array(
        [src.reference_pf(x, src.angles_rad(x)) - bare.reference_pf(x, src.angles_rad(x)) for x in t]
    )


def test_fig13be_changes_both_links_by_more_than_beta_as_the_paper_reports() -> None:
    beta = scenarios.PAPER_PARAMS["beta_pf"]
    step = _block_step_pf("fig13be")
    assert (step.max(axis=0) > beta).all()  # eq. (11) can trigger on Link1 and on Link2
    assert step.max() < scenarios.PAPER_PARAMS["touch_offset_pf"]  # no contact from a block
    assert scenarios.get("fig13be", 0).env_settled_s == (64.0,)


def test_block_below_beta_keeps_link1_under_beta() -> None:
    beta = scenarios.PAPER_PARAMS["beta_pf"]
    step = _block_step_pf("block_below_beta")
    assert step[:, 0].max() < beta < step[:, 1].max()


def test_paper_block_scenarios_settle_when_the_paper_says() -> None:
    assert scenarios.get("fig12b", 0).env_settled_s == pytest.approx((98.2,))
    assert scenarios.get("fig12d", 0).env_settled_s == pytest.approx((68.9,))
    assert scenarios.SCENARIOS["fig12b"].paper_update_delay_s == pytest.approx(112.5 - 98.2)
    assert scenarios.SCENARIOS["fig12d"].paper_update_delay_s == pytest.approx(83.3 - 68.9)
    assert scenarios.get("fig12a", 0).env_settled_s == ()


def test_references_at_rest_are_the_papers() -> None:
    tr = record(scenarios.get("fig12a", 0), np.arange(0.0, 40.0, 0.15))
    np.testing.assert_allclose(tr.ref_pf.mean(axis=0), [68.21, 68.22], atol=0.02)  # IV-B 1


def test_drift_large_exceeds_the_touch_offset() -> None:
    tr = record(scenarios.get("drift_large", 0))
    assert np.all(tr.ref_pf[-1] - tr.ref_pf[0] > 1.0)


def test_demo_runs_at_the_firmware_period_for_under_a_minute() -> None:
    src = scenarios.get("demo", 0)
    assert src.period_s == 0.01 and 30.0 <= src.duration_s <= 60.0


def test_touch_while_learning_touches_in_the_first_seconds_of_motion() -> None:
    tr = record(scenarios.get("touch_while_learning", 0))
    first_move = float(tr.t_s[np.flatnonzero(tr.moving)[0]])
    onsets = _contact_onsets("touch_while_learning", 1)
    assert len(onsets) == 3 and 0.0 < onsets[0] - first_move < 3.0  # the paper assumes nothing then
    assert tr.moving[tr.state[:, 1] == CONTACT].all()
