"""The two baselines behave as the survey describes, and the runner and table show it."""

from __future__ import annotations

import numpy as np
from capskin.score.methods import FixedReference, LongTermAverage, decide
from capskin.score.runner import run_scenario, table


def test_decide_is_eqs_3_and_4() -> None:
    base = np.array([68.0, 68.0, 68.0, np.nan])
    level, contact = decide(np.array([68.25, 68.9, 69.01, 80.0]), base)
    np.testing.assert_allclose(level, [0.5, 1.0, 1.0, 0.0])
    np.testing.assert_array_equal(contact, [False, False, True, False])


def test_fixed_reference_is_the_first_seconds_mean() -> None:
    m = FixedReference(1, init_s=1.0)
    for i in range(30):
        out = m.step(i * 0.1, np.array([68.0 + (0.2 if i < 10 else 5.0)]), np.zeros(0))
    assert np.isclose(out.base_pf[0], 68.2) and out.contact[0]


def test_lta_tracks_slow_drift_but_freezes_under_a_hand() -> None:
    m = LongTermAverage(1, init_s=0.5)
    dt = 0.1
    c = 68.0
    for i in range(2000):  # 0.0002 pF per sample: lag 128 * 0.0002 = 0.026 pF, under the freeze level
        c += 0.0002 * (i > 10)
        out = m.step(i * dt, np.array([c]), np.zeros(0))
    assert abs(out.base_pf[0] - c) < 0.05 and out.mode == ("tracking",)
    bases = []
    for i in range(2000, 2300):  # a hand held still at +0.3 pF: level 0.6, frozen throughout
        out = m.step(i * dt, np.array([c + 0.3]), np.zeros(0))
        bases.append(out.base_pf[0])
    assert max(bases) - min(bases) < 1e-9 and out.mode == ("frozen",)


def test_runner_scores_the_baselines_and_the_table_says_fail_honestly() -> None:
    rows, streams = run_scenario("fig12b", 0, ("fixed", "lta", "capskin"))
    by = {r.method: r for r in rows}
    # a block raising Link1 by ~0.8 pF: the fixed reference reads it as proximity from then on
    assert by["fixed"].score is not None and by["fixed"].score.prox_false_rate > 0.1
    assert by["fixed"].score.ref_rms_pf > 0.2 and by["fixed"].score.false_contacts == 0
    assert set(streams) >= {"fixed", "lta"}
    text = table(rows)
    assert text.count("\n") == len(rows) + 1 and "| fig12b | fixed |" in text
    if by["capskin"].score is None:
        assert "not run" in text and "FAIL" in text


def test_lta_sticks_when_drift_outruns_it() -> None:
    """The known weakness: lag (128 samples x rate) above the freeze level freezes it for good."""
    m = LongTermAverage(1, init_s=0.5)
    c = 68.0
    for i in range(2000):
        c += 0.001 * (i > 10)
        out = m.step(i * 0.1, np.array([c]), np.zeros(0))
    assert c - out.base_pf[0] > 1.0 and out.contact[0]
