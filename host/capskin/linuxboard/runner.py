"""The firmware's loop on Linux: the App stepped at its sample period on the monotonic clock.

Between samples the loop sleeps in one `select()` on the serial side (host commands are handled
as they arrive) and, with INTB, on the chip's data-ready line, until the next deadline. A sample
is never skipped silently: one taken more than `late_us` after its deadline (a quarter period,
at least 1 ms) is counted as late; periods that got no sample at all (the loop was a whole
period or more behind) are the App's own `overruns`, sent as `fault` frames as on a
microcontroller. Late samples are reported the same way, at most once per `report_s`.

    board = LinuxBoard(config, open_buses(config), TcpSerial())
    board.run()            # until a host `stop` (or `stop_event`)
"""

from __future__ import annotations

import logging
import select
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from capskin.linuxboard.firmware import firmware
from capskin.linuxboard.intb import EdgeSource

log = logging.getLogger(__name__)
LATE_MIN_US = 1000
REPORT_S = 10.0
TICKS_MASK = 0x3FFFFFFF  # the firmware's clock wraps at 2**30 us
HISTORY = 100_000  # samples kept for the lateness/interval percentiles (about 17 min at 100 Hz)


@dataclass
class LoopStats:
    """What the loop measured: counts, and recent lateness and sample intervals in microseconds."""

    samples: int = 0
    late: int = 0  # taken more than late_us after the deadline (taken, in order)
    skipped: int = 0  # periods without a sample of their own (the App's overruns)
    drdy_edges: int = 0  # INTB falling edges seen
    drdy_waits: int = 0  # samples that waited for INTB (no conversion signalled since the last)
    drdy_missed: int = 0  # ... and the edge did not come within drdy_wait_us: sampled anyway
    step_cpu_ns: int = 0  # thread CPU time in the steps that sampled
    lateness_us: deque[int] = field(default_factory=lambda: deque(maxlen=HISTORY))
    intervals_us: deque[int] = field(default_factory=lambda: deque(maxlen=HISTORY))

    def cpu_us_per_sample(self) -> float:
        return self.step_cpu_ns / 1000 / self.samples if self.samples else 0.0


def percentile(values: Any, q: float) -> float:
    """The q-th percentile (0..100) by nearest rank; nan for no values."""
    data = sorted(values)
    if not data:
        return float("nan")
    k = min(len(data) - 1, max(0, int(round(q / 100 * (len(data) - 1)))))
    return float(data[k])


class LinuxBoard:
    """The App on real time: `config` (the board file as a dict), adapters, a serial side."""

    def __init__(
        self,
        config: dict[str, Any],
        buses: list[Any],
        serial: Any,
        *,
        clock: Any = None,
        intb: EdgeSource | None = None,
        drdy_wait_us: int = 2000,
        report_s: float = REPORT_S,
    ) -> None:
        self.fw = firmware()
        self.clock = clock if clock is not None else self.fw.main._TimeClock()
        self.serial = serial
        self.buses = buses
        self.intb = intb
        self.drdy_wait_us = drdy_wait_us
        self.report_s = report_s
        self.stats = LoopStats()
        self.app = self.fw.main.App(config=config, bus=buses, serial=serial, clock=self.clock)
        self._fresh = 0
        self._last_t: int | None = None
        self._late_told = 0
        self._next_report_us = (self.clock.ticks_us() + int(report_s * 1e6)) & TICKS_MASK

    @property
    def late_us(self) -> int:
        return max(LATE_MIN_US, self.app.period_us // 4)

    def run(self, stop_event: threading.Event | None = None) -> None:
        """Step the App at its period until a host `stop` or `stop_event`."""
        app = self.app
        app.running = True
        while app.running and not (stop_event is not None and stop_event.is_set()):
            wait_us = app.us_until_due()
            if wait_us > 0:
                self._wait(wait_us / 1e6)
                if app.us_until_due() > 0:
                    self._sample()  # host bytes arrived: their commands now (a sample only if due)
                    continue
            if self.intb is not None:
                self._await_drdy()
            self._sample()
            if self.fw.fdc2214_sim.ticks_diff(self.clock.ticks_us(), self._next_report_us) >= 0:
                self._report()

    def _idle(self, r: list[int], w: list[int], timeout_s: float) -> list[int]:
        """The loop's only blocking call: the fds readable within timeout_s (or when writable)."""
        if not r and not w:
            time.sleep(timeout_s)
            return []
        return select.select(r, w, [], timeout_s)[0]

    def _wait(self, timeout_s: float, intb_only: bool = False) -> None:
        r, w = ([], []) if intb_only else self.serial.fds()
        if self.intb is not None:
            r = [*r, self.intb.fileno()]
        ready = self._idle(r, w, timeout_s)
        if self.intb is not None and self.intb.fileno() in ready:
            n = self.intb.drain()
            self._fresh += n
            self.stats.drdy_edges += n

    def _await_drdy(self) -> None:
        """No conversion signalled since the last sample: wait for one, up to drdy_wait_us."""
        if self._fresh:
            return
        self.stats.drdy_waits += 1
        self._wait(self.drdy_wait_us / 1e6, intb_only=True)
        if not self._fresh:
            self.stats.drdy_missed += 1

    def _sample(self) -> None:
        """One App.step(); if it sampled, its lateness, interval and CPU time are counted."""
        app, s = self.app, self.stats
        lateness = max(0, -app.us_until_due())
        t = self.clock.ticks_us()
        cpu0 = time.thread_time_ns()
        sampled = self._step()
        if not sampled:
            return
        s.step_cpu_ns += time.thread_time_ns() - cpu0
        s.samples += 1
        s.skipped = app.overruns
        s.lateness_us.append(lateness)
        if lateness > self.late_us:
            s.late += 1
        if self._last_t is not None:
            s.intervals_us.append((t - self._last_t) & TICKS_MASK)
        self._last_t = t
        self._fresh = 0

    def _step(self) -> bool:
        return bool(self.app.step_or_fault())

    def _report(self) -> None:
        """Late samples since the last report: a fault frame for the host and a log line."""
        self._next_report_us = (self.clock.ticks_us() + int(self.report_s * 1e6)) & TICKS_MASK
        new = self.stats.late - self._late_told
        if not new:
            return
        self._late_told = self.stats.late
        text = (
            f"{new} samples late by more than {self.late_us} us in {self.report_s:g} s "
            f"(taken, not skipped; {self.stats.late} late, {self.stats.skipped} skipped in all)"
        )
        keys = self.fw.keys
        self.app.fault(keys.SRC_FIRMWARE, keys.FAULT_OVERRUN, text)
        log.warning("%s", text)

    def summary(self) -> str:
        s = self.stats
        return (
            f"{s.samples} samples, {s.late} late (> {self.late_us} us), {s.skipped} periods skipped, "
            f"{self.app.i2c_errors} I2C errors, {self.app.faults_sent} faults sent"
        )

    def close(self) -> None:
        for b in self.buses:
            close = getattr(b, "close", None)
            if close is not None:
                close()
        if self.intb is not None:
            self.intb.close()
