"""The Linux board inside the daemon: `[[boards]] port = "linux:/dev/i2c-1"` (or `linux:FILE.json`).

When host and chip share the board, the daemon runs the firmware's App itself, in a thread of
its own on the real clock (runner.LinuxBoard), and talks to it over a socket pair: the session
reads the same frames, the pipeline makes the same decisions, recordings are the same bytes as
from a USB board. A bus that cannot be opened is `LinkLost` with the reason (EACCES names the
`i2c` group), so the session retries it every `reconnect_s` like an unplugged board.

    linux:/dev/i2c-1              the firmware's default board file on that bus (one chip, 0x2a)
    linux:/etc/capskin/board.json a board file (its buses "kind": "smbus2")
"""

from __future__ import annotations

import socket
import threading
from typing import Any

from capskin.link.transport import LinkLost, SerialTransport, open_transport
from capskin.linuxboard import buses as buses_module
from capskin.linuxboard.board_file import board_file_for
from capskin.linuxboard.buses import BusError, Opener, open_buses
from capskin.linuxboard.runner import LinuxBoard
from capskin.linuxboard.serial_side import SocketSerial

SCHEME = "linux:"


class LinuxBoardTransport:
    """The session's transport to an in-process Linux board (read_available, write, close)."""

    def __init__(self, url: str, baudrate: int = 0, opener: Opener | None = None) -> None:
        spec = url[len(SCHEME) :] if url.startswith(SCHEME) else url
        try:
            config = board_file_for(spec)
            fw_cfg, _ = _validated(config)
            buses = open_buses(fw_cfg, opener or buses_module.smbus2_opener)
        except (ValueError, BusError) as exc:
            raise LinkLost(str(exc)) from exc
        self.url = url
        self._host, board_end = socket.socketpair()
        self._host.setblocking(False)
        self.board = LinuxBoard(config, buses, SocketSerial(board_end))
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"linux-board {spec}", daemon=True)
        self.error: str | None = None
        self._thread.start()

    def _run(self) -> None:
        try:
            self.board.run(self._stop)
        except Exception as exc:  # noqa: BLE001 - the session sees the link go, the log says why
            self.error = f"{type(exc).__name__}: {exc}"
        finally:
            self.board.serial.close()

    def read_available(self, limit: int = 65536) -> bytes:
        try:
            data = self._host.recv(limit)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as exc:
            raise LinkLost(f"{self.url}: {exc}") from exc
        if not data:
            raise LinkLost(f"{self.url}: board loop ended" + (f": {self.error}" if self.error else ""))
        return data

    def fileno(self) -> int:
        return self._host.fileno()  # the host end of the socketpair: the daemon waits on it

    def write(self, data: bytes) -> None:
        try:
            self._host.sendall(data)
        except OSError as exc:
            raise LinkLost(f"{self.url}: {exc}") from exc

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.board.close()
        try:
            self._host.close()
        except OSError:
            pass


def _validated(config: dict[str, Any]) -> tuple[dict[str, Any], list[str]]:
    from capskin.linuxboard.firmware import firmware

    return firmware().board_config.validate(config)


def open_port(url: str, baudrate: int = 115200) -> LinuxBoardTransport | SerialTransport:
    """A transport for a board port: `linux:...` runs the board in this process, anything else is
    a serial port or pyserial URL (`capskin.link.transport.open_transport`)."""
    if url.startswith(SCHEME):
        return LinuxBoardTransport(url, baudrate)
    return open_transport(url, baudrate)
