"""A board without hardware: the real firmware on MicroPython (Node + wasm) behind a pty.

`VirtualBoard` starts `tools/js/bridge.mjs`, puts the firmware files in the board's
filesystem, and serves the board's serial stream on a pseudo-terminal, so `capskin run`,
`serial.serial_for_url(board.port)` and `mpremote connect <port>` treat it as a USB board. A
skin source (`sample(t_s) -> c_pf, angles_rad`) drives the simulated FDC2214 every tick; its
joint angles are the simulated arm's, available to the host via `joint_angles_rad()`.

    with VirtualBoard(source, fast=True) as board:
        ser = serial.serial_for_url(board.port, timeout=1)
"""

from __future__ import annotations

import errno
import json
import os
import selectors
import shutil
import struct
import subprocess
import threading
import time
import tty
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from capskin.paths import FIRMWARE_DIR, REPO_ROOT

JS_DIR = REPO_ROOT / "tools" / "js"
BRIDGE = JS_DIR / "bridge.mjs"
RUNTIME_PKG = JS_DIR / "node_modules" / "@micropython" / "micropython-webassembly-pyscript"
TAIL_BYTES = 8192
DEFAULT_C_PF = 68.0  # a plausible idle electrode (fdc2214.md: tens of pF)


class VirtualBoardError(RuntimeError):
    """The virtual board could not start or its bridge died; the message says why."""


class SkinSampleLike(Protocol):
    c_pf: Any
    angles_rad: Any


class SkinSourceLike(Protocol):
    def sample(self, t_s: float) -> SkinSampleLike: ...


@dataclass(frozen=True)
class ConstantSample:
    c_pf: tuple[float, ...]
    angles_rad: tuple[float, ...]


class ConstantSource:
    """Fixed capacitances and angles: a board at rest with nobody near (the default source)."""

    def __init__(self, c_pf: Sequence[float] = (DEFAULT_C_PF,) * 4, angles_rad: Sequence[float] = ()) -> None:
        self.c_pf = tuple(float(c) for c in c_pf)
        self.angles_rad = tuple(float(a) for a in angles_rad)

    def sample(self, t_s: float) -> ConstantSample:
        return ConstantSample(self.c_pf, self.angles_rad)


def firmware_files(firmware_dir: Path = FIRMWARE_DIR) -> dict[str, bytes]:
    """The firmware's .py files at the filesystem root, as a flashed board has them."""
    return {
        "/" + p.relative_to(firmware_dir).as_posix(): p.read_bytes()
        for p in sorted(firmware_dir.rglob("*.py"))
    }


class PtyPort:
    """The board's end of a pseudo-terminal; `path` is the end the host opens.

    The slave stays open here too, so the master never sees a hang-up while no host is connected.
    Output nobody reads is dropped once the kernel buffer is full (counted in `dropped`).
    """

    def __init__(self) -> None:
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line discipline: a byte pipe like USB CDC
        os.set_blocking(self.master, False)
        self.path = os.ttyname(self._slave)
        self.dropped = 0

    def write(self, data: bytes) -> None:
        try:
            n = os.write(self.master, data)
        except BlockingIOError:
            n = 0
        except OSError as exc:
            if exc.errno != errno.EIO:
                raise
            n = 0
        self.dropped += len(data) - n

    def close(self) -> None:
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


