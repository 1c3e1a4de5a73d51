"""The Linux loop's timing, in simulated time: the loop's one blocking call (`_idle`) advances a
simulated clock by what it was asked to wait plus an injected oversleep, so lateness, late
samples and skipped periods are exact, whatever the machine's speed."""

from __future__ import annotations

import socket
import threading

from capskin.linuxboard.board_file import linux_board_file
from capskin.linuxboard.firmware import firmware
from capskin.linuxboard.runner import LinuxBoard
from capskin.linuxboard.serial_side import SocketSerial
from capskin.linuxboard.simulated import simulated_buses
from capskin.protocol import Deframer, Fault, Sample, decode
from hypothesis import given, settings
from hypothesis import strategies as st

FW = firmware()
PERIOD_US = 10_000


class FakeEdges:
    """INTB without gpiod: `pending` edges are there to drain; the fd is a real (unused) pipe end."""

    def __init__(self) -> None:
        import os

        self._r, self._w = os.pipe()
        self.pending = 0

    def fileno(self) -> int:
        return self._r

    def drain(self) -> int:
        n, self.pending = self.pending, 0
        return n

    def close(self) -> None:
        import os

        os.close(self._r)
        os.close(self._w)


class SimTimeBoard(LinuxBoard):
    def __init__(self, oversleep_us, intb=None, edge_before_deadline=True, report_s=10.0):
        clock = FW.fdc2214_sim.SimClock(0)
        cfg = linux_board_file(1)
        self.chips, self.adapters, buses = simulated_buses(cfg, clock)
        self.host, board_end = socket.socketpair()
        super().__init__(cfg, buses, SocketSerial(board_end), clock=clock, intb=intb, report_s=report_s)
        self.oversleep = list(oversleep_us)
        self.edge_before_deadline = edge_before_deadline
        self.stop_event = threading.Event()
        self.waits_us: list[int] = []

    def _idle(self, r, w, timeout_s):
        dt = round(timeout_s * 1e6)
        self.waits_us.append(dt)
        intb_wait = self.intb is not None and r == [self.intb.fileno()]
        if intb_wait:  # waiting for DRDY at a due sample
            self.clock.advance_us(dt)
            return []
        if not self.oversleep:
            self.stop_event.set()
            return []
        self.clock.advance_us(dt + self.oversleep.pop(0))
        if self.intb is not None and self.edge_before_deadline:
            self.intb.pending += 1
            return [self.intb.fileno()]
        return []

    def go(self):
        self.run(self.stop_event)
        out, d = [], Deframer()
        self.host.setblocking(False)
        while True:
            self.serial.flush()
            try:
                data = self.host.recv(65536)
            except BlockingIOError:
                if not self.serial.backlog:
                    return out
                continue
            out += [decode(p) for p in d.feed(data)]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(0, 3 * PERIOD_US), min_size=1, max_size=60))
def test_every_period_is_sampled_or_counted_and_late_samples_are_counted(oversleep):
    b = SimTimeBoard(oversleep)
    msgs = b.go()
    s = b.stats
    assert s.samples == 1 + len(oversleep)  # the first is due at once; one after every wait
    assert list(s.lateness_us) == [0, *oversleep]
    assert s.late == sum(o > b.late_us for o in oversleep)
    assert s.skipped == sum(o // PERIOD_US for o in oversleep) == b.app.overruns
    samples = [m for m in msgs if isinstance(m, Sample)]
    assert len(samples) == s.samples and [m.seq for m in samples] == list(range(s.samples))
    span = samples[-1].t_us - samples[0].t_us
    assert s.samples + s.skipped == span // PERIOD_US + 1  # every period of the grid accounted for
    assert sum(s.intervals_us) == span
    assert all(w <= PERIOD_US for w in b.waits_us)  # the loop never sleeps past a deadline it knows


def test_late_samples_are_reported_to_the_host_as_a_fault_once_per_report_interval():
    b = SimTimeBoard([3000] * 5 + [0] * 1100)  # 5 samples 3 ms late (> 2.5 ms), then 11 s on time
    msgs = b.go()
    late = [m for m in msgs if isinstance(m, Fault) and "late" in m.detail]
    assert len(late) == 1 and late[0].code == FW.keys.FAULT_OVERRUN
    assert late[0].detail.startswith("5 samples late by more than 2500 us in 10 s (taken, not skipped")
    assert b.stats.late == 5 and b.stats.skipped == 0


def test_with_intb_a_due_sample_waits_for_data_ready_only_when_none_came():
    b = SimTimeBoard([0] * 50, intb=FakeEdges(), edge_before_deadline=True)
    b.go()
    assert b.stats.drdy_waits == 1 and b.stats.drdy_edges == 50  # only the very first sample waited
    b = SimTimeBoard([0] * 50, intb=FakeEdges(), edge_before_deadline=False)
    b.go()
    s = b.stats
    assert s.drdy_waits == s.samples == 51 and s.drdy_missed == 51  # no edge: sampled anyway
    assert list(s.lateness_us)[1:] == [b.drdy_wait_us] * 50 and s.late == 0  # 2 ms < 2.5 ms
