"""Foxglove WebSocket server (foxglove-sdk) with the recorder's channels, for Foxglove and Lichtblick.

Binds 127.0.0.1 unless configured. Channels are created on first use with the same named schemas
as the MCAP file (JSON Schema for host topics; `cbor` for device payloads, which Foxglove shows
as raw bytes only). Its own Context, so it never adds sinks to anything else in the process.
"""

from __future__ import annotations

import json
from typing import Any

import foxglove
from foxglove import Channel, Schema

from capskin.record import schemas


class FoxgloveSink:
    def __init__(self, host: str = "127.0.0.1", port: int = 8765, name: str = "capskin") -> None:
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
