"""Play a recording back to the live outputs in time (`capskin replay run.mcap --play`).

Like `ros2 bag play` or python-can's player: every recorded message (device payloads, link
events, joints, decisions) goes to the configured outputs (Foxglove, UDP for PlotJuggler, JSON
lines) at its recorded spacing divided by `rate`, from `start_s` into the recording, once or in
a `loop`. The messages are the recorded ones, not recomputed (`capskin replay` without `--play`
recomputes the decisions). Each is sent with the wall time of sending as its log time, so live
views see a live stream; the messages' own `timestamp` fields stay as recorded. Clock and sleep
are injected, so tests run it in simulated time.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from capskin.outputs.base import Fanout
from capskin.record.mcap_reader import Recording, iter_recording

log = logging.getLogger(__name__)


@dataclass
class Player:
    path: str
    out: Fanout
    rate: float = 1.0
    start_s: float = 0.0
    loop: bool = False
    clock: Callable[[], float] = time.monotonic  # s, for pacing
    sleep: Callable[[float], None] = time.sleep
    time_ns: Callable[[], int] = time.time_ns  # the log time given to the outputs
    stop: Callable[[], bool] = lambda: False  # e.g. "Ctrl-C was pressed"
    passes: int = field(default=0, init=False)
    sent: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        if not self.rate > 0:
            raise ValueError(f"--rate {self.rate:g} is not positive")
        if self.start_s < 0:
            raise ValueError(f"--start {self.start_s:g} is negative")

    def run(self) -> int:
        """Play until the end (every pass with `loop`) or until stopped; returns messages sent."""
        while True:
            sent_before = self.sent
            self._play_once()
            self.passes += 1
            if self.sent == sent_before:
                raise ValueError(f"{self.path}: nothing to play after {self.start_s:g} s")
            if not self.loop or self._done():
                return self.sent

    def _done(self) -> bool:
        return self.out.ended or self.stop()

    def _play_once(self) -> None:
        rec = Recording(self.path)
        first_ns: int | None = None  # the recording's first message: time 0 of --start
        base_s = wall0 = 0.0
        started = False
        for m in iter_recording(self.path, rec):
            if first_ns is None:
                first_ns = m.log_time_ns
            at_s = (m.log_time_ns - first_ns) / 1e9
            if at_s < self.start_s:
                continue
            if not started:
                started, base_s, wall0 = True, at_s, self.clock()
            wait_s = wall0 + (at_s - base_s) / self.rate - self.clock()
            if wait_s > 0:
                self.sleep(wait_s)
            self.out.send(m.topic, _payload(m), self.time_ns())
            self.sent += 1
            if self._done():
                return
        if rec.truncated:
            log.warning("%s: recording ends early at byte %s (%s)", self.path, rec.truncated_at, rec.problem)


def _payload(m: Any) -> dict[str, Any] | bytes:
    """Device payloads as bytes (CBOR, byte-exact); JSON channels as their objects."""
    return m.json() if m.encoding == "json" else m.data
