"""Read capskin MCAP recordings in file order, including files cut short by `kill -9` or power loss.

File order is the order the live daemon processed things in, which is what replay needs to give
the same decisions. A truncated tail is not an error: reading stops at the last complete record
and `truncated` says so (with the byte offset).
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

MCAP_MAGIC = b"\x89MCAP0\r\n"


class RecordingError(ValueError):
    """A file that is not a readable MCAP recording (the text names file and problem)."""


@dataclass(frozen=True)
class RecordedMessage:
    topic: str
    encoding: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes

    def json(self) -> dict[str, Any]:
        return json.loads(self.data)


@dataclass
class Recording:
    """What `read_recording` found besides the messages."""

    path: str
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    n_messages: int = 0
    truncated: bool = False
    truncated_at: int | None = None
    problem: str = ""
    bytes_read: int = 0  # of the file, so far (whole chunks at a time): progress


class _CountingFile:
    """Tracks how far the reader got, so a truncation is reported with its offset."""

    def __init__(self, fh) -> None:
        self.fh, self.pos = fh, 0

    def read(self, n: int = -1) -> bytes:
        b = self.fh.read(n)
        self.pos += len(b)
        return b


def iter_recording(path: str | Path, rec: Recording | None = None) -> Iterator[RecordedMessage]:
    """Yield messages in file order; fill `rec` with metadata, schemas, channels and truncation."""
    rec = rec if rec is not None else Recording(str(path))
    for record in iter_records(path, rec):
        if isinstance(record, Message):
            ch = rec.channels[record.channel_id]
            encoding, data = ch.message_encoding, record.data
            if encoding == "cdr":  # a `--profile ros2` recording: back to capskin's own payloads
                from capskin.record.mcap_ros2 import from_ros2

                schema = rec.schemas.get(ch.schema_id)
                got = from_ros2(ch.topic, schema.name if schema else "", data)
                if got is None:
                    continue  # a decision topic: replay makes the decisions again
                encoding, data = got
            yield RecordedMessage(ch.topic, encoding, record.log_time, record.publish_time, data)


def iter_records(path: str | Path, rec: Recording) -> Iterator[Schema | Channel | Metadata | Message]:
    """The file's Schema, Channel, Metadata and Message records in file order, up to a torn tail
    (`rec.truncated`); messages of a channel never declared are left out."""
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    with fh:
        magic = fh.read(len(MCAP_MAGIC))
        if magic != MCAP_MAGIC:
            raise RecordingError(f"{path}: not an MCAP file (bad magic at offset 0)")
        fh.seek(0)
        counting = _CountingFile(fh)
        it = StreamReader(counting, skip_magic=False, validate_crcs=True).records  # type: ignore[arg-type]
        while True:
            try:
                record = next(it)
            except StopIteration:
                return
            except Exception as exc:  # EndOfFile, struct/zstd errors: a torn tail after a crash
                rec.truncated, rec.truncated_at = True, counting.pos
                rec.problem = f"{type(exc).__name__}: {exc}".rstrip(": ")
                return
            if isinstance(record, Schema):
                rec.schemas[record.id] = record
            elif isinstance(record, Channel):
                rec.channels[record.id] = record
            elif isinstance(record, Metadata):
                rec.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Message):
                if record.channel_id not in rec.channels:
                    continue
                rec.n_messages += 1
                rec.bytes_read = counting.pos
            else:
                continue
            yield record


def read_recording(path: str | Path) -> tuple[Recording, list[RecordedMessage]]:
    """Read a whole recording into memory (tests, small files)."""
    rec = Recording(str(path))
    msgs = list(iter_recording(path, rec))
    return rec, msgs