class BridgeLink:
    """The framed pipe to bridge.mjs: serial both ways, ticks with acks, logs."""

    def __init__(self, proc: subprocess.Popen[bytes], pty: PtyPort, on_log: Any) -> None:
        self._proc = proc
        self._pty = pty
        self._on_log = on_log
        self._wlock = threading.Lock()
        self._acks: deque[dict[str, Any]] = deque()
        self._ack_cv = threading.Condition()
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._pump, name="vboard-io", daemon=True)
        self.bytes_out = 0
        self.bytes_in = 0
        self.tail = bytearray()  # the last TAIL_BYTES the board wrote, for error messages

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

    def tick(self, t_us: int, caps: Sequence[float], timeout_s: float) -> dict[str, Any]:
        self.send(b"T", struct.pack(f"<d{len(caps)}d", float(t_us), *caps))
        with self._ack_cv:
            if not self._ack_cv.wait_for(lambda: self._acks or self._closed.is_set(), timeout_s):
                raise VirtualBoardError(f"bridge did not answer a tick within {timeout_s} s")
            if not self._acks:
                raise VirtualBoardError("bridge exited: " + self._stderr_tail())
            return self._acks.popleft()

    def _stderr_tail(self) -> str:
        err = self._proc.stderr
        if err is None or self._proc.poll() is None:
            return "(still running)"
        return err.read().decode(errors="replace")[-2000:] or f"exit code {self._proc.returncode}"

    def _pump(self) -> None:
        out = self._proc.stdout
        assert out is not None
        sel = selectors.DefaultSelector()
        sel.register(out, selectors.EVENT_READ, "bridge")
        sel.register(self._pty.master, selectors.EVENT_READ, "pty")
        buf = b""
        try:
            while not self._closed.is_set():
                for key, _ in sel.select(timeout=0.2):
                    if key.data == "pty":
                        try:
                            data = os.read(self._pty.master, 4096)
                        except (BlockingIOError, InterruptedError):
                            continue
                        except OSError:
                            data = b""
                        if data:
                            self.bytes_in += len(data)
                            self.send(b"S", data)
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
            self._on_log(f"bridge link closed: {exc}")
        finally:
            sel.close()
            with self._ack_cv:
                self._closed.set()
                self._ack_cv.notify_all()

    def _dispatch(self, kind: bytes, payload: bytes) -> None:
        if kind == b"S":
            self.bytes_out += len(payload)
            self.tail += payload
            del self.tail[:-TAIL_BYTES]
            self._pty.write(payload)
        elif kind == b"A":
            with self._ack_cv:
                self._acks.append(json.loads(payload))
                self._ack_cv.notify_all()
        elif kind == b"L":
            self._on_log(payload.decode(errors="replace"))

    def close(self) -> None:
        if self._proc.stdin is not None and self._proc.poll() is None:
            try:
                self.send(b"Q", b"")
            except (OSError, ValueError):
                pass
        self._closed.set()
        self._thread.join(timeout=2)


