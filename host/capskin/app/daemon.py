"""The live daemon loop: every board session, the joint source, the pipeline and the outputs.

One thread, non-blocking polls; after each pass it waits in select() on every link (and joint
socket) for at most WAIT_MAX_S (returning at once when more bytes are there), so an idle daemon
costs next to nothing and a frame costs one pass. The timers (unknown records, the model state
file, the status line) run on a pass at most every TIMERS_S, not on every frame's. An input with
no descriptor to wait on (pyserial's loop://, a zenoh or file joint source) makes it poll every
IDLE_SLEEP_S instead.
SIGINT and SIGTERM end the loop (a wakeup fd interrupts the wait at once); the outputs (and so the
MCAP file) are closed in `finally`, so both leave a complete file.
A refused board (protocol version, missing channel) gives exit code 3; when every board is refused
there is nothing left to serve and the run ends at once. Each input's poll is an isolation boundary:
an exception from one board or joint source is counted (`faults`) and the loop goes on; boards that
are not live get "unknown" records on every output (`Pipeline.tick`).
"""

from __future__ import annotations

import logging
import math
import select
import signal
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from capskin.app.status import StatusLine, render
from capskin.config import Config
from capskin.isolation import Faults, safe_text
from capskin.joints.registry import build_joint_source
from capskin.joints.sources import JointInput
from capskin.link.session import BoardSession
from capskin.model.store import MODEL_STATE_METADATA, ModelStore
from capskin.outputs.base import Fanout
from capskin.outputs.registry import OutputOptions, build_outputs
from capskin.pipeline.live import Pipeline
from capskin.record.mcap_writer import Recorder

log = logging.getLogger(__name__)
IDLE_SLEEP_S = 0.002  # the poll interval when some input cannot be waited on
WAIT_MAX_S = 0.02  # the longest wait in select(): timers (reconnect, unknown records, status) run this often
TIMERS_S = WAIT_MAX_S  # a busy loop runs its timers this often (an idle one on every pass)
_ASK = object()  # wait(): find the descriptors itself


