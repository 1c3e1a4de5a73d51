"""Outputs: PlotJuggler UDP (json/cbor, top-level timestamp), JSON lines, Foxglove server, status."""

from __future__ import annotations

import base64
import io
import json
import os
import socket
import time

import cbor2
import pytest
from capskin.app.status import BoardStatus, StatusLine, render
from capskin.outputs.base import Fanout
from capskin.outputs.foxglove_ws import FoxgloveSink
from capskin.outputs.progress import ProgressBar
from capskin.outputs.streams import JsonlSink, UdpSink
from capskin.record.schemas import DECISIONS_TOPIC, JOINTS_TOPIC

DECISION = {
    "timestamp": 1765730000.25,
    "t": 1765730000.25,
    "sensors": {
        "s0": {"c": 1.5, "base": 1.0, "proximity": 0.5, "contact": False, "mode": "device", "degraded": False}
    },
}


@pytest.mark.parametrize("encoding", ["json", "cbor"])
def test_udp_datagrams_for_plotjuggler(encoding):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(5)
    try:
        sink = UdpSink("127.0.0.1", rx.getsockname()[1], encoding)
        sink.send(DECISIONS_TOPIC, DECISION, 1, 1)
        sink.send("/capskin/b0/device", b"\x00", 1, 1)  # device bytes are not for plotters
        sink.send(JOINTS_TOPIC, {"timestamp": 1.0}, 1, 1)  # not subscribed by default
        sink.send("/capskin/b0/link", {"timestamp": 2.0, "event": "gap", "detail": "lost 3"}, 1, 1)
        ref = {"timestamp": 3.0, "event": "reference_update", "sensor": "s0", "ch": 0, "old_pf": None}
        sink.send("/capskin/b0/link", {**ref, "new_pf": 20.3, "detail": "s0: - -> 20.300 pF"}, 1, 1)
        decode = json.loads if encoding == "json" else cbor2.loads
        msg = decode(rx.recv(65536))
        assert msg == DECISION and isinstance(msg["timestamp"], float)
        msg = decode(rx.recv(65536))  # the gap event is not sent; the reference update is, as series
        assert msg == {"timestamp": 3.0, "reference_update": {"s0": {"new_pf": 20.3}}}
        rx.settimeout(0.2)
        with pytest.raises(TimeoutError):
            rx.recv(65536)
        sink.close()
    finally:
        rx.close()


def test_udp_without_listener_counts_no_crash():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    sink = UdpSink("127.0.0.1", port)
    for _ in range(5):
        sink.send(DECISIONS_TOPIC, DECISION, 1, 1)
    assert sink.n_sent + sink.n_dropped == 5
    sink.close()


def test_jsonl_and_fanout_survive_a_failing_sink():
    class Broken:
        def send(self, *a):
            raise OSError("disk full")

        def close(self):
            pass

    buf = io.StringIO()
    fan = Fanout([Broken(), JsonlSink(buf)])
    fan.send(DECISIONS_TOPIC, DECISION, 5)
    fan.send(DECISIONS_TOPIC, DECISION, 6)
    assert [json.loads(line) for line in buf.getvalue().splitlines()] == [DECISION, DECISION]
    assert fan.errors == {"Broken": 2}


def _ws_frames(sock: socket.socket, want: int, timeout_s: float = 5.0) -> list[tuple[int, bytes]]:
    """Minimal client-side reader of unmasked server frames."""
    sock.settimeout(timeout_s)
    buf = b""
    out = []
    end = time.monotonic() + timeout_s
    while len(out) < want and time.monotonic() < end:
        buf += sock.recv(65536)
        while len(buf) >= 2:
            op, n = buf[0] & 0x0F, buf[1] & 0x7F
            pos = 2
            if n == 126:
                n, pos = int.from_bytes(buf[2:4], "big"), 4
            elif n == 127:
                n, pos = int.from_bytes(buf[2:10], "big"), 10
            if len(buf) < pos + n:
                break
            out.append((op, buf[pos : pos + n]))
            buf = buf[pos + n :]
    return out


