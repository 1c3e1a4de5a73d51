"""Bring a board's firmware back, stop it, or say what runs on a port: `capskin board`.

After `capskin flash --stay-in-repl` (or `capskin board stop`) the board sits at the MicroPython
REPL; a soft reset from the friendly REPL runs main.py, as at power-on, and the firmware's hello
proves it is back. `status` listens for a hello first (asking for it), and only then pokes the
REPL, so a running firmware is never disturbed by it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import serial

from capskin.flash import install
from capskin.flash.board import PROMPTS, FlashError, _read_for, stop_firmware
from capskin.link.diagnose import no_hello
from capskin.protocol import Deframer, Hello, ProtocolError, RequestHello, decode, encode_frame

LISTEN_S = 2.5  # a running firmware answers request_hello within a frame period or two


@dataclass(frozen=True)
class PortStatus:
    running: bool  # the capskin firmware answered with a hello
    text: str  # one line: what is on the port (and what to do, when it is not the firmware)


def _open(port: str) -> serial.Serial:
    try:
        return serial.serial_for_url(port, baudrate=115200, timeout=0.05)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise FlashError(f"cannot open {port}: {exc}") from exc


def status(port: str, listen_s: float = LISTEN_S) -> PortStatus:
    """What answers on `port`: the capskin firmware (its hello), a REPL, nothing, or other bytes."""
    seen = bytearray()
    deframer = Deframer()
    with _open(port) as ser:
        ser.reset_input_buffer()
        ser.write(b"\x00" + encode_frame(RequestHello(seq=1)))
        end = time.monotonic() + listen_s
        while time.monotonic() < end:
            data = ser.read(ser.in_waiting or 1)
            seen += data[: max(0, 4096 - len(seen))]
            for payload in deframer.feed(data):
                try:
                    msg = decode(payload)
                except ProtocolError as exc:
                    if "major version" in str(exc):
                        return PortStatus(False, f"{port}: a capskin board of another release: {exc}")
                    continue
                if isinstance(msg, Hello):
                    return PortStatus(True, _hello_text(port, msg))
        # Not the firmware (it would have answered): at a REPL ^C ^B shows the friendly prompt.
        ser.write(b"\r\x03\x02")
        seen += _read_for(ser, 1.0, PROMPTS)
    return PortStatus(False, no_hello(bytes(seen), port, listen_s).text)


def _hello_text(port: str, h: Hello) -> str:
    return (
        f"{port}: capskin firmware {h.fw_version} running (board {h.board!r}, {len(h.channels)} channels, "
        f"period {h.period_us} us)"
    )


def start(port: str, hello_timeout_s: float = 10.0) -> str:
    """Start the firmware from the REPL (soft reset runs main.py); already running is fine."""
    now = status(port)
    if now.running:
        return f"{now.text}: already running"
    _soft_reset(port)
    return _wait_for_firmware(port, hello_timeout_s)


def stop(port: str) -> str:
    """Stop the firmware's loop (the host `stop` command): the board is left at the REPL."""
    was_running = stop_firmware(port)
    if was_running:
        return (
            f"{port}: capskin firmware stopped; the board is at the MicroPython REPL (`capskin board start`)"
        )
    return f"{port}: no firmware was running; the board is at the MicroPython REPL"


def reset(port: str, hello_timeout_s: float = 10.0) -> str:
    """Stop the firmware if it runs, then soft-reset the board so main.py starts afresh."""
    stop_firmware(port)
    _soft_reset(port)
    return _wait_for_firmware(port, hello_timeout_s)


def _soft_reset(port: str) -> None:
    with _open(port) as ser:
        ser.write(b"\r\x03\x02")  # from a raw or friendly REPL to the friendly one
        got = _read_for(ser, 2.0, PROMPTS)
        if not any(p in got for p in PROMPTS):
            raise FlashError(f"no MicroPython REPL on {port}: {no_hello(got, port, 2.0).text}")
        ser.write(b"\x04")  # Ctrl-D at the friendly REPL: soft reset, then boot.py and main.py run
        time.sleep(0.1)


def _wait_for_firmware(port: str, hello_timeout_s: float) -> str:
    try:
        check = install.read_hello(port, hello_timeout_s)
    except FlashError as exc:
        raise FlashError(
            f"{exc} (is the firmware installed? `capskin flash --port {port}` installs it)"
        ) from exc
    return f"{_hello_text(port, check.hello)}: started ({check.seconds:.1f} s after the reset)"