@dataclass
class Daemon:
    cfg: Config
    record_path: str = ""
    record_profile: str = "capskin"  # or "ros2": the recording as a ROS 2 bag
    jsonl: bool = False
    status: bool = True
    device_joints: dict[str, Callable[[int], Sequence[float]]] = field(default_factory=dict)  # simulated arm
    stop_after_s: float = 0.0  # 0 = run until signalled
    stop_clock: str = "wall"  # what stop_after_s counts: "wall" time, or "board" time decided (simulated)
    board_notes: dict[str, Callable[[], str]] = field(default_factory=dict)  # board -> status remark
    until: Callable[[], bool] | None = None  # e.g. "the simulated scenario is over"
    sessions: list[BoardSession] = field(default_factory=list)
    view: bool = False  # the live table (outputs.view) instead of the status line
    console: Any = None  # the rich Console the view and the log share (None: its own, on stderr)

    def build(self) -> None:
        cfg = self.cfg
        self.out = Fanout()
        self.recorder: Recorder | None = None
        options = OutputOptions(self.record_path, self.jsonl, self.record_profile)
        for name, sink in build_outputs(cfg, options):
            self.out.add(sink)
            if name == "record":
                self.recorder = sink.recorder
        if self.recorder is not None:
            self.out.metadata("run", run_metadata(cfg))
        self.joints: JointInput | None = None
        self.sources: list[Any] = []
        j = cfg.joints
        if j.source != "none" and j.names:
            self.joints = JointInput(j.names, j.max_age_s, j.mapping)
        if j.source == "sim" and not self.device_joints:
            raise ValueError('joints.source = "sim" needs a simulated board (a board with port "" or "sim")')
        ms = cfg.model_state  # the learnt pose models: restored at each board's hello, saved below
        self.model_store = ModelStore(ms.file, ms.save_interval_s, self._note_restore)
        self.pipeline = Pipeline(
            cfg,
            self.out,
            self.joints,
            device_joints=self.device_joints,
            command=self._command,
            model_store=self.model_store,
        )
        if self.joints is not None and (src := build_joint_source(self.joints, cfg)) is not None:
            self.sources.append(src)
        for b in cfg.boards:
            self.sessions.append(
                BoardSession(b, self.pipeline.on_device, self.pipeline.on_event, opener=_open_port)
            )
        self._by_name = {s.cfg.name: s for s in self.sessions}
        self._timers_due = -math.inf  # monotonic time of the next pass that runs the timers
        self.faults = Faults("daemon")
        self.status_line: Any = StatusLine() if (self.status and cfg.outputs.status) else None
        if self.view:
            from capskin.app.view import LiveView

            self.status_line = LiveView(self.console)

    def run(self) -> int:
        self._stop = False

        def handler(signum, frame):  # noqa: ARG001 - signal signature
            self._stop = True

        old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
        self._wake_r, wake_w = socket.socketpair()
        for sock in (self._wake_r, wake_w):
            sock.setblocking(False)
        old_wakeup = signal.set_wakeup_fd(wake_w.fileno(), warn_on_full_buffer=False)
        start = time.monotonic()
        failed: list[str] = []
        try:
            while not self._stop:
                n = self.step()
                if self.stop_after_s and self._elapsed_s(start) >= self.stop_after_s:
                    break
                if self.until is not None and self.until():
                    break
                if all(s.state == "failed" for s in self.sessions):
                    break
                if self.out.ended:
                    log.debug("stdout closed by its reader: stopping")
                    break
                # after messages too where select() can tell whether more came (it returns at
                # once then): one pass a frame instead of a second one that finds nothing
                fds = self._wait_fds()
                if not self._stop and (n == 0 or fds is not None):
                    self.wait(fds)
        finally:
            signal.set_wakeup_fd(old_wakeup)
            self._wake_r.close()
            wake_w.close()
            for s, h in old.items():
                signal.signal(s, h)
            failed = [s.cfg.name for s in self.sessions if s.state == "failed"]  # before close() resets it
            self.close()
        if failed:
            log.error("refused: %s (see the errors above)", ", ".join(failed))
        return 3 if failed else 0

    def step(self) -> int:
        """One pass of the loop: every input polled, then the timers where due (every idle pass, at
        most every TIMERS_S while messages come); returns the number of messages handled (0: the
        loop sleeps a little)."""
        n = 0
        for src in self.sources:
            n += self._poll(src, type(src).__name__)
        for s in self.sessions:
            n += self._poll(s, s.cfg.name)
        now = time.monotonic()
        if n == 0 or now >= self._timers_due:
            self._timers_due = now + TIMERS_S
            self._timers(now)
        return n

    def _timers(self, now_s: float) -> None:
        """Unknown records, the model state file, board notes, the status line (`now_s` monotonic)."""
        self.pipeline.tick(time.time_ns(), {s.cfg.name: s.state for s in self.sessions})
        self.model_store.maybe_save(now_s)
        for s in self.sessions:
            note = self.board_notes.get(s.cfg.name)
            if note is not None:
                s.status.note = note()
        if self.status_line is not None:
            self.status_line.update(
                [s.status for s in self.sessions], self.pipeline.latest, self.pipeline.joints_stale
            )

    def wait(self, fds: Any = _ASK) -> None:
        """Wait until a link or joint socket is readable, a signal comes, or WAIT_MAX_S passes;
        sleep IDLE_SLEEP_S instead if some input can only be polled (the loop polls those again at
        once after messages). `fds`: this pass's `_wait_fds()`, where the loop has it already."""
        if fds is _ASK:
            fds = self._wait_fds()
        if fds is None:
            time.sleep(IDLE_SLEEP_S)
            return
        try:
            ready, _, _ = select.select([self._wake_r, *fds], [], [], WAIT_MAX_S)
        except (OSError, ValueError):  # a link closed under us: the next poll says so
            time.sleep(IDLE_SLEEP_S)
            return
        if self._wake_r in ready:
            try:
                self._wake_r.recv(64)
            except OSError:
                pass

    def _wait_fds(self) -> list[int] | None:
        """The descriptors to wait on; None when an input has none (so the loop must poll it)."""
        fds: list[int] = []
        for s in self.sessions:
            fd = s.fileno()
            if fd is None:
                return None
            if fd >= 0:
                fds.append(fd)
        for src in self.sources:
            get = getattr(src, "fileno", None)
            if get is None:
                return None
            fds.append(get())
        return fds

    def _poll(self, source: Any, name: str) -> int:
        try:
            return int(source.poll())
        except Exception as exc:  # noqa: BLE001 - one input's failure never ends the run
            self.faults.add(f"{name} poll failed", safe_text(exc))
            return 0

    def _elapsed_s(self, start: float) -> float:
        if self.stop_clock == "board":  # simulated time: a loaded machine makes the run longer, not shorter
            return self.pipeline.decided_span_s()
        return time.monotonic() - start

    def _note_restore(self, board: str, note: dict[str, str]) -> None:
        """A recording says its pose model did not start fresh (replay starts it fresh: it warns)."""
        self.out.metadata(f"{MODEL_STATE_METADATA}{board}", note)

    def _command(self, board: str, cls: type, name: str, **fields: Any) -> int | None:
        """The pipeline's requests (recalibrate, set_motion_mode) go out on that board's link."""
        return self._by_name[board].send(cls, name, **fields)

    def close(self) -> None:
        if self.status_line is not None:  # the final state, also where the line is not redrawn (journald)
            self.status_line.write(
                render([s.status for s in self.sessions], self.pipeline.latest, self.pipeline.joints_stale)
            )
            self.status_line.close()
        for s in self.sessions:
            s.close()
        self.model_store.save()
        for src in self.sources:
            if hasattr(src, "close"):
                src.close()
        self.out.close()
        if self.recorder is not None:
            log.info("recording closed: %s", ", ".join(str(p) for p in self.recorder.parts))


def _open_port(url: str, baudrate: int) -> Any:
    """Board ports: `linux:` runs the board in this process (loaded only then), others are serial."""
    from capskin.linuxboard.transport import open_port

    return open_port(url, baudrate)


def run_metadata(cfg: Config) -> dict[str, str]:
    """Run information for the recording, with the configuration as run so replay needs no other file."""
    from capskin import __version__
    from capskin.config import dumps_config

    return {
        "config_toml": dumps_config(cfg),
        "capskin_version": __version__,
        "config": cfg.source,
        "started_unix_s": f"{time.time():.6f}",
        "boards": " ".join(f"{b.name}={b.port or 'sim'}" for b in cfg.boards),
        "sensors": " ".join(cfg.sensor_names()),
        "joints": f"{cfg.joints.source}:{','.join(cfg.joints.names)}",
    }
