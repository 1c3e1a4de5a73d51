"""A port that gives no hello says why: no bytes, a MicroPython REPL, a traceback, other bytes, or
frames of another protocol version; each with what to do (log) and a short form (status line)."""

from __future__ import annotations

import dataclasses
import logging

from capskin.app.status import render
from capskin.config import default_config
from capskin.link.diagnose import no_hello
from capskin.link.session import BoardSession
from capskin.protocol import encode
from hypothesis import given
from hypothesis import strategies as st
from support.fake_board import FakeBoard

PORT = "/dev/ttyACM0"
BANNER = (
    b"raw REPL; CTRL-B to exit\r\n>\r\nMicroPython v1.27.0 on 2026-01-01; rp2\r\n"
    b'Type "help()" for more\r\n>>> '
)


def test_each_kind_of_silence_is_named_with_what_to_do():
    d = no_hello(b"", PORT, 3.0)
    assert d.short == "no bytes" and "no bytes from /dev/ttyACM0 in 3 s" in d.text
    assert "capskin board status --port /dev/ttyACM0" in d.text
    d = no_hello(BANNER, PORT, 3.0)
    assert d.short == "at the MicroPython REPL"
    assert "capskin board start --port /dev/ttyACM0" in d.text and "capskin flash" in d.text
    tb = b'Traceback (most recent call last):\r\n  File "main.py", line 3\r\n'
    tb += b"ImportError: no module named x\r\n"
    d = no_hello(tb + b">>> ", PORT, 3.0)
    assert d.short == "firmware error" and "ImportError: no module named x" in d.text
    d = no_hello(b"\xff\xfe garbage at 9600 baud", PORT, 3.0)
    assert d.short == "not capskin frames" and "wrong baud rate" in d.text
    d = no_hello(b"\x02\x01\x00", PORT, 3.0, frames=4)
    assert d.short == "no hello" and "4 frame(s)" in d.text


@given(st.binary(max_size=300))
def test_any_bytes_get_a_one_line_diagnosis(data):
    d = no_hello(data, PORT, 1.0)
    assert d.short and d.text and "\n" not in d.text and "\r" not in d.text


class Scripted:
    """A transport that answers every open with the same bytes (a REPL, or nothing at all)."""

    opened = 0

    def __init__(self, answer: bytes) -> None:
        self.answer = answer

    def __call__(self, port: str, baudrate: int) -> Scripted:
        Scripted.opened += 1
        self.pending = self.answer
        return self

    def read_available(self) -> bytes:
        data, self.pending = self.pending, b""
        return data

    def write(self, data: bytes) -> None:
        pass

    def close(self) -> None:
        pass


def _session(opener, clock):
    cfg = default_config()
    b = dataclasses.replace(cfg.boards[0], port=PORT, reconnect_s=1.0, handshake_timeout_s=3.0)
    events = []
    return BoardSession(b, lambda m: None, events.append, opener=opener, clock_ns=clock), events


def _run_for(s, clock_s, seconds):
    """Poll every 10 ms of simulated time."""
    for _ in range(int(seconds * 100)):
        clock_s[0] += 0.01
        s.poll()


def test_a_session_says_once_why_a_silent_port_stays_down(caplog):
    t = [0.0]
    s, _ = _session(Scripted(b""), lambda: int(t[0] * 1e9))
    with caplog.at_level(logging.DEBUG, logger="capskin.link.session"):
        _run_for(s, t, 20.0)  # five handshake attempts
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "no bytes from /dev/ttyACM0 in 3 s" in warnings[0], warnings
    assert s.status.reason == "no bytes"
    assert "board0 DOWN (no bytes)" in render([s.status], {}, None)


def test_a_session_at_the_repl_says_how_to_start_the_firmware(caplog):
    t = [0.0]
    s, _ = _session(Scripted(BANNER), lambda: int(t[0] * 1e9))
    with caplog.at_level(logging.WARNING, logger="capskin.link.session"):
        _run_for(s, t, 4.0)
    assert any("capskin board start --port /dev/ttyACM0" in r.getMessage() for r in caplog.records)
    assert "DOWN (at the MicroPython REPL)" in render([s.status], {}, None)


def test_frames_of_another_version_refuse_the_board_and_say_what_to_do(caplog):
    fb = FakeBoard(major=2)
    try:
        framed = fb._payload(encode(fb.hello()))  # a hello whose envelope says major version 2
    finally:
        fb.close()
    t = [0.0]
    s, events = _session(Scripted(framed), lambda: int(t[0] * 1e9))
    with caplog.at_level(logging.ERROR, logger="capskin.link.session"):
        _run_for(s, t, 1.0)
    assert s.state == "failed" and s.status.reason == "another protocol version"
    text = " ".join(r.getMessage() for r in caplog.records)
    assert "protocol major version 2 not supported" in text and "capskin flash --port /dev/ttyACM0" in text
