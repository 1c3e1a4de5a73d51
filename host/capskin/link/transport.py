"""Byte transports to a board: anything `serial.serial_for_url` opens (/dev/tty*, pty, socket://, loop://).

The session only needs `read_available() -> bytes` (never blocks), `write(bytes)` and `close()`;
an unplugged board shows up as `LinkLost` from either, whatever the transport. `fileno()` gives
the descriptor the daemon waits on in select() (None: the transport has none, so it is polled).
"""

from __future__ import annotations

import os

import serial

HANDLERS_ENV = "CAPSKIN_SERIAL_HANDLERS"


def register_url_handlers(packages: str | None = None) -> list[str]:
    """Add packages of pyserial URL handlers (comma-separated; default: $CAPSKIN_SERIAL_HANDLERS).

    pyserial opens `<scheme>://...` with the module `protocol_<scheme>` (a `Serial` class) of the
    first package in `serial.protocol_handler_packages` that has one, so a new transport is one
    such module (pyserial's own `urlhandler` package is the example); every port capskin opens goes
    through `serial_for_url`. Returns the packages added.
    """
    text = os.environ.get(HANDLERS_ENV, "") if packages is None else packages
    added = []
    for name in (p.strip() for p in text.split(",")):
        if name and name not in serial.protocol_handler_packages:
            serial.protocol_handler_packages.append(name)
            added.append(name)
    return added


register_url_handlers()


class LinkLost(OSError):
    """The board went away (unplugged, socket closed, pty gone); the text says how."""


class SerialTransport:
    def __init__(self, url: str, baudrate: int = 115200) -> None:
        try:
            self.port = serial.serial_for_url(url, baudrate=baudrate, timeout=0, write_timeout=1.0)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkLost(f"cannot open {url}: {exc}") from exc
        self.url = url

    def read_available(self, limit: int = 65536) -> bytes:
        try:
            data = self.port.read(limit)  # timeout=0: whatever is there now, up to limit
        except (serial.SerialException, OSError) as exc:
            raise LinkLost(f"{self.url}: {exc}") from exc
        return bytes(data)

    def fileno(self) -> int | None:
        try:
            return int(self.port.fileno())  # a tty, a pty, socket:// ; loop:// has none
        except (AttributeError, NotImplementedError, OSError, ValueError, TypeError):
            return None

    def write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except (serial.SerialException, OSError) as exc:
            raise LinkLost(f"{self.url}: {exc}") from exc

    def close(self) -> None:
        try:
            self.port.close()
        except (serial.SerialException, OSError):
            pass


def open_transport(url: str, baudrate: int = 115200) -> SerialTransport:
    """A serial port or pyserial URL. (`linux:` ports, a board in this process, are opened by
    `capskin.linuxboard.transport.open_port`, which the daemon gives its sessions.)"""
    return SerialTransport(url, baudrate)
