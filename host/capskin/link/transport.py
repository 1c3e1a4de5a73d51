"""Byte transports to a board: anything `serial.serial_for_url` opens (/dev/tty*, pty, socket://, loop://).

The session only needs `read_available() -> bytes` (never blocks), `write(bytes)` and `close()`;
an unplugged board shows up as `LinkLost` from either, whatever the transport. `fileno()` gives
the descriptor the daemon waits on in select() (None: the transport has none, so it is polled).
The daemon has already waited in select(), so a socket:// or POSIX tty port is read with one
recv()/read() on its non-blocking descriptor, not pyserial's select() then read; its errors are
pyserial's, word for word (they reach the recording as the link event's detail).
"""

from __future__ import annotations

import errno
import os
import socket
from collections.abc import Callable
from typing import Any

import serial
from serial.urlhandler import protocol_socket

try:
    from serial import serialposix
except ImportError:  # not a POSIX system: pyserial's read everywhere
    serialposix = None  # type: ignore[assignment]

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


# errors pyserial's read passes over (no data yet, a signal): the others end the link
_RETRY = (errno.EAGAIN, errno.EALREADY, errno.EWOULDBLOCK, errno.EINPROGRESS, errno.EINTR)


def direct_reader(port: Any) -> Callable[[int], bytes] | None:
    """`read(limit)` straight from the port's non-blocking descriptor (one syscall) with pyserial's
    outcome (b"" when nothing is there, SerialException with its text when the link is gone), for
    socket:// and plain POSIX serial ports; None for any other (pyserial's own read then)."""
    sock = getattr(port, "_socket", None)
    if type(port) is protocol_socket.Serial and isinstance(sock, socket.socket) and not sock.getblocking():
        return _reader(sock.recv, _socket_closed)
    fd = getattr(port, "fd", None)
    if serialposix is not None and type(port) is serialposix.Serial and isinstance(fd, int):
        if not os.get_blocking(fd):
            # pyserial's tty has VMIN = 0: 0 bytes is "nothing yet" or a hang-up, which only its
            # select() tells apart, so an empty read asks pyserial's read
            return _reader(lambda n: os.read(fd, n), port.read)
    return None


def _socket_closed(limit: int) -> bytes:  # noqa: ARG001 - a reader's signature
    # pyserial raises "socket disconnected" inside its own try, which words it again
    raise serial.SerialException("read failed: socket disconnected")


def _reader(recv: Callable[[int], bytes], empty: Callable[[int], bytes]) -> Callable[[int], bytes]:
    def read(limit: int) -> bytes:
        try:
            data = recv(limit)
        except OSError as e:
            if e.errno in _RETRY:
                return b""
            raise serial.SerialException(f"read failed: {e}") from e
        return data or empty(limit)

    return read


class SerialTransport:
    def __init__(self, url: str, baudrate: int = 115200) -> None:
        try:
            self.port = serial.serial_for_url(url, baudrate=baudrate, timeout=0, write_timeout=1.0)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkLost(f"cannot open {url}: {exc}") from exc
        self.url = url
        self._read = direct_reader(self.port) or self.port.read  # timeout=0: whatever is there now
        self._fd = self._port_fileno()  # fixed while the port is open (asked once a loop pass)

    def read_available(self, limit: int = 65536) -> bytes:
        try:
            data = self._read(limit)
        except (serial.SerialException, OSError) as exc:
            raise LinkLost(f"{self.url}: {exc}") from exc
        return data if type(data) is bytes else bytes(data)

    def fileno(self) -> int | None:
        return self._fd

    def _port_fileno(self) -> int | None:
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
