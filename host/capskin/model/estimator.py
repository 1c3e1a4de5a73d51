"""The online estimators' shared protocol: one sample per call, and `reset()` to the state as built.

PoseModelBank (`update`), Fusion (`step`), MotionDetector, ContactDebouncer and ProximityDebouncer
(`update`) take one sample at a time; each call's arguments are the estimator's own (a frame, a
level, a difference with a usable mask). What they share is checked by one conformance suite
(tests/support/estimator_checks.py, as river's `check_estimator`): not-a-number and infinite inputs
neither raise nor give out-of-range outputs, the same inputs give the same outputs, `reset()` gives
back the behaviour of a new instance, and nothing reads "clear" on a sample it cannot judge.
PoseModelBank's reset is its construction-time `state()` loaded again (the bank's methods are
`state`/`load_state`); the firmware's standstill tracker is checked under MicroPython as well.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable


@runtime_checkable
class OnlineEstimator(Protocol):
    def reset(self) -> None:
        """Forget every sample seen: behave as a new instance built with the same arguments."""
        ...
