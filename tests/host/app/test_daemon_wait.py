"""The daemon's idle wait: select() on the links (no sleep loop), woken by a frame or at once by
SIGTERM; an input with no descriptor is polled. WAIT_MAX_S is raised to 1000 s, so only the wakeup
fd or the link's bytes can end a wait; a watchdog ends a stuck one so the test fails, not hangs."""

from __future__ import annotations

import dataclasses
import os
import signal
import socket
import threading

import pytest
from capskin.app import daemon as daemon_mod
from capskin.app.daemon import Daemon
from capskin.config import default_config
from capskin.protocol import encode_frame
from support.fake_board import FakeBoard

LIVENESS_S = 60.0  # generous: "it comes", not how fast


@pytest.fixture
def silent_board():
    """A socket:// port that accepts the daemon's connection and says nothing unless told."""
    server = socket.create_server(("127.0.0.1", 0))
    conns: list[socket.socket] = []
    accepted = threading.Event()

    def accept():
        try:
            conn, _ = server.accept()
        except OSError:  # closed at the end of a test that never connected
            return
        conns.append(conn)
        accepted.set()

    threading.Thread(target=accept, daemon=True).start()
    yield f"socket://127.0.0.1:{server.getsockname()[1]}", conns, accepted
    for c in conns:
        c.close()
    server.close()


@pytest.fixture
def daemon_on(monkeypatch):
    sleeps: list[float] = []
    monkeypatch.setattr(daemon_mod, "WAIT_MAX_S", 1000.0)
    monkeypatch.setattr(daemon_mod.time, "sleep", lambda s: sleeps.append(s))

    def make(url: str) -> tuple[Daemon, list[float], threading.Event]:
        cfg = default_config()
        board = dataclasses.replace(cfg.boards[0], port=url, handshake_timeout_s=1000.0)
        d = Daemon(dataclasses.replace(cfg, boards=(board,)), status=False)
        d.build()
        waiting = threading.Event()
        wait = d.wait

        def counted_wait(*fds):
            waiting.set()
            wait(*fds)

        d.wait = counted_wait
        return d, sleeps, waiting

    return make


def _watchdog(conns: list[socket.socket], fired: list[bool]) -> threading.Timer:
    """After LIVENESS_S, wake a stuck wait by sending bytes on the link, and say so."""

    def fire():
        fired.append(True)
        for c in conns:
            c.sendall(b"\x00")

    t = threading.Timer(LIVENESS_S, fire)
    t.daemon = True
    t.start()
    return t


def test_an_idle_daemon_waits_in_select_and_sigterm_ends_the_wait_at_once(silent_board, daemon_on):
    url, conns, accepted = silent_board
    d, sleeps, waiting = daemon_on(url)
    fired: list[bool] = []

    def stop_when_waiting():
        assert accepted.wait(LIVENESS_S) and waiting.wait(LIVENESS_S)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=stop_when_waiting, daemon=True).start()
    dog = _watchdog(conns, fired)
    try:
        assert d.run() == 0
    finally:
        dog.cancel()
    assert not fired, "the wait was not ended by SIGTERM"
    assert daemon_mod.IDLE_SLEEP_S not in sleeps  # every input has a descriptor: no poll loop


def test_a_frame_on_the_link_ends_the_wait(silent_board, daemon_on):
    url, conns, accepted = silent_board
    d, _sleeps, waiting = daemon_on(url)
    fired: list[bool] = []
    live = threading.Event()

    def answer_then_stop():
        assert accepted.wait(LIVENESS_S) and waiting.wait(LIVENESS_S)
        with FakeBoard() as fb:  # only for its hello
            hello = encode_frame(fb.hello())
        for i in range(int(LIVENESS_S * 100)):
            if i % 20 == 0:  # again every 0.2 s: a loaded machine may not look within the 2 s of silence
                conns[0].sendall(hello)
            if d.sessions[0].state == "live":
                live.set()
                break
            threading.Event().wait(0.01)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=answer_then_stop, daemon=True).start()
    dog = _watchdog(conns, fired)
    try:
        d.run()
    finally:
        dog.cancel()
    assert live.is_set() and not fired


def test_an_input_without_a_descriptor_is_polled(silent_board, daemon_on):
    url, _conns, _accepted = silent_board
    d, sleeps, _waiting = daemon_on(url)

    class NoDescriptor:
        def poll(self) -> int:
            return 0

    d.sources.append(NoDescriptor())
    assert d._wait_fds() is None
    d.wait()
    assert sleeps == [daemon_mod.IDLE_SLEEP_S]
