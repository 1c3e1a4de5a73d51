"""Reach a board's REPL and read what it is: port discovery, firmware stop, MicroPython probe.

A board running the capskin loop has Ctrl-C turned off (command frames may contain 0x03), so
mpremote alone cannot interrupt it: the host `stop` command ends the loop first.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import serial
import serial.tools.list_ports
from mpremote.transport import TransportError
from mpremote.transport_serial import SerialTransport

from capskin.protocol import Stop, encode_frame

# USB vendor ids of MicroPython boards and their usual USB-serial bridges.
BOARD_VIDS = {
    0x2E8A: "Raspberry Pi (RP2040/RP2350)",
    0x303A: "Espressif (native USB)",
    0xF055: "MicroPython",
    0x10C4: "Silicon Labs CP210x",
    0x1A86: "WCH CH340",
    0x0403: "FTDI",
}
# sys.implementation._mpy >> 10: the native architecture (py/persistentcode.h, MP_NATIVE_ARCH_*).
MPY_ARCHS = (
    None,
    "x86",
    "x64",
    "armv6",
    "armv6m",
    "armv7m",
    "armv7em",
    "armv7emsp",
    "armv7emdp",
    "xtensa",
    "xtensawin",
    "rv32imc",
    "rv64imc",
)
PROMPTS = (b">>> ", b"raw REPL; CTRL-B to exit\r\n>")


class FlashError(RuntimeError):
    """A flash or configure step failed; the message says which and what to do."""


@dataclass(frozen=True)
class BoardInfo:
    """What the board reports about itself (read over the raw REPL)."""

    version: tuple[int, int, int]
    mpy: int  # sys.implementation._mpy: bits 0-7 version, 8-9 sub-version, 10+ native arch
    platform: str
    machine: str
    free_bytes: int

    @property
    def mpy_version(self) -> tuple[int, int]:
        return self.mpy & 0xFF, (self.mpy >> 8) & 3

    @property
    def arch(self) -> str | None:
        """The mpy-cross `-march` for native code, None if the port has no native emitter."""
        index = self.mpy >> 10
        return MPY_ARCHS[index] if index < len(MPY_ARCHS) else None

    @property
    def version_text(self) -> str:
        return ".".join(str(v) for v in self.version)


PROBE = (
    "import sys, os\n"
    "try:\n s = os.statvfs('/')\n free = s[0] * s[4]\n"
    "except Exception:\n free = -1\n"
    "print(repr((tuple(sys.implementation.version[:3]), getattr(sys.implementation, '_mpy', 0),"
    " sys.platform, getattr(sys.implementation, '_machine', ''), free)))\n"
)


def find_port() -> str:
    """The one attached MicroPython-looking USB serial port; FlashError if none or several."""
    ports = [p for p in serial.tools.list_ports.comports() if p.vid in BOARD_VIDS]
    if not ports:
        raise FlashError("no board found: plug it in over USB or give --port (e.g. --port /dev/ttyACM0)")
    if len(ports) > 1:
        names = ", ".join(f"{p.device} ({BOARD_VIDS[p.vid]})" for p in ports)
        raise FlashError(f"several boards found: {names}; choose one with --port")
    return ports[0].device


def _read_for(ser: serial.Serial, seconds: float, until: tuple[bytes, ...]) -> bytes:
    data = b""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        data += ser.read(ser.in_waiting or 1)
        if any(p in data[-4096:] for p in until):
            break
    return data


def stop_firmware(port: str, timeout_s: float = 15.0) -> bool:
    """Make sure the REPL answers on `port`: if the capskin loop runs, send it `stop`.

    Returns True if the firmware was running (so the caller can restart it when done)."""
    try:
        ser = serial.serial_for_url(port, baudrate=115200, timeout=0.05)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise FlashError(f"cannot open {port}: {exc}") from exc
    with ser:
        ser.reset_input_buffer()
        # At a REPL (friendly or raw) ^C ^B shows the friendly prompt; the loop just drops them.
        ser.write(b"\r\x03\x02")
        data = _read_for(ser, 1.0, PROMPTS)
        was_running = not any(p in data for p in PROMPTS)
        if was_running:
            # A 0x00 first ends any partial frame the firmware's deframer holds.
            ser.write(b"\x00" + encode_frame(Stop(seq=1)))
            data = _read_for(ser, timeout_s, PROMPTS)
    if not any(p in data for p in PROMPTS):
        raise FlashError(
            f"no MicroPython REPL on {port} within {timeout_s} s: is it a MicroPython board "
            "with capskin (or blank)? Try unplugging it and giving --port"
        )
    return was_running


# Seconds one read may wait. mpremote's transport waits forever by default (on a pty every read
# blocks), so a lost byte would hang `capskin flash`; with this it fails with a TransportError.
READ_TIMEOUT_S = 20.0


def connect(port: str) -> tuple[SerialTransport, bool]:
    """A raw-REPL mpremote transport on `port` (the firmware stopped first), and whether it ran."""
    was_running = stop_firmware(port)
    try:
        transport = SerialTransport(port, baudrate=115200, timeout=READ_TIMEOUT_S)
        transport.enter_raw_repl(soft_reset=False)
    except TransportError as exc:
        raise FlashError(f"cannot enter the raw REPL on {port}: {exc}") from exc
    return transport, was_running


def probe(transport: SerialTransport) -> BoardInfo:
    """Read version, mpy format, platform and free flash from the board."""
    import ast

    out = transport.exec(PROBE).decode(errors="replace").strip().splitlines()
    try:
        version, mpy, platform, machine, free = ast.literal_eval(out[-1])
    except (ValueError, SyntaxError, IndexError) as exc:
        raise FlashError(f"board answered the probe with {out!r}: not a MicroPython REPL?") from exc
    return BoardInfo(tuple(int(v) for v in version), int(mpy), str(platform), str(machine), int(free))
