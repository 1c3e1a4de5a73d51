"""The Linux board's serial side: what USB CDC is on a microcontroller, for the firmware's App.

The App needs `write(buf)` and a non-blocking `readinto(buf) -> int | None`. Three sides:
`PtySerial` (a pseudo-terminal the host opens like /dev/ttyACM0, optionally symlinked to a fixed
name), `TcpSerial` (a listener, 127.0.0.1 by default, one host at a time: a new connection
replaces the old one, as re-plugging a cable does; `socket://` URL for `capskin run --port`) and
`SocketSerial` (one connected socket: the daemon's in-process board). Frames a host does not
read are queued up to `max_pending` bytes, then dropped and counted, as a USB board drops them;
nothing blocks the sample loop. `fds()` is what the loop waits on besides its deadline.
"""

from __future__ import annotations

import contextlib
import os
import socket
from pathlib import Path

from capskin.sim.vboard_link import MAX_PENDING, PtyPort


class SocketSerial:
    """One connected, non-blocking socket as the board's serial port."""

    def __init__(self, sock: socket.socket, max_pending: int = MAX_PENDING) -> None:
        sock.setblocking(False)
        self.sock: socket.socket | None = sock
        self.max_pending = max_pending
        self.pending = bytearray()
        self.dropped = 0  # frame bytes lost because the host did not read them
        self.rx_bytes = 0

    @property
    def connected(self) -> bool:
        return self.sock is not None

    @property
    def backlog(self) -> int:
        return len(self.pending)

    def write(self, buf: bytes | bytearray | memoryview) -> None:
        if self.sock is None or len(self.pending) + len(buf) > self.max_pending:
            self.dropped += len(buf)
            return
        self.pending += buf
        self.flush()

    def flush(self) -> None:
        while self.pending and self.sock is not None:
            try:
                n = self.sock.send(self.pending)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self._hang_up()
                return
            del self.pending[:n]

    def readinto(self, buf: bytearray | memoryview) -> int | None:
        self.flush()
        if self.sock is None:
            return None
        try:
            n = self.sock.recv_into(buf)
        except (BlockingIOError, InterruptedError):
            return None
        except OSError:
            n = 0
        if n == 0:  # the host closed its end
            self._hang_up()
            return None
        self.rx_bytes += n
        return n

    def fds(self) -> tuple[list[int], list[int]]:
        if self.sock is None:
            return [], []
        fd = self.sock.fileno()
        return [fd], [fd] if self.pending else []

    def _hang_up(self) -> None:
        if self.sock is not None:
            self.dropped += len(self.pending)
            self.pending.clear()
            with contextlib.suppress(OSError):
                self.sock.close()
            self.sock = None

    def close(self) -> None:
        self._hang_up()


class TcpSerial:
    """A TCP listener; the latest connection is the host. `url` is for `capskin run --port`."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, max_pending: int = MAX_PENDING) -> None:
        self.listener = socket.create_server((host, port))
        self.listener.setblocking(False)
        self.max_pending = max_pending
        self.client: SocketSerial | None = None
        self.connections = 0
        self.dropped = 0  # bytes written while no host was connected, or that a host did not read
        bound = self.listener.getsockname()
        self.url = f"socket://{bound[0]}:{bound[1]}"

    @property
    def connected(self) -> bool:
        return self.client is not None and self.client.connected

    @property
    def backlog(self) -> int:
        return self.client.backlog if self.client is not None else 0

    def _accept(self) -> None:
        while True:
            try:
                sock, _ = self.listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if self.client is not None:
                self.dropped += self.client.dropped
                self.client.close()
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.client = SocketSerial(sock, self.max_pending)
            self.connections += 1

    def write(self, buf: bytes | bytearray | memoryview) -> None:
        if self.client is None or not self.client.connected:
            self.dropped += len(buf)
            return
        self.client.write(buf)

    def readinto(self, buf: bytearray | memoryview) -> int | None:
        self._accept()
        return self.client.readinto(buf) if self.client is not None else None

    def fds(self) -> tuple[list[int], list[int]]:
        r, w = self.client.fds() if self.client is not None else ([], [])
        return [self.listener.fileno(), *r], w

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        with contextlib.suppress(OSError):
            self.listener.close()


class PtySerial:
    """A pseudo-terminal (the virtual board's PtyPort): `path` for the host, `link` a fixed name."""

    def __init__(self, link: str | None = None, max_pending: int = MAX_PENDING) -> None:
        self.pty = PtyPort(max_pending=max_pending)
        self.path = self.pty.path
        self.link: Path | None = None
        self._rx = bytearray()
        self.rx_bytes = 0
        if link:
            self.link = Path(link)
            if self.link.is_symlink() or not self.link.exists():
                with contextlib.suppress(FileNotFoundError):
                    self.link.unlink()
                os.symlink(self.path, self.link)
            else:
                self.pty.close()
                raise FileExistsError(f"{self.link} exists and is not a symlink: not replacing it")

    @property
    def connected(self) -> bool:
        return self.rx_bytes > 0  # a pty cannot tell an open from no host; a host that spoke is one

    @property
    def backlog(self) -> int:
        return len(self.pty.pending)

    @property
    def dropped(self) -> int:
        return self.pty.dropped

    def write(self, buf: bytes | bytearray | memoryview) -> None:
        self.pty.write(bytes(buf), keep=False)

    def readinto(self, buf: bytearray | memoryview) -> int | None:
        self.pty.flush()
        if not self._rx:
            data = self.pty.read()
            if not data:
                return None
            self._rx += data
            self.rx_bytes += len(data)
        n = min(len(buf), len(self._rx))
        buf[:n] = self._rx[:n]
        del self._rx[:n]
        return n

    def fds(self) -> tuple[list[int], list[int]]:
        return [self.pty.master], [self.pty.master] if self.pty.pending else []

    def close(self) -> None:
        if self.link is not None:
            with contextlib.suppress(OSError):
                if self.link.is_symlink() and os.readlink(self.link) == self.path:
                    self.link.unlink()
        self.pty.close()
