"""Unknown is shown as unknown: the status word, and the UDP output's socket is bound to the
interface that reaches the configured host, never 0.0.0.0."""

from __future__ import annotations

import socket

from capskin.app.status import BoardStatus, render, sensor_state
from capskin.outputs.streams import UdpSink


def test_unknown_records_read_unknown_never_clear():
    unknown = {
        "c": None,
        "base": None,
        "proximity": None,
        "contact": None,
        "mode": "unknown",
        "degraded": True,
    }
    assert sensor_state(unknown) == "UNKNOWN"
    assert sensor_state({"proximity": 0.0, "contact": False, "mode": "device", "degraded": False}) == "clear"
    text = render([BoardStatus("b0", connected=False)], {"s0": unknown, "s1": unknown}, None)
    assert "b0 DOWN" in text and "s0:UNKNOWN s1:UNKNOWN" in text and "clear" not in text


def test_udp_output_sends_from_the_configured_interface():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    sink = UdpSink("127.0.0.1", rx.getsockname()[1])
    try:
        assert sink.sock.getsockname()[0] == "127.0.0.1"
        sink.send("/capskin/decisions", {"timestamp": 1.0, "sensors": {}}, 1, 1)
        rx.settimeout(30)
        data, sender = rx.recvfrom(65536)
        assert sender == sink.sock.getsockname() and b'"timestamp":1.0' in data
    finally:
        sink.close()
        rx.close()
