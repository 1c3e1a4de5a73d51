"""Terminal status for operators: a live line (frames/s, drops, CRC errors, sensor states).

On a terminal the line is redrawn in place (stderr, `\\r`); otherwise (systemd, pipes) a plain line
is written every `every_s`, so journald gets a heartbeat instead of a flood.
"""

from __future__ import annotations

import sys
import time
from typing import IO, Any

from capskin.link.status import BoardStatus


def sensor_state(s: dict[str, Any]) -> str:
    """One word per sensor: the safe reading wins (degraded shows even with contact); "unknown" while
    its board's link is down or its frames are late (mode "unknown"), never "clear"."""
    if s.get("mode") == "unknown" or ("proximity" in s and s["proximity"] is None):
        return "UNKNOWN"
    word = "CONTACT" if s.get("contact") else ("prox" if s.get("proximity", 0) > 0 else "clear")
    if s.get("degraded"):
        word = f"{word}?" if word != "clear" else "DEGRADED"
    return word


def render(boards: list[BoardStatus], sensors: dict[str, Any], joints_stale: bool | None) -> str:
    parts = []
    for b in boards:
        link = "up" if b.connected else ("DOWN" + (f" ({b.reason})" if b.reason else ""))
        parts.append(
            f"{b.name} {link} {b.fps:5.1f} fr/s drop {b.dropped} crc {b.crc_errors} bad {b.bad_messages}"
            + (f" ref {b.reference_updates}" if b.reference_updates else "")
            + (f" reconn {b.reconnects}" if b.reconnects else "")
            + (f" {b.note}" if b.note else "")
        )
    if joints_stale is not None:
        parts.append("joints STALE" if joints_stale else "joints ok")
    if sensors:
        parts.append(" ".join(f"{n}:{sensor_state(s)}" for n, s in sensors.items()))
    return " | ".join(parts)


class StatusLine:
    def __init__(self, stream: IO[str] | None = None, every_s: float = 0.5, clock=time.monotonic) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every_s = every_s if self.tty else max(every_s, 10.0)
        self.clock = clock
        self._last = -1e18
        self._width = 0

    def update(self, boards: list[BoardStatus], sensors: dict[str, Any], joints_stale: bool | None) -> bool:
        now = self.clock()
        for b in boards:
            b.tick(now)
        if now - self._last < self.every_s:
            return False
        self._last = now
        self.write(render(boards, sensors, joints_stale))
        return True

    def write(self, text: str) -> None:
        if self.tty:
            pad = max(0, self._width - len(text))
            self.stream.write("\r" + text + " " * pad)
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self._width:
            self.stream.write("\n")
            self.stream.flush()
