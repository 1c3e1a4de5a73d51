"""Foxglove WebSocket server (foxglove-sdk) with the recorder's channels, for Foxglove and Lichtblick.

Binds 127.0.0.1 unless configured. Channels are created on first use with the same named schemas
as the MCAP file (JSON Schema for host topics; `cbor` for device payloads, which Foxglove shows
as raw bytes only). Its own Context, so it never adds sinks to anything else in the process.

The SDK's server (like foxglove_bridge 3.x) accepts only the WebSocket subprotocol
`foxglove.sdk.v1` (and `foxglove.sdk.v1.1`), with no option for the older name
`foxglove.websocket.v1` of the same protocol: such a client gets HTTP 400. The SDK logs that as
"handshake failed"; `RefusedClientLog` turns it into one line that says why (docs/daemon.md).
"""

from __future__ import annotations

import json
import logging
import re
from typing import Any

import foxglove
from foxglove import Channel, Schema

from capskin.record import schemas

SUBPROTOCOL = "foxglove.sdk.v1"
OLD_SUBPROTOCOL = "foxglove.websocket.v1"
SDK_SERVER_LOGGER = "foxglove.websocket.server"


class RefusedClientLog(logging.Filter):
    """Rewrites the SDK's "Dropping client X: handshake failed" into a line that names the cause."""

    _client = re.compile(r"client (\S+): handshake failed")

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        m = self._client.search(text)
        if m is None:
            return True
        record.msg = (
            f"foxglove: refused WebSocket client {m.group(1)} (handshake failed): this server speaks "
            f"only subprotocol {SUBPROTOCOL}; a client offering only {OLD_SUBPROTOCOL} (Lichtblick "
            "before its December 2025 release, roslibjs-foxglove 0.0.4, other ws-protocol clients) is "
            "refused with HTTP 400; use Foxglove or a newer Lichtblick (docs/daemon.md)"
        )
        record.args = ()
        record.levelno, record.levelname = logging.WARNING, "WARNING"
        return True


def _explain_refusals() -> None:
    logger = logging.getLogger(SDK_SERVER_LOGGER)
    if not any(isinstance(f, RefusedClientLog) for f in logger.filters):
        logger.addFilter(RefusedClientLog())


class FoxgloveSink:
    def __init__(self, host: str = "127.0.0.1", port: int = 8765, name: str = "capskin") -> None:
        _explain_refusals()
        self.context = foxglove.Context()
        self.server = foxglove.start_server(name=name, host=host, port=port, context=self.context)
        self.port = self.server.port
        self.host = host
        self._channels: dict[str, Channel] = {}

    def _channel(self, topic: str) -> Channel:
        ch = self._channels.get(topic)
        if ch is None:
            kind = schemas.kind_of(topic)
            if kind == "device":
                schema = Schema(name=schemas.CBOR_SCHEMA_NAME, encoding="", data=schemas.CBOR_SCHEMA_TEXT)
                ch = Channel(topic, schema=schema, message_encoding="cbor", context=self.context)
            else:
                title = schemas.JSON_SCHEMAS[kind]["title"]
                schema = Schema(name=title, encoding="jsonschema", data=schemas.schema_bytes(kind))
                ch = Channel(topic, schema=schema, message_encoding="json", context=self.context)
            self._channels[topic] = ch
        return ch

    def send(self, topic: str, msg: dict[str, Any] | bytes, log_time_ns: int, publish_time_ns: int) -> None:
        ch = self._channel(topic)
        data = msg if isinstance(msg, bytes) else json.dumps(msg, separators=(",", ":")).encode()
        ch.log(data, log_time=log_time_ns)

    def close(self) -> None:
        for ch in self._channels.values():
            ch.close()
        self.server.stop()
