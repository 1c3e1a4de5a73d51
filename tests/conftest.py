"""Shared fixtures: `micropython` (real MicroPython 1.27) and `runtime` (both interpreters)."""

from __future__ import annotations

import pytest
from support.micropython import CPython, MicroPython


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
