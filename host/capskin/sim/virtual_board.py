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

import json
import shutil
import subprocess
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from capskin.paths import FIRMWARE_DIR
from capskin.sim.js_runtime import JsRuntimeError, js_runtime_dir
from capskin.sim.vboard_link import BridgeLink, PtyPort, VirtualBoardError

__all__ = [
    "ConstantSource",
    "PtyPort",
    "SkinSourceLike",
    "VirtualBoard",
    "VirtualBoardError",
    "firmware_files",
]

BACKPRESSURE_S = 0.25
MAX_LAG_US = 500_000  # real time: further behind than this, the schedule restarts from now
DEFAULT_C_PF = 68.0  # a plausible idle electrode (fdc2214.md: tens of pF)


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


class VirtualBoard:
    """The firmware on MicroPython behind a pty; start/stop or use as a context manager.

    `files` replaces the board's filesystem contents (default: the firmware, so main.py boots);
    `files={}` is a blank board with only the REPL. `fast` runs simulated time as fast as the
    interpreter (and the host reading the port) goes; otherwise it is paced to wall time times
    `speed`. `tick_us` is the simulated time between two `App.step()` calls; `batch_us` of them
    go to the bridge in one message (frames arrive in bursts of that length, 10 ms by default).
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
        history: int = 20_000,  # ticks of the simulated arm kept: 20 s, more than a host lags in fast mode
        batch_us: int = 10_000,
    ) -> None:
        if tick_us <= 0 or speed <= 0 or batch_us <= 0:
            raise ValueError("tick_us, batch_us and speed must be positive")
        self.source: SkinSourceLike = source if source is not None else ConstantSource()
        self.files = dict(firmware_files() if files is None else files)
        self.fast = fast
        self.speed = speed
        self.tick_us = int(tick_us)
        self.batch_us = int(batch_us)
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
        self.behind_s = 0.0  # paced: simulated time the last batch had to catch up (0 = on schedule)
        self.lost_s = 0.0  # paced: simulated time given up at schedule restarts (the machine was too slow)
        self.channels = 0  # the firmware's channel count (0 while no firmware runs)
        self.backpressure_waits = 0
        self.steps = 0  # App.step() calls the firmware ran
        self._reader_gone = False
        self.error: str | None = None
        self.restarts = 0  # restart() calls (the bridge died and was started again)
        self.log: deque[str] = deque(maxlen=200)

    # ---- life cycle ------------------------------------------------------------------------
    def start(self, boot_timeout_s: float = 30.0) -> VirtualBoard:
        node = shutil.which("node")
        if node is None:
            raise VirtualBoardError("node not found: install Node.js 20")
        try:
            js_dir = js_runtime_dir()
        except JsRuntimeError as exc:
            raise VirtualBoardError(str(exc)) from None
        if self._pty is None or self._pty.closed:  # restart() keeps the port the host has open
            self._pty = PtyPort()
        self._proc = subprocess.Popen(
            [node, str(js_dir / "bridge.mjs")],
            cwd=js_dir,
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

    def restart(self, boot_timeout_s: float = 30.0) -> VirtualBoard:
        """Power-cycle: a new firmware process behind the same pty, so the host's open port stays
        valid and sees what an unplugged and replugged board gives (silence, then a hello)."""
        self._stop_bridge()
        self._stop = threading.Event()
        self.error = None
        self.restarts += 1
        return self.start(boot_timeout_s)

    def stop(self) -> None:
        self._stop_bridge()
        if self._pty is not None:
            self._pty.close()
        self.mode = "off"

    def _stop_bridge(self) -> None:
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
                    try:  # closing flushes: a killed bridge's stdin raises BrokenPipeError
                        stream.close()
                    except OSError:
                        pass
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
        """Angles of the simulated arm now, or at device time `t_us` (wrapping at 2**30).

        Ticks are `tick_us` apart, so the entry nearest `t_us` is found by index, not by search:
        the daemon asks once per frame. A time outside the history gives () (no angles: the daemon
        counts it and the joints go stale), never the nearest entry's angles for another pose."""
        with self._lock:
            if not self._angles:
                return ()
            last_t, last = self._angles[-1]
            if t_us is None:
                return last
            back = ((last_t - (t_us & 0x3FFFFFFF) + 2**29) & 0x3FFFFFFF) - 2**29  # µs before the newest
            k = round(back / self.tick_us)
            if not 0 <= k < len(self._angles):
                return ()
            return self._angles[-1 - k][1]

    def output_tail(self) -> bytes:
        """The last bytes the board wrote (tracebacks, banners, frames), for diagnostics."""
        return bytes(self._link.tail) if self._link else b""

    def output_head(self) -> bytes:
        """The first bytes the board wrote since start (the boot's hello and faults)."""
        return bytes(self._link.head) if self._link else b""

    def wait_for_mode(self, mode: str, timeout_s: float = 10.0) -> None:
        """Block until the board is in `mode` ("app" or "repl"); raise VirtualBoardError if not."""
        deadline = time.monotonic() + timeout_s
        while self.mode != mode:
            if self.error or time.monotonic() > deadline:
                raise VirtualBoardError(self.error or f"board not in mode {mode!r} after {timeout_s} s")
            time.sleep(0.01)

    # ---- simulated time --------------------------------------------------------------------
    def _tick_once(self, timeout_s: float = 30.0, count: int = 1) -> None:
        """`count` ticks of `tick_us` in one round trip to the bridge."""
        assert self._link is not None
        batch, angles = [], []
        for i in range(1, count + 1):
            t_us = self.t_us + i * self.tick_us
            sample = self.source.sample(t_us / 1e6)
            batch.append((t_us, [float(c) for c in sample.c_pf]))
            angles.append((t_us & 0x3FFFFFFF, tuple(float(a) for a in sample.angles_rad)))
        with self._lock:  # before the ticks run: their frames may reach the host before the ack
            self._angles.extend(angles)
        ack = self._link.tick(batch, timeout_s)
        with self._lock:
            self.t_us = batch[-1][0]
        self.ticks += count
        self.mode = str(ack.get("mode", "?"))
        self.step_us_total += float(ack.get("step_us", 0.0))
        self.steps += int(ack.get("steps", 0))
        self.channels = int(ack.get("channels", 0))
        n_caps = len(batch[0][1])
        if self.mode == "app" and n_caps > self.channels:
            raise VirtualBoardError(
                f"the skin source has {n_caps} electrodes, the board's configuration {self.channels} "
                "channels: add chips/channels to /capskin_board.json or use a source with fewer"
            )

    def _wait_for_reader(self) -> None:
        """Fast mode runs as fast as the host reads: wait while the pty queue is high and draining.

        A host that reads nothing for BACKPRESSURE_S is treated as gone: ticking resumes and the
        frames it misses are dropped (counted in `dropped_bytes`), as on a USB board."""
        assert self._link is not None
        high = self._pty.max_pending // 4 if self._pty else 0
        pending = self._link.pending_bytes()
        if pending <= high:
            self._reader_gone = False
            return
        since = time.monotonic()
        while not self._reader_gone and pending > high and not self._stop.is_set():
            self._stop.wait(0.002)
            now_pending = self._link.pending_bytes()
            if now_pending < pending:
                pending, since = now_pending, time.monotonic()
                self.backpressure_waits += 1
            elif time.monotonic() - since > BACKPRESSURE_S:
                self._reader_gone = True

    def _run(self) -> None:
        """Tick in batches of `batch_us` of simulated time: one pipe round trip per batch, not per step."""
        per_batch = max(1, self.batch_us // self.tick_us)
        wall0, sim0 = time.monotonic(), self.t_us
        try:
            while not self._stop.is_set():
                count = per_batch
                if self.mode != "app":  # the REPL has no use for ticks: idle, do not burn a core
                    self._stop.wait(0.02)
                    wall0, sim0 = time.monotonic(), self.t_us
                    count = 1
                elif self.fast:
                    self._wait_for_reader()
                else:
                    due_us = (time.monotonic() - wall0) * 1e6 * self.speed - (self.t_us - sim0)
                    if due_us < self.batch_us:  # sleep until a batch is due
                        self._stop.wait((self.batch_us - due_us) / 1e6 / self.speed)
                        due_us = self.batch_us
                    self.behind_s = max(0.0, due_us - self.batch_us) / 1e6
                    if due_us > MAX_LAG_US:  # far behind (a long REPL command): do not race to catch up
                        self.lag_events += 1
                        self.lost_s += (due_us - self.batch_us) / 1e6
                        wall0, sim0 = time.monotonic(), self.t_us
                        due_us = self.batch_us
                    count = max(1, int(due_us // self.tick_us))
                if not self._stop.is_set():
                    self._tick_once(count=count)
        except Exception as exc:  # the bridge died or hung: say so, stop ticking
            if not self._stop.is_set():
                self.error = f"virtual board stopped: {exc}"
                self.log.append(self.error)
