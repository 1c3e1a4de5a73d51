"""Live streams to other tools: UDP datagrams for PlotJuggler, JSON lines for pipes.

PlotJuggler's UDP server (port 9870, protocol json or cbor, "use field as timestamp" =
`timestamp`) flattens each datagram into series such as `/sensors/s0/c`. Only host topics are
sent (device payloads use integer keys that mean nothing to a plotter). A device `reference_update`
(link topic) goes out as `{"timestamp", "reference_update": {sensor: {old_pf, new_pf}}}`, so the
plot shows `/reference_update/s0/new_pf` next to `/sensors/s0/base`.
"""

from __future__ import annotations

import json
import os
import socket
import sys
from typing import IO, Any

import cbor2

from capskin.record.schemas import DECISIONS_TOPIC, JOINTS_TOPIC

MAX_UDP = 65000


class UdpSink:
    """One datagram per decision (and per joint sample); never blocks, drops when the OS buffer is full."""

    def __init__(
        self, host: str = "127.0.0.1", port: int = 9870, encoding: str = "json", topics=(DECISIONS_TOPIC,)
    ) -> None:
        if encoding not in ("json", "cbor"):
            raise ValueError(f"udp encoding {encoding!r} is not json or cbor")
        self.address = (host, port)
        self.encoding = encoding
        self.topics = set(topics)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        # connect() binds the sending socket to the interface that reaches the configured host
        # (127.0.0.1 for the default), never 0.0.0.0, and makes the kernel drop datagrams from others
        self.sock.connect(self.address)
        self.n_sent = 0
        self.n_dropped = 0

    def encode(self, msg: dict[str, Any]) -> bytes:
        if self.encoding == "cbor":
            return cbor2.dumps(msg)
        return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode()

    def send(self, topic: str, msg: dict[str, Any] | bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if isinstance(msg, bytes):
            return
        if topic not in self.topics:
            if not (topic.endswith("/link") and msg.get("event") == "reference_update"):
                return
            msg = _reference_series(msg)
        data = self.encode(msg)
        if len(data) > MAX_UDP:
            self.n_dropped += 1
            return
        try:
            self.sock.send(data)
            self.n_sent += 1
        except (BlockingIOError, ConnectionRefusedError, InterruptedError):
            self.n_dropped += 1  # nobody listening yet, or the receiver is slow: a live view may drop

    def close(self) -> None:
        self.sock.close()


def _reference_series(ev: dict[str, Any]) -> dict[str, Any]:
    """A reference_update link event as per-sensor series (an unconfigured channel as ch<N>)."""
    name = ev.get("sensor") or f"ch{ev.get('ch')}"
    values = {k: ev[k] for k in ("old_pf", "new_pf") if ev.get(k) is not None}
    return {"timestamp": ev["timestamp"], "reference_update": {name: values}}


class JsonLines:
    """JSON objects one per line on a text stream, flushed per line for pipes.

    A reader that went away (`capskin replay x.mcap --jsonl | head`: EPIPE) ends the stream
    quietly: `write` returns False from then on and `ended` is set, so the command stops at
    once; the stream's descriptor is pointed at /dev/null so the interpreter's last flush at exit
    does not print a BrokenPipeError either.
    """

    def __init__(self, stream: IO[str] | None = None) -> None:
        self.stream = stream if stream is not None else sys.stdout
        self.ended = False

    def write(self, msg: dict[str, Any]) -> bool:
        if self.ended:
            return False
        return self.write_line(json.dumps(msg, separators=(",", ":"), allow_nan=False))

    def write_line(self, text: str) -> bool:
        """One object already in JSON text (e.g. pipeline.decisions.FusedRecords.text)."""
        if self.ended:
            return False
        try:
            self.stream.write(text + "\n")
            self.stream.flush()
        except BrokenPipeError:
            self.ended = True
            silence(self.stream)
            return False
        return True


def silence(stream: IO[str]) -> None:
    """Point a stream whose reader is gone at /dev/null (the Python docs' SIGPIPE recipe)."""
    try:
        fd = stream.fileno()
    except (OSError, ValueError):
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


class JsonlSink:
    """Decisions as JSON lines on stdout; `ended` once the reader closed the pipe (the daemon stops)."""

    def __init__(self, stream: IO[str] | None = None, topics=(DECISIONS_TOPIC,)) -> None:
        self.lines = JsonLines(stream)
        self.topics = set(topics)

    @property
    def ended(self) -> bool:
        return self.lines.ended

    def send(self, topic: str, msg: dict[str, Any] | bytes, log_time_ns: int, publish_time_ns: int) -> None:
        if topic in self.topics and not isinstance(msg, bytes):
            self.lines.write(msg)

    def send_text(self, topic: str, text: str, log_time_ns: int, publish_time_ns: int) -> None:
        """A message as its JSON text (Fanout's `text`): the line `send` writes for the dict."""
        if topic in self.topics:
            self.lines.write_line(text)

    def close(self) -> None:
        if not self.lines.ended:
            try:
                self.lines.stream.flush()
            except BrokenPipeError:
                silence(self.lines.stream)


__all__ = ["JOINTS_TOPIC", "JsonLines", "JsonlSink", "UdpSink"]
