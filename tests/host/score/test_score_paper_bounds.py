"""Each paper scenario meets its stated bounds (runner.bounds_for) with the capskin method, and
`capskin score --check` turns a missed bound into exit status 1.

The pipeline is imported plainly: a missing `capskin.pipeline.offline` must fail here, not skip.
Known failures are strict xfails: when another room's fix makes one pass, this test flags it.
"""

from __future__ import annotations

import capskin.pipeline.offline  # noqa: F401  (a missing pipeline fails the module)
import pytest
from capskin.cli import main
from capskin.score import runner
from capskin.score.metrics import Bounds
from capskin.score.runner import run_scenario
from capskin.sim import scenarios

KNOWN_FAILURES: dict[str, str] = {}  # name -> reason: a strict xfail, so a fix elsewhere shows up


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(n, marks=pytest.mark.xfail(strict=True, reason=KNOWN_FAILURES[n]))
        if n in KNOWN_FAILURES
        else n
        for n in scenarios.paper_names()
    ],
)
def test_capskin_meets_the_bounds_on_paper_scenario(name: str) -> None:
    rows, _ = run_scenario(name, seed=0, methods=("capskin",))
    (row,) = rows
    assert row.score is not None, row.error
    assert row.failures == (), f"{name}: " + "; ".join(row.failures)


def test_score_check_exits_1_on_a_missed_bound(monkeypatch, capsys) -> None:
    args = ["score", "--scenario", "fig12c", "--method", "capskin", "--check"]
    assert main(args) == 0
    capsys.readouterr()
    monkeypatch.setattr(runner, "bounds_for", lambda source: Bounds(ref_rms_max_pf=0.0))
    assert main(args) == 1
    captured = capsys.readouterr()
    assert "FAIL: ref RMS" in captured.out and "misses its bounds on 1 scenario" in captured.err


def test_score_seeds_counts_the_seeds_within_bounds(monkeypatch, capsys) -> None:
    args = ["score", "--scenario", "fig12a", "--seeds", "2", "--check"]
    assert main(args) == 0
    assert "| fig12a | 2/2 | - | 0.000 | 1.00 |" in capsys.readouterr().out
    monkeypatch.setattr(runner, "bounds_for", lambda source: Bounds(ref_rms_max_pf=0.0))
    assert main(args) == 1
    assert "| fig12a | 0/2 | 0 1 |" in capsys.readouterr().out
    assert main(["score", "--seeds", "0"]) == 2


LEARNING_EXTRAPOLATION = "an unseen pose's fit climbs into the hand while learning (contact time 0.66)"


@pytest.mark.parametrize(
    "seed",
    [0, 5, 6] + [pytest.param(7, marks=pytest.mark.xfail(strict=True, reason=LEARNING_EXTRAPOLATION))],
)
def test_a_touch_lasts_as_long_as_the_hand_in_the_demo(seed: int) -> None:
    """At 100 Hz the paper's gamma (50 samples) is 0.5 s: a hand resting on the moving link was
    taken into the reference (seed 0: contact time 0.55) until Fusion held the arbitration while it
    reports contact. Known: on seed 7 the touch comes at a pose the fit has not seen, and its guess
    climbs into the hand while "learning" (seed 6 did too, contact time 0.50, until fits were read
    inside the box of the poses they learnt; a reference clamp fixed both but held too high a
    reference where the environment varies with the pose; left out)."""
    rows, _ = run_scenario("demo", seed=seed, methods=("capskin",))
    assert rows[0].score.contact_time >= 0.95, rows[0].score