class VirtualBoard:
    """The firmware on MicroPython behind a pty; start/stop or use as a context manager.

    `files` replaces the board's filesystem contents (default: the firmware, so main.py boots);
    `files={}` is a blank board with only the REPL. `fast` runs simulated time as fast as the
    interpreter goes; otherwise it is paced to wall time times `speed`. `tick_us` is the
    simulated time between two `App.step()` calls.
    """

    def __init__(
        self,
        source: SkinSourceLike | None = None,
        *,
        files: Mapping[str, bytes] | None = None,
        fast: bool = False,
        speed: float = 1.0,
        tick_us: int = 1000,
        heapsize: int = 2 * 1024 * 1024,
        history: int = 4096,
    ) -> None:
        if tick_us <= 0 or speed <= 0:
            raise ValueError("tick_us and speed must be positive")
        self.source: SkinSourceLike = source if source is not None else ConstantSource()
        self.files = dict(firmware_files() if files is None else files)
        self.fast = fast
        self.speed = speed
        self.tick_us = int(tick_us)
        self.heapsize = heapsize
        self._proc: subprocess.Popen[bytes] | None = None
        self._link: BridgeLink | None = None
        self._pty: PtyPort | None = None
        self._ticker: threading.Thread | None = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._angles: deque[tuple[int, tuple[float, ...]]] = deque(maxlen=history)
        self.t_us = 0
        self.ticks = 0
        self.mode = "off"
        self.step_us_total = 0.0
        self.lag_events = 0
        self.error: str | None = None
        self.log: deque[str] = deque(maxlen=200)

    # ---- life cycle ------------------------------------------------------------------------
    def start(self, boot_timeout_s: float = 30.0) -> VirtualBoard:
        node = shutil.which("node")
        if node is None:
            raise VirtualBoardError("node not found: install Node.js 20")
        if not RUNTIME_PKG.is_dir():
            raise VirtualBoardError(f"MicroPython runtime missing at {RUNTIME_PKG}: run ./tools/setup-env")
        self._pty = PtyPort()
        self._proc = subprocess.Popen(
            [node, str(BRIDGE)],
            cwd=JS_DIR,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        self._link = BridgeLink(self._proc, self._pty, on_log=self.log.append)
        self._link.start()
        for path, data in self.files.items():
            self._link.send_file(path, data)
        self._link.send(b"B", json.dumps({"heapsize": self.heapsize}).encode())
        # The first tick's ack comes after the boot finished: that is "started".
        self._tick_once(boot_timeout_s)
        self._ticker = threading.Thread(target=self._run, name="vboard-ticker", daemon=True)
        self._ticker.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join(timeout=5)
        if self._link is not None:
            self._link.close()
        if self._proc is not None:
            if self._proc.poll() is None:
                self._proc.kill()
            self._proc.wait(timeout=5)
            for stream in (self._proc.stdin, self._proc.stdout, self._proc.stderr):
                if stream is not None:
                    stream.close()
        if self._pty is not None:
            self._pty.close()
        self.mode = "off"

    def __enter__(self) -> VirtualBoard:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---- what the host sees ----------------------------------------------------------------
    @property
    def port(self) -> str:
        """The pty path: give it to `serial_for_url`, `capskin run --port`, `mpremote connect`."""
        if self._pty is None:
            raise VirtualBoardError("virtual board not started")
        return self._pty.path

    @property
    def dropped_bytes(self) -> int:
        """Board output lost because nobody read the port (as a USB board drops it)."""
        return self._pty.dropped if self._pty else 0

    def joint_angles_rad(self, t_us: int | None = None) -> tuple[float, ...]:
        """Angles of the simulated arm now, or at device time `t_us` (wrapping at 2**30)."""
        with self._lock:
            if not self._angles:
                return ()
            if t_us is None:
                return self._angles[-1][1]
            want = t_us & 0x3FFFFFFF
            best = min(self._angles, key=lambda e: abs(((e[0] - want + 2**29) & 0x3FFFFFFF) - 2**29))
            return best[1]

    def output_tail(self) -> bytes:
        """The last bytes the board wrote (tracebacks, banners, frames), for diagnostics."""
        return bytes(self._link.tail) if self._link else b""

    def wait_for_mode(self, mode: str, timeout_s: float = 10.0) -> None:
        """Block until the board is in `mode` ("app" or "repl"); raise VirtualBoardError if not."""
        deadline = time.monotonic() + timeout_s
        while self.mode != mode:
            if self.error or time.monotonic() > deadline:
                raise VirtualBoardError(self.error or f"board not in mode {mode!r} after {timeout_s} s")
            time.sleep(0.01)

    # ---- simulated time --------------------------------------------------------------------
    def _tick_once(self, timeout_s: float = 30.0) -> None:
        assert self._link is not None
        t_us = self.t_us + self.tick_us
        sample = self.source.sample(t_us / 1e6)
        caps = [float(c) for c in sample.c_pf]
        ack = self._link.tick(t_us, caps, timeout_s)
        with self._lock:
            self._angles.append((t_us & 0x3FFFFFFF, tuple(float(a) for a in sample.angles_rad)))
        self.t_us = t_us
        self.ticks += 1
        self.mode = str(ack.get("mode", "?"))
        self.step_us_total += float(ack.get("step_us", 0.0))

    def _run(self) -> None:
        wall0 = time.monotonic()
        sim0 = self.t_us
        try:
            while not self._stop.is_set():
                if self.mode != "app":  # the REPL has no use for ticks: idle, do not burn a core
                    self._stop.wait(0.02)
                    wall0, sim0 = time.monotonic(), self.t_us
                elif not self.fast:
                    due = wall0 + (self.t_us + self.tick_us - sim0) / 1e6 / self.speed
                    delay = due - time.monotonic()
                    if delay > 0:
                        self._stop.wait(delay)
                    elif delay < -0.5:  # far behind (a long REPL command): do not race to catch up
                        self.lag_events += 1
                        wall0, sim0 = time.monotonic(), self.t_us
                self._tick_once()
        except Exception as exc:  # the bridge died or hung: say so, stop ticking
            if not self._stop.is_set():
                self.error = f"virtual board stopped: {exc}"
                self.log.append(self.error)
