"""The isolation boundary of one input (a board's frames, a joint source, an output): bad input is
counted by kind and logged at most once per kind every `every_s`, and the daemon goes on.

A safety daemon must outlive any one bad message; counting by kind says what went wrong without
flooding the journal when a board sends garbage at 100 Hz.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

log = logging.getLogger(__name__)


def safe_text(exc: BaseException, limit: int = 200) -> str:
    """`Type: text` of an exception, cut to `limit`; never raises (str() of a huge int does)."""
    try:
        text = str(exc)
    except Exception:  # noqa: BLE001 - e.g. ValueError: Exceeds the limit for integer string conversion
        text = "(text not printable)"
    text = text if len(text) <= limit else text[: limit - 3] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class Faults:
    """Bad inputs at one boundary, counted by kind; each kind logged at most once per `every_s`."""

    def __init__(
        self, where: str, every_s: float = 10.0, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.where = where
        self.every_s = every_s
        self.clock = clock
        self.counts: dict[str, int] = {}
        self._logged_s: dict[str, float] = {}

    def add(self, kind: str, detail: str, level: int = logging.WARNING) -> int:
        """Count one bad input of `kind`; returns how many of that kind so far."""
        n = self.counts[kind] = self.counts.get(kind, 0) + 1
        now = self.clock()
        if now - self._logged_s.get(kind, -math.inf) >= self.every_s:
            self._logged_s[kind] = now
            log.log(level, "%s: %s skipped (%d so far): %s", self.where, kind, n, detail)
        return n

    @property
    def total(self) -> int:
        return sum(self.counts.values())
