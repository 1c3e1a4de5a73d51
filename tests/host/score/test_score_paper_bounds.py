"""Each paper scenario meets its stated bounds (runner.bounds_for) with the capskin method.

Skips with a reason until the pose-model room's `capskin.model.offline.OfflinePipeline` exists.
"""

from __future__ import annotations

import pytest
from capskin.score.runner import run_scenario
from capskin.sim import scenarios

pytest.importorskip("capskin.model.offline", reason="OfflinePipeline (pose-model room) not landed yet")


KNOWN_FAILURES = {
    # Link1 sees a 0.23 pF step from the block, under beta = 0.5 pF: eq. (11) never triggers a
    # split, the pose model absorbs it only slowly and proximity stays reported (README table).
    "fig13be": "sub-beta environment change on Link1 is not refit",
    # The block raises the link by ~0.8 pF (proximity level 1): with the firmware's freeze=1 the
    # standstill reference is held while proximity is reported, so the Fig. 12b/d update never comes.
    "fig12b": "freeze=1 holds the reference under a block that reads as proximity",
    "fig12d": "freeze=1 holds the reference under a block that reads as proximity",
}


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
