"""The App on CPython through smbus2 and the simulated chip: frames, and bus faults mid-run that
become the firmware's fault frames and recovery (chip offline after three failed reads,
re-initialised every second), as on a microcontroller."""

from __future__ import annotations

import socket

from capskin.linuxboard.board_file import linux_board_file
from capskin.linuxboard.firmware import firmware
from capskin.linuxboard.serial_side import SocketSerial
from capskin.linuxboard.simulated import SimulatedBoard
from capskin.paths import import_firmware_module
from capskin.protocol import Deframer, Fault, Hello, Sample, decode
from capskin.sim.virtual_board import ConstantSource

FW = firmware()
K = FW.keys
FDC = import_firmware_module("fdc2214")
SRC_CHIP, FAULT_I2C = K.SRC_CHIP, K.FAULT_I2C
C_PF = (60.0, 65.0, 70.0, 75.0)


class Board:
    """A SimulatedBoard on a socket pair, ticked by hand; `messages()` decodes what it sent."""

    def __init__(self) -> None:
        self.host, board_end = socket.socketpair()
        self.sim = SimulatedBoard(ConstantSource(C_PF), linux_board_file(1), SocketSerial(board_end))
        self.deframer = Deframer()

    def ticks(self, n: int) -> list:
        for _ in range(n):
            self.sim.tick()
        return self.messages()

    def messages(self) -> list:
        self.host.setblocking(False)
        out = []
        while True:
            self.sim.serial.flush()  # what the socket buffer could not take yet
            try:
                data = self.host.recv(65536)
            except BlockingIOError:
                if not self.sim.serial.backlog:
                    return out
                continue
            out += [decode(p) for p in self.deframer.feed(data)]


def _stale(s: Sample) -> bool:
    return all(f & K.STALE for f in s.flags)


def test_frames_through_smbus2_carry_the_simulated_counts():
    b = Board()
    msgs = b.ticks(200)
    assert isinstance(msgs[0], Hello) and msgs[0].chip_mfrs == (0x5449,)
    samples = [m for m in msgs if isinstance(m, Sample)]
    assert [s.t_us for s in samples] == [1000] + [10_000 * k for k in range(1, 21)]  # t=0 boot, 1 ms ticks
    assert [s.seq for s in samples] == list(range(21))
    f_ref = 40_000_000
    for ch, c in enumerate(C_PF):
        assert abs(samples[-1].raw[ch] - FDC.c_pf_to_count(c, 2, f_ref, 18000, 33000)) <= 1
    assert list(samples[-1].raw) == sorted(samples[-1].raw, reverse=True)  # more pF, lower frequency
    assert not any(_stale(s) for s in samples[2:])


def test_nack_and_timeout_mid_run_are_fault_frames_then_fresh_samples():
    b = Board()
    b.ticks(100)
    adapter = b.sim.adapters[0]
    adapter.nack = 1
    msgs = b.ticks(10)
    faults = [m for m in msgs if isinstance(m, Fault)]
    assert [(f.source, f.code) for f in faults] == [(SRC_CHIP, FAULT_I2C)]
    assert "chip 0x2a read" in faults[0].detail and "Remote I/O error" in faults[0].detail
    samples = [m for m in msgs if isinstance(m, Sample)]
    assert _stale(samples[0])
    assert not _stale(b.ticks(10)[-1])  # the next read works: the error count starts again
    adapter.timeout = 1
    msgs = b.ticks(10)
    faults = [m for m in msgs if isinstance(m, Fault)]
    assert len(faults) == 1 and "timed out" in faults[0].detail
    samples = [m for m in b.ticks(30) if isinstance(m, Sample)]
    assert samples and not any(_stale(s) for s in samples)  # one error is not a chip lost


def test_a_bus_that_disappears_gives_faults_then_recovers_when_it_returns():
    b = Board()
    b.ticks(100)
    adapter = b.sim.adapters[0]
    adapter.remove()
    msgs = b.ticks(3000)  # 3 s without the bus
    faults = [m for m in msgs if isinstance(m, Fault)]
    details = [f.detail for f in faults]
    assert all((f.source, f.code) == (SRC_CHIP, FAULT_I2C) for f in faults)
    assert "/dev/i2c-1 went away" in details[0]  # the first failed read
    assert sum("read" in d for d in details) == 2  # first error, and the third (chip offline)
    inits = [d for d in details if "init" in d]
    assert 2 <= len(inits) <= 4 and all("/dev/i2c-1 does not exist" in d for d in inits)  # once a second
    samples = [m for m in msgs if isinstance(m, Sample)]
    assert len(samples) == 300 and all(_stale(s) for s in samples[3:])  # every period still sent
    adapter.restore()
    msgs = b.ticks(2000)
    assert not [m for m in msgs if isinstance(m, Fault)]
    samples = [m for m in msgs if isinstance(m, Sample)]
    assert not _stale(samples[-1]) and samples[-1].raw == b.ticks(10)[-1].raw
    assert b.sim.app.chips[0].drv is not None
