"""The virtual board's two byte paths: the pty the host opens, and the framed pipe to bridge.mjs.

The pty is a USB port that never loses REPL output: what the kernel buffer (about 16 KB) cannot
take waits in `PtyPort`'s queue and is written as the host reads. Only the firmware's frame
stream is dropped, and only once `max_pending` bytes wait (a host that stopped reading). The
master runs in packet mode, so a host that flushes its input (pyserial does at open) flushes
the queue too: a newly connected host never receives seconds-old frames.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import selectors
import struct
import subprocess
import termios
import threading
import time
import tty
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

TAIL_BYTES = 8192
MAX_PENDING = 256 * 1024  # ~2.5 s of fast-mode frames, ~25 s at 100 frames/s
TIOCPKT_FLUSHREAD = 0x01  # <linux/tty.h>: the slave flushed its input queue (our output)


class VirtualBoardError(RuntimeError):
    """The virtual board could not start or its bridge died; the message says why."""


class PtyPort:
    """The board's end of a pseudo-terminal; `path` is the end the host opens.

    The slave stays open here too, so the master never sees a hang-up while no host is connected.
    """

    def __init__(self, max_pending: int = MAX_PENDING) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line discipline: a byte pipe like USB CDC
        fcntl.ioctl(self.master, termios.TIOCPKT, struct.pack("i", 1))
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self._slave)
        self.max_pending = max_pending
        self.pending = bytearray()
        self.dropped = 0  # stream bytes lost because nobody read (counted, as a USB board would)
        self.flushed = 0  # bytes discarded because the host flushed its input (at open)
        self.flushes = 0
        self.closed = False

    def write(self, data: bytes, keep: bool) -> None:
        """Queue `data` for the host; `keep` (REPL output) is never dropped, frames may be."""
        if not keep and len(self.pending) + len(data) > self.max_pending:
            self.dropped += len(data)
            return
        self.pending += data
        self.flush()

    def flush(self) -> None:
        """Write as much of the queue as the kernel takes now."""
        while self.pending and not self.closed:
            try:
                n = os.write(self.master, self.pending)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                if exc.errno != errno.EIO:
                    raise
                return
            del self.pending[:n]

    def read(self) -> bytes:
        """Host bytes (packet mode: a status byte first); a flush status empties the queue."""
        try:
            packet = os.read(self.master, 4097)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError:
            return b""
        if not packet:
            return b""
        if packet[0] != 0:  # a control packet, no data
            if packet[0] & TIOCPKT_FLUSHREAD:
                self.flushed += len(self.pending)
                self.flushes += 1
                self.pending.clear()
            return b""
        return packet[1:]

    def close(self) -> None:
        self.closed = True
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


class BridgeLink:
    """The framed pipe to bridge.mjs: serial both ways, ticks with acks, logs.

    One thread (`_pump`) moves every byte: bridge -> pty, pty -> bridge, and the pty queue when
    the kernel has room again. `CAPSKIN_VBOARD_TRACE=file` logs each chunk with a timestamp (frames delivered
    only with `CAPSKIN_VBOARD_TRACE_FRAMES=1`; dropped ones always).
    """

    def __init__(self, proc: subprocess.Popen[bytes], pty: PtyPort, on_log: Callable[[str], None]) -> None:
        self._proc = proc
        self._pty = pty
        self._on_log = on_log
        self._wlock = threading.Lock()
        self._acks: deque[dict[str, Any]] = deque()
        self._ack_cv = threading.Condition()
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._pump, name="vboard-io", daemon=True)
        self._wake_r, self._wake_w = os.pipe()
        self.bytes_out = 0
        self.bytes_in = 0
        self.tail = bytearray()  # the last TAIL_BYTES the board wrote, for error messages
        self.head = bytearray()  # the first TAIL_BYTES (hello, boot faults), for tests and diagnostics
        trace = os.environ.get("CAPSKIN_VBOARD_TRACE")
        self._trace = open(trace, "a", buffering=1) if trace else None  # noqa: SIM115
        self._trace_frames = os.environ.get("CAPSKIN_VBOARD_TRACE_FRAMES") == "1"

    def _t(self, tag: str, data: bytes) -> None:
        if self._trace is not None and (tag != "S<board" or self._trace_frames):
            self._trace.write(f"{time.monotonic():.4f} {tag} {data!r}\n")

    def start(self) -> None:
        self._thread.start()

    def send(self, kind: bytes, payload: bytes) -> None:
        stdin = self._proc.stdin
        assert stdin is not None
        with self._wlock:
            stdin.write(kind + struct.pack("<I", len(payload)) + payload)
            stdin.flush()

    def send_file(self, path: str, data: bytes) -> None:
        raw = path.encode()
        self.send(b"F", struct.pack("<H", len(raw)) + raw + data)

    def tick(self, ticks: Sequence[tuple[int, Sequence[float]]], timeout_s: float) -> dict[str, Any]:
        """One App.step() per (t_us, capacitances) in one message; the ack after the last."""
        n = len(ticks[0][1])
        if any(len(c) != n for _, c in ticks):
            raise VirtualBoardError("the skin source changed its number of electrodes")
        flat = [v for t_us, caps in ticks for v in (float(t_us), *caps)]
        self.send(b"T", struct.pack(f"<HH{len(flat)}d", len(ticks), n, *flat))
        with self._ack_cv:
            if not self._ack_cv.wait_for(lambda: self._acks or self._closed.is_set(), timeout_s):
                raise VirtualBoardError(f"bridge did not answer a tick within {timeout_s} s")
            if not self._acks:
                raise VirtualBoardError("bridge exited: " + self._stderr_tail())
            return self._acks.popleft()

    def pending_bytes(self) -> int:
        return len(self._pty.pending)

    def _stderr_tail(self) -> str:
        err = self._proc.stderr
        if err is None or self._proc.poll() is None:
            return "(still running)"
        return err.read().decode(errors="replace")[-2000:] or f"exit code {self._proc.returncode}"

    def _pump(self) -> None:
        out = self._proc.stdout
        assert out is not None
        pty = self._pty
        sel = selectors.DefaultSelector()
        sel.register(out, selectors.EVENT_READ, "bridge")
        sel.register(self._wake_r, selectors.EVENT_READ, "wake")
        pty_events = selectors.EVENT_READ
        sel.register(pty.master, pty_events, "pty")
        buf = b""
        try:
            while not self._closed.is_set():
                want = selectors.EVENT_READ | (selectors.EVENT_WRITE if pty.pending else 0)
                if want != pty_events:
                    sel.modify(pty.master, want, "pty")
                    pty_events = want
                for key, events in sel.select(timeout=0.2):
                    if key.data == "pty":
                        if events & selectors.EVENT_WRITE:
                            pty.flush()
                        if events & selectors.EVENT_READ:
                            data = pty.read()
                            if data:
                                self._t("host>", data)
                                self.bytes_in += len(data)
                                self.send(b"S", data)
                        continue
                    if key.data == "wake":
                        os.read(self._wake_r, 64)
                        continue
                    chunk = os.read(out.fileno(), 65536)
                    if not chunk:
                        return
                    buf += chunk
                    while len(buf) >= 5:
                        (n,) = struct.unpack_from("<I", buf, 1)
                        if len(buf) < 5 + n:
                            break
                        kind, payload, buf = buf[:1], buf[5 : 5 + n], buf[5 + n :]
                        self._dispatch(kind, payload)
        except (OSError, ValueError) as exc:
            if not self._closed.is_set():
                self._on_log(f"bridge link closed: {exc}")
        finally:
            sel.close()
            with self._ack_cv:
                self._closed.set()
                self._ack_cv.notify_all()

    def _dispatch(self, kind: bytes, payload: bytes) -> None:
        if kind in (b"S", b"R"):  # S: the firmware's stream (may drop), R: REPL output (never)
            self.bytes_out += len(payload)
            self.tail += payload
            del self.tail[:-TAIL_BYTES]
            if len(self.head) < TAIL_BYTES:
                self.head += payload[: TAIL_BYTES - len(self.head)]
            before = self._pty.dropped
            self._pty.write(payload, keep=kind == b"R")
            self._t(kind.decode() + ("<board" if self._pty.dropped == before else "<DROP"), payload)
        elif kind == b"A":
            with self._ack_cv:
                self._acks.append(json.loads(payload))
                self._ack_cv.notify_all()
        elif kind == b"L":
            self._t("log", payload)
            self._on_log(payload.decode(errors="replace"))

    def close(self) -> None:
        if self._proc.stdin is not None and self._proc.poll() is None:
            try:
                self.send(b"Q", b"")
            except (OSError, ValueError):
                pass
        self._closed.set()
        try:
            os.write(self._wake_w, b"x")
        except OSError:
            pass
        self._thread.join(timeout=5)
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        if self._trace is not None:
            self._trace.close()
