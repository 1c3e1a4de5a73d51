"""The virtual board boots the real firmware/ and streams frames the host protocol decodes."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
import serial
from capskin.protocol import Ack, Deframer, Hello, RequestHello, Sample, Stop, decode, encode_frame
from capskin.protocol.units import counts_to_pf
from capskin.sim.simboard import behind_note
from capskin.sim.virtual_board import VirtualBoard


class StepSource:
    """Capacitances that change at a known time, and a joint that turns with time."""

    def __init__(self, before_pf: float, after_pf: float, at_s: float) -> None:
        self.before_pf, self.after_pf, self.at_s = before_pf, after_pf, at_s

    def sample(self, t_s: float):
        c = self.after_pf if t_s >= self.at_s else self.before_pf
        return type("S", (), {"c_pf": (c, c + 1.0, c + 2.0, c + 3.0), "angles_rad": (0.1 * t_s, -0.5)})()


def read_messages(ser: serial.Serial, seconds: float, until=None) -> list:
    deframer, out = Deframer(), []
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        for payload in deframer.feed(ser.read(ser.in_waiting or 1)):
            out.append(decode(payload))
            if until is not None and until(out[-1]):
                return out
    return out


def hello_of(ser: serial.Serial) -> Hello:
    ser.write(b"\x00" + encode_frame(RequestHello(seq=7)))
    msgs = read_messages(ser, 10, until=lambda m: isinstance(m, Hello))
    hellos = [m for m in msgs if isinstance(m, Hello)]
    assert hellos, f"no hello among {len(msgs)} messages"
    return hellos[0]


def test_firmware_streams_samples_that_decode_to_the_simulated_capacitance():
    source = StepSource(before_pf=60.0, after_pf=75.0, at_s=1.5)
    # fast mode ticks on while nobody reads: a history of 300 s keeps the last sample's pose however
    # far ahead a loaded machine lets the board run before the lookup at the end
    with VirtualBoard(source, fast=True, history=300_000) as board:
        board.wait_for_mode("app")
        with serial.serial_for_url(board.port, timeout=0.05) as ser:
            hello = hello_of(ser)
            assert hello.fw_version == "0.1.0" and len(hello.channels) == 4
            samples = [m for m in read_messages(ser, 3.0) if isinstance(m, Sample)]
    assert len(samples) > 50, board.output_tail()[-500:]
    seqs = [s.seq for s in samples]
    assert all((b - a) % 65536 == 1 for a, b in zip(seqs, seqs[1:], strict=False)), "frames lost"
    steps = {(b.t_us - a.t_us) % 2**30 for a, b in zip(samples, samples[1:], strict=False)}
    assert steps == {hello.period_us}
    for s in samples:
        t_s = s.t_us / 1e6
        if abs(t_s - source.at_s) < 0.05:
            continue  # the conversion in flight at the step mixes both values
        want = source.after_pf if t_s > source.at_s else source.before_pf
        got = [counts_to_pf(raw, ch) for raw, ch in zip(s.raw, hello.channels, strict=True)]
        assert got == pytest.approx([want, want + 1, want + 2, want + 3], abs=0.05), (t_s, got)
    # joint angles of the simulated arm, looked up by device time
    last = samples[-1]
    angle = board.joint_angles_rad(last.t_us)
    assert angle[0] == pytest.approx(0.1 * last.t_us / 1e6, abs=0.002) and angle[1] == -0.5
    assert board.joint_angles_rad(last.t_us - 400_000_000) == ()  # older than the history: no angles


def test_real_time_pacing_never_runs_ahead_of_the_clock():
    """Paced, simulated time keeps to wall time or falls behind (a loaded machine), never ahead."""
    with VirtualBoard(fast=False) as board:
        board.wait_for_mode("app")
        with serial.serial_for_url(board.port, timeout=0.05) as ser:
            read_messages(ser, 0.3)
            t0 = time.monotonic()
            samples = [m for m in read_messages(ser, 2.0) if isinstance(m, Sample)]
            wall = time.monotonic() - t0
    assert len(samples) >= 10
    seqs = [s.seq for s in samples]
    assert all((b - a) % 65536 == 1 for a, b in zip(seqs, seqs[1:], strict=False)), "frames lost"
    steps = {(b.t_us - a.t_us) % 2**30 for a, b in zip(samples, samples[1:], strict=False)}
    assert steps == {10_000}  # period_us 10000, however slowly the machine ran it
    span_s = ((samples[-1].t_us - samples[0].t_us) % 2**30) / 1e6
    assert span_s <= wall + 0.1  # one 10 ms batch of slack: never ahead of real time


def test_a_paced_board_that_cannot_keep_up_says_so():
    """No machine runs the firmware at 1000x real time: the board counts what it skipped."""
    with VirtualBoard(fast=False, speed=1000.0) as board:
        board.wait_for_mode("app")
        with serial.serial_for_url(board.port, timeout=0.05) as ser:
            read_messages(ser, 1.5)
        assert board.lag_events > 0 and board.lost_s > 0
        assert behind_note(board).startswith("SIM BEHIND real time")
    with VirtualBoard(fast=True) as board:
        board.wait_for_mode("app")
        assert behind_note(board) == ""  # fast mode has no schedule to fall behind


def test_stop_returns_to_the_repl_for_mpremote_and_soft_reset_restarts_the_firmware():
    with VirtualBoard(fast=True) as board:
        board.wait_for_mode("app")
        with serial.serial_for_url(board.port, timeout=0.05) as ser:
            ser.write(b"\x00" + encode_frame(Stop(seq=42)))
            msgs = read_messages(ser, 5, until=lambda m: isinstance(m, Ack))
            assert any(isinstance(m, Ack) and m.seq == 42 for m in msgs)
        board.wait_for_mode("repl")
        r = subprocess.run(
            [sys.executable, "-m", "mpremote", "connect", board.port, "exec", "import main; print(main.App)"],
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert r.returncode == 0, r.stderr
        assert "<class 'App'>" in r.stdout
        # Ctrl-D at the friendly prompt: soft reboot runs main.py again, as on a board.
        with serial.serial_for_url(board.port, timeout=0.05) as ser:
            ser.write(b"\r\x02\x04")
            board.wait_for_mode("app")
            samples = [m for m in read_messages(ser, 1.0) if isinstance(m, Sample)]
        assert samples and samples[0].seq < 50


def test_firmware_ignores_ctrl_c_bytes_while_running():
    """Command frames may contain 0x03, so the running loop must not treat it as an interrupt."""
    with VirtualBoard(fast=True) as board:
        board.wait_for_mode("app")
        with serial.serial_for_url(board.port, timeout=0.05) as ser:
            ser.write(b"\r\x03\x03")
            time.sleep(0.3)
            assert board.mode == "app"
            assert [m for m in read_messages(ser, 0.5) if isinstance(m, Sample)]


def test_repeated_stop_exec_soft_reset_cycles_keep_the_interpreter_sound():
    """Each mpremote exec soft-resets; a fresh wasm instance per reset used to corrupt the heap at random."""
    with VirtualBoard(fast=True) as board:
        for cycle in range(5):
            board.wait_for_mode("app", timeout_s=60)
            with serial.serial_for_url(board.port, timeout=0.05) as ser:
                assert [m for m in read_messages(ser, 0.3) if isinstance(m, Sample)], cycle
                ser.write(b"\x00" + encode_frame(Stop(seq=cycle + 1)))
                read_messages(ser, 30, until=lambda m: isinstance(m, Ack))
            board.wait_for_mode("repl", timeout_s=60)
            r = subprocess.run(
                [sys.executable, "-m", "mpremote", "connect", board.port, "exec",
                 "import json, os; print(json.dumps(sorted(os.listdir('/'))), sum(range(1000)))"],
                capture_output=True, text=True, timeout=90,
            )  # fmt: skip
            assert r.returncode == 0, (cycle, r.stderr, list(board.log)[-3:])
            assert '"main.py"' in r.stdout and "499500" in r.stdout, r.stdout
            with serial.serial_for_url(board.port, timeout=0.05) as ser:
                ser.write(b"\r\x02\x04")  # friendly prompt, Ctrl-D: main.py runs again
                board.wait_for_mode("app", timeout_s=60)
    assert not any("bridge error" in line for line in board.log), list(board.log)
