"""The pty transport (what the virtual board and many USB-serial drivers look like): a board
process on the master end, the session on the slave path; its end going away is a lost link."""

from __future__ import annotations

import dataclasses
import os
import threading
import time
import tty

from capskin.config import default_config
from capskin.link.session import BoardSession
from capskin.outputs.base import Fanout
from capskin.pipeline.live import Pipeline
from capskin.protocol import Deframer, RequestHello, decode, encode_frame
from support.fake_board import FakeBoard


class PtyBoard:
    """The board side on a pty master: answers request_hello, streams samples every 10 ms."""

    def __init__(self) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        self._slave = slave
        self.gen = FakeBoard(lambda t: (20.0, 22.0 if t > 0.3 else 20.0, 20.0, 20.0))
        self.gen.close()  # frames only; no socket
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        os.set_blocking(self.master, False)
        deframer, k, hello = Deframer(), 0, False
        while not self._stop.is_set():
            try:
                for payload in deframer.feed(os.read(self.master, 4096)):
                    if isinstance(decode(payload), RequestHello):
                        os.write(self.master, encode_frame(self.gen.hello()))
                        hello = True
            except BlockingIOError:
                pass
            except OSError:
                return
            if hello:
                self.gen.seq = k
                os.write(self.master, encode_frame(self.gen.sample(k * 0.01)))
                k += 1
            time.sleep(0.01)

    def unplug(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        os.close(self.master)
        os.close(self._slave)


def test_session_over_a_pty_handshakes_streams_and_notices_the_board_going_away():
    board = PtyBoard()
    cfg = default_config()
    b = dataclasses.replace(cfg.boards[0], port=board.path, reconnect_s=0.05)
    cfg = dataclasses.replace(cfg, boards=(b,))
    got: list[tuple[str, object]] = []

    class Cap:
        def send(self, topic, msg, t, p):
            got.append((topic, msg))

        def close(self):
            pass

    pipe = Pipeline(cfg, Fanout([Cap()]))
    s = BoardSession(b, pipe.on_device, pipe.on_event)
    decisions = lambda: [m for t, m in got if t == "/capskin/decisions"]  # noqa: E731
    end = time.monotonic() + 20
    while len(decisions()) < 60 and time.monotonic() < end:
        s.poll()
        time.sleep(0.002)
    assert s.state == "live" and len(decisions()) >= 60
    assert decisions()[-1]["sensors"]["s1"]["contact"] and not decisions()[-1]["sensors"]["s0"]["contact"]
    board.unplug()
    end = time.monotonic() + 20
    while s.state == "live" and time.monotonic() < end:
        s.poll()
        time.sleep(0.002)
    s.close()
    events = [m["event"] for t, m in got if t == "/capskin/board0/link"]
    assert events[0] == "connected" and "disconnected" in events
