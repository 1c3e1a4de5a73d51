"""Shared fixtures: `micropython` (real MicroPython 1.27) and `runtime` (both interpreters); the
hypothesis profiles.

Hypothesis draws the same examples on every run by default ("ci": derandomized), so a green suite
stays green on a fresh clone and a red one names a regression, not a new draw. Properties that fail
on some draws are known shortfalls, kept as strict xfails with their example (README, "Known
failures"). `HYPOTHESIS_PROFILE=explore` draws fresh examples (and keeps a database) to look for more.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import settings
from support.micropython import CPython, MicroPython

settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session")
def micropython():
    mp = MicroPython()
    yield mp
    mp.close()


@pytest.fixture(params=["cpython", "micropython"])
def runtime(request):
    """Run one test body on CPython and on MicroPython alike."""
    if request.param == "micropython":
        return request.getfixturevalue("micropython")
    return CPython()
