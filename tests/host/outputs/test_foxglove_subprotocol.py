"""Which WebSocket subprotocol the Foxglove server accepts, tested with a raw HTTP upgrade.

The foxglove-sdk server speaks `foxglove.sdk.v1`; a client offering only the older name
`foxglove.websocket.v1` is refused (HTTP 400), and the log says why in one line.
"""

from __future__ import annotations

import base64
import logging
import os
import socket
import time

import pytest
from capskin.outputs.foxglove_ws import FoxgloveSink, RefusedClientLog


def _upgrade(port: int, subprotocol: str) -> bytes:
    """The server's answer to a WebSocket upgrade request offering `subprotocol`."""
    key = base64.b64encode(os.urandom(16)).decode()
    request = (
        "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
        f"Sec-WebSocket-Protocol: {subprotocol}\r\n\r\n"
    )
    with socket.create_connection(("127.0.0.1", port), timeout=10) as c:
        c.sendall(request.encode())
        answer = b""
        while b"\r\n\r\n" not in answer:
            chunk = c.recv(4096)
            if not chunk:
                break
            answer += chunk
    return answer


@pytest.fixture
def server():
    sink = FoxgloveSink(port=0)
    yield sink
    sink.close()


def test_the_sdk_subprotocol_is_accepted(server):
    answer = _upgrade(server.port, "foxglove.sdk.v1")
    assert answer.startswith(b"HTTP/1.1 101"), answer
    assert b"sec-websocket-protocol: foxglove.sdk.v1" in answer.lower()


def test_the_old_subprotocol_is_refused_and_the_log_says_why(server, caplog):
    with caplog.at_level(logging.INFO):
        answer = _upgrade(server.port, "foxglove.websocket.v1")
        assert answer.startswith(b"HTTP/1.1 400"), answer
        end = time.monotonic() + 20  # the SDK logs from its own thread
        while time.monotonic() < end and not any("refused" in r.getMessage() for r in caplog.records):
            time.sleep(0.05)
    refused = [r for r in caplog.records if "refused WebSocket client" in r.getMessage()]
    assert len(refused) == 1, [r.getMessage() for r in caplog.records]
    text = refused[0].getMessage()
    assert "foxglove.sdk.v1" in text and "foxglove.websocket.v1" in text and "HTTP 400" in text
    assert refused[0].levelno == logging.WARNING
    assert not any(r.getMessage().endswith("handshake failed") for r in caplog.records)


def test_other_sdk_log_lines_pass_unchanged():
    rec = logging.LogRecord(
        "foxglove.websocket.server", logging.INFO, "", 0, "Registered client %s", ("x",), None
    )
    assert RefusedClientLog().filter(rec) and rec.getMessage() == "Registered client x"
