"""Channels of the virtual board: two chips (8 channels), per-channel tanks, unconnected channels."""

from __future__ import annotations

import json
import time

import pytest
import serial
from capskin.protocol import Deframer, Fault, Hello, RequestHello, Sample, decode, encode_frame
from capskin.protocol.keys import FaultCode, Flag
from capskin.protocol.units import counts_to_pf
from capskin.sim.virtual_board import ConstantSource, VirtualBoard, VirtualBoardError, firmware_files

TWO_CHIPS = {
    "board": "two",
    "chips": [{"address": 0x2A, "channels": 4}, {"address": 0x2B, "channels": 4}],
    "channels": [
        {"name": f"e{i}", "l_nh": 18000 if i != 5 else 12000, "c_tank_ff": 33000 if i != 6 else 47000}
        for i in range(8)
    ],
}


def collect(ser: serial.Serial, seconds: float, n_samples: int) -> list:
    deframer, out = Deframer(), []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and sum(isinstance(m, Sample) for m in out) < n_samples:
        for payload in deframer.feed(ser.read(ser.in_waiting or 1)):
            out.append(decode(payload))
    return out


def hello_and_samples(board: VirtualBoard, n_samples: int = 30) -> tuple[Hello, list[Sample], list[Fault]]:
    with serial.serial_for_url(board.port, timeout=0.05) as ser:
        ser.write(b"\x00" + encode_frame(RequestHello(seq=3)))
        msgs = collect(ser, 60, n_samples)
    hellos = [m for m in msgs if isinstance(m, Hello)]
    assert hellos, board.output_tail()[-300:]
    return hellos[0], [m for m in msgs if isinstance(m, Sample)], [m for m in msgs if isinstance(m, Fault)]


def test_two_chips_give_eight_channels_with_their_own_tanks():
    c_pf = [50.0 + 3 * i for i in range(8)]
    files = firmware_files() | {"/capskin_board.json": json.dumps(TWO_CHIPS).encode()}
    with VirtualBoard(ConstantSource(c_pf), files=files, fast=True) as board:
        board.wait_for_mode("app", timeout_s=60)
        hello, samples, faults = hello_and_samples(board)
    assert board.channels == 8
    assert [c.name for c in hello.channels] == [f"e{i}" for i in range(8)]
    assert not faults, faults
    assert len(samples) >= 20
    last = samples[-1]
    got = [counts_to_pf(raw, ch) for raw, ch in zip(last.raw, hello.channels, strict=True)]
    # channels 5 (12 uH) and 6 (47 pF tank) read right only if the simulated chip honours their tank
    assert got == pytest.approx(c_pf, abs=0.05)
    assert all(not f & (Flag.ERR_WD | Flag.STALE) for f in last.flags)


def test_channels_without_an_electrode_report_a_watchdog_fault_not_zero_pf():
    with VirtualBoard(ConstantSource((60.0, 61.0)), fast=True) as board:  # 2 electrodes, 4 channels
        board.wait_for_mode("app", timeout_s=60)
        hello, samples, _ = hello_and_samples(board)
    assert len(hello.channels) == 4 and samples
    last = samples[-1]
    assert [bool(f & Flag.ERR_WD) for f in last.flags] == [False, False, True, True]
    got = [counts_to_pf(raw, ch) for raw, ch in zip(last.raw[:2], hello.channels[:2], strict=True)]
    assert got == pytest.approx([60.0, 61.0], abs=0.05)
    # The faults went out with the first samples, before this host connected: the board's first bytes.
    faults = [m for m in map(decode, Deframer().feed(board.output_head())) if isinstance(m, Fault)]
    assert {(f.ch, f.code) for f in faults} >= {(2, FaultCode.WATCHDOG), (3, FaultCode.WATCHDOG)}


def test_more_electrodes_than_channels_is_an_error_naming_both():
    board = VirtualBoard(ConstantSource((60.0,) * 5), fast=True)
    with pytest.raises(VirtualBoardError, match="5 electrodes, the board's configuration 4 channels"):
        board.start()
    board.stop()
