"""A board link's counters (frames, CRC errors, drops, reconnects, ...): kept by the session,
shown by the applications' status line and live view."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class BoardStatus:
    name: str
    connected: bool = False
    frames: int = 0
    crc_errors: int = 0
    dropped: int = 0  # frames missing by sequence number
    bad_messages: int = 0
    reconnects: int = 0
    reference_updates: int = 0  # reference_update frames (new, absorbed, recalibrated, drifted references)
    note: str = ""  # e.g. a simulated board falling behind real time
    fps: float = 0.0
    reason: str = ""  # why the link is down, when known (`at the MicroPython REPL`, `no bytes`)
    _window: list[tuple[float, int]] = field(default_factory=list)

    def tick(self, now_s: float) -> None:
        """Frames per second over the last ~2 s."""
        self._window.append((now_s, self.frames))
        while len(self._window) > 2 and now_s - self._window[0][0] > 2.0:
            self._window.pop(0)
        t0, f0 = self._window[0]
        self.fps = (self.frames - f0) / (now_s - t0) if now_s > t0 else 0.0
