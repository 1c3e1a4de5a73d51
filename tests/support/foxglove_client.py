"""A minimal Foxglove WebSocket client (subprotocol foxglove.sdk.v1) over a plain socket, for tests.

Enough of RFC 6455 and the Foxglove protocol to hear what a viewer hears: the server's `advertise`
(topic, encoding, schema) and the `messageData` binary frames (opcode 1: subscription id u32,
log time u64, payload) of a subscribed channel. No dependency beyond the standard library.
"""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
from typing import Any

MESSAGE_DATA = 1  # Foxglove binary opcode


class FoxgloveClient:
    def __init__(self, port: int, timeout_s: float = 30.0) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(1)
            if not chunk:
                raise ConnectionError("server closed during the upgrade")
            head += chunk
        if not head.startswith(b"HTTP/1.1 101"):
            raise ConnectionError(f"upgrade refused: {head[:80]!r}")
        self.channels: dict[int, dict[str, Any]] = {}  # advertised channel id -> its advertisement
        self.subscriptions: dict[int, int] = {}  # subscription id -> channel id

    def _exact(self, n: int) -> bytes:
        data = b""
        while len(data) < n:
            chunk = self.sock.recv(n - len(data))
            if not chunk:
                raise ConnectionError("server closed the connection")
            data += chunk
        return data

    def _frame(self) -> tuple[int, bytes]:
        b0, b1 = self._exact(2)
        n = b1 & 0x7F
        if n == 126:
            (n,) = struct.unpack(">H", self._exact(2))
        elif n == 127:
            (n,) = struct.unpack(">Q", self._exact(8))
        mask = self._exact(4) if b1 & 0x80 else b""
        data = self._exact(n)
        if mask:
            data = bytes(c ^ mask[i % 4] for i, c in enumerate(data))
        return b0 & 0x0F, data

    def _send_text(self, obj: dict[str, Any]) -> None:
        data = json.dumps(obj).encode()
        mask = os.urandom(4)
        head = bytes([0x81])
        if len(data) < 126:
            head += bytes([0x80 | len(data)])
        else:
            head += bytes([0x80 | 126]) + struct.pack(">H", len(data))
        self.sock.sendall(head + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(data)))

    def next_message(self, topic: str) -> tuple[dict[str, Any], bytes]:
        """The next message on `topic` (subscribing when it is advertised): (advertisement, payload)."""
        while True:
            opcode, data = self._frame()
            if opcode == 0x1:  # text: JSON control messages
                msg = json.loads(data)
                if msg.get("op") == "advertise":
                    for ch in msg["channels"]:
                        self.channels[ch["id"]] = ch
                        if ch["topic"] == topic and ch["id"] not in self.subscriptions.values():
                            sub = len(self.subscriptions) + 1
                            self.subscriptions[sub] = ch["id"]
                            self._send_text(
                                {"op": "subscribe", "subscriptions": [{"id": sub, "channelId": ch["id"]}]}
                            )
            elif opcode == 0x2 and data and data[0] == MESSAGE_DATA:
                sub, _log_time_ns = struct.unpack_from("<IQ", data, 1)
                channel = self.channels[self.subscriptions[sub]]
                if channel["topic"] == topic:
                    return channel, data[13:]
            elif opcode == 0x8:
                raise ConnectionError("server closed the WebSocket")

    def close(self) -> None:
        self.sock.close()