def _ws_connect(port: int) -> socket.socket:
    c = socket.create_connection(("127.0.0.1", port), timeout=5)
    key = base64.b64encode(os.urandom(16)).decode()
    c.sendall(
        (
            f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
            "Upgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
            "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
        ).encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        head += c.recv(1)
    assert head.startswith(b"HTTP/1.1 101")
    return c


def _ws_send_text(sock: socket.socket, text: str) -> None:
    """One masked client text frame (RFC 6455 requires clients to mask)."""
    data, mask = text.encode(), os.urandom(4)
    n = len(data)
    head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + n.to_bytes(2, "big"))
    sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))


def test_foxglove_subscriber_receives_the_decision_messages():
    sink = FoxgloveSink("127.0.0.1", 0)
    try:
        sink.send(DECISIONS_TOPIC, DECISION, 10, 10)  # creates and advertises the channel
        c = _ws_connect(sink.port)
        texts = [json.loads(p) for op, p in _ws_frames(c, 2) if op == 1]
        chans = {ch["topic"]: ch for m in texts if m["op"] == "advertise" for ch in m["channels"]}
        cid = chans[DECISIONS_TOPIC]["id"]
        _ws_send_text(c, json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": cid}]}))
        time.sleep(0.3)  # the server registers the subscription asynchronously
        later = dict(DECISION, t=1765730001.0, timestamp=1765730001.0)
        got = []
        for _ in range(20):  # a log may race the subscription: resend until one arrives
            sink.send(DECISIONS_TOPIC, later, 123_456_789, 123_456_789)
            try:
                got = [p for op, p in _ws_frames(c, 1, timeout_s=0.5) if op == 2 and p[0] == 1]
            except TimeoutError:
                continue
            if got:
                break
        c.close()
        assert got, "no message data frame for the subscription"
        p = got[0]  # opcode 1 message data: subscription id u32, log time u64 (LE), payload
        assert int.from_bytes(p[1:5], "little") == 7
        assert int.from_bytes(p[5:13], "little") == 123_456_789
        assert json.loads(p[13:]) == later
    finally:
        sink.close()


def test_foxglove_server_on_loopback_advertises_schemad_channels():
    sink = FoxgloveSink("127.0.0.1", 0)
    try:
        sink.send(DECISIONS_TOPIC, DECISION, 10, 10)
        sink.send("/capskin/b0/device", b"\xa2\x00\x01\x01\x02", 10, 10)
        c = _ws_connect(sink.port)
        texts = [json.loads(p) for op, p in _ws_frames(c, 2) if op == 1]
        c.close()
        ops = {m["op"] for m in texts}
        assert "serverInfo" in ops and "advertise" in ops
        chans = {ch["topic"]: ch for m in texts if m["op"] == "advertise" for ch in m["channels"]}
        assert chans[DECISIONS_TOPIC]["schemaName"] == "capskin.Decisions"
        assert chans[DECISIONS_TOPIC]["encoding"] == "json"
        assert chans["/capskin/b0/device"]["encoding"] == "cbor"
    finally:
        sink.close()


def test_status_line_and_progress():
    b = BoardStatus("b0", connected=True, frames=0, crc_errors=2, dropped=3)
    sensors = {"s0": {"contact": True, "degraded": False}, "s1": {"proximity": 0.0, "degraded": True}}
    text = render([b], sensors, joints_stale=True)
    assert "b0 up" in text and "drop 3" in text and "crc 2" in text
    assert "s0:CONTACT" in text and "s1:DEGRADED" in text and "joints STALE" in text
    t = [0.0]
    out = io.StringIO()
    line = StatusLine(out, every_s=0.5, clock=lambda: t[0])
    for i in range(40):  # 20 s at 2 updates/s, 100 frames/s
        t[0] = i * 0.5
        b.frames = i * 50
        line.update([b], sensors, False)
    assert b.fps == pytest.approx(100.0)
    assert 1 <= out.getvalue().count("\n") <= 3  # not a tty: one line per 10 s, not per update
    p = io.StringIO()
    prog = ProgressBar(200, "replay x", "bytes", stream=p)
    prog.update(50)
    prog.close(finished=False)  # stopped early: shows where
    assert "25%" in p.getvalue() and "50/200 bytes" in p.getvalue()
    p = io.StringIO()
    prog = ProgressBar(200, "replay x", "bytes", stream=p)
    prog.update(120)
    prog.close()  # the whole input was read
    assert "100%" in p.getvalue() and "200/200 bytes" in p.getvalue()
