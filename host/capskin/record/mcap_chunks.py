"""An MCAP writer that writes the bytes `mcap.writer.Writer` writes, with a cheaper message path.

The recorder writes three messages a frame; through the `mcap` library each one builds a Message
dataclass and goes through a dozen small BytesIO writes and struct packs (~3 µs a message on the
2-core VM, the message index another loop per message at each chunk's end). Here a message is one
struct pack onto the chunk's bytearray and two list appends, and a chunk's message indexes are one
pack per channel. Everything else (header, schemas, channels, metadata, chunk records, the summary,
the footer) is written with the library's own record classes, in the library's order, so a file is
byte for byte the one `Writer(stream, chunk_size, CompressionType.ZSTD)` writes with its defaults
(every index, repeated schemas and channels, statistics, summary offsets, chunk CRCs; no data-section
CRC). tests/host/record/test_mcap_chunks.py checks that on random sequences of calls.
"""

from __future__ import annotations

import struct
import zlib
from typing import IO, Any

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

ZSTD_LEVEL = 3  # zstandard.compress's default, which the library's writer uses
# a Message record's opcode, record length, channel id, sequence, log time, publish time (then data)
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = 2 + 4 + 8 + 8


class ChunkedWriter:
    """`mcap.writer.Writer`'s interface as the recorder uses it: zstd chunks, every index."""

    def __init__(self, stream: IO[bytes], chunk_size: int = 1024 * 1024) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._records = RecordBuilder()  # file-level records between flushes
        self._zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL)  # one context: compress() resets it
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        # the file's statistics
        self._n_messages = 0
        self._start_ns = self._end_ns = 0
        self._per_channel: dict[int, int] = {}  # channel id -> messages, in order of first message
        self._n_metadata = self._n_chunks = 0
        # the chunk in progress: its records, and per channel the flat (log time, offset) index
        self._chunk = bytearray()
        self._chunk_n = 0
        self._chunk_start_ns = self._chunk_end_ns = 0
        self._index: dict[int, list[int]] = {}

    def start(self, profile: str = "", library: str = "") -> None:
        self._stream.write(MCAP0_MAGIC)
        Header(profile, library).write(self._records)
        self._flush_records()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        schema = Schema(id=sid, data=data, encoding=encoding, name=name)
        self._schemas[sid] = schema
        self._add_to_chunk(schema)
        return sid

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str] | None = None
    ) -> int:
        cid = len(self._channels) + 1
        channel = Channel(
            id=cid,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=metadata or {},
        )
        self._channels[cid] = channel
        self._add_to_chunk(channel)
        return cid

    def _add_to_chunk(self, record: Any) -> None:
        b = RecordBuilder()
        record.write(b)
        self._chunk += b.end()
        if len(self._chunk) > self._chunk_size:
            self._finish_chunk()

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        head = _MESSAGE.pack(
            Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence, log_time, publish_time
        )
        if self._n_messages == 0:
            self._start_ns = log_time
        elif log_time < self._start_ns:
            self._start_ns = log_time
        if log_time > self._end_ns:
            self._end_ns = log_time
        per = self._per_channel
        per[channel_id] = per.get(channel_id, 0) + 1
        self._n_messages += 1
        chunk = self._chunk
        if self._chunk_n == 0:
            self._chunk_start_ns = log_time
        elif log_time < self._chunk_start_ns:
            self._chunk_start_ns = log_time
        if log_time > self._chunk_end_ns:
            self._chunk_end_ns = log_time
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index += (log_time, len(chunk))
        self._chunk_n += 1
        chunk += head
        chunk += data
        if len(chunk) > self._chunk_size:
            self._finish_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._flush_records()
        offset = self._stream.tell()
        self._n_metadata += 1
        Metadata(name=name, metadata=data).write(self._records)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=self._records.count, name=name))
        self._flush_records()

    def flush(self) -> None:
        """The chunk in progress (if it holds a message) and everything before it to the stream."""
        self._finish_chunk()
        self._flush_records()
        self._stream.flush()

    def _flush_records(self) -> None:
        self._stream.write(self._records.end())

    def _finish_chunk(self) -> None:
        if self._chunk_n == 0:  # schemas and channels alone wait for the next message, as the library's
            return
        self._n_chunks += 1
        data = bytes(self._chunk)
        compressed = self._zstd.compress(data)
        chunk = Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=self._chunk_start_ns,
            message_end_time=self._chunk_end_ns,
            uncompressed_crc=zlib.crc32(data),
            uncompressed_size=len(data),
        )
        self._flush_records()
        chunk_offset = self._stream.tell()
        chunk.write(self._records)
        chunk_length = self._records.count
        self._flush_records()
        index_start = self._stream.tell()
        offsets: dict[int, int] = {}
        indexes = bytearray()
        for cid, flat in self._index.items():
            offsets[cid] = index_start + len(indexes)
            n = len(flat)  # 2 per message
            indexes += struct.pack(f"<BQHI{n}Q", Opcode.MESSAGE_INDEX, 6 + 8 * n, cid, 8 * n, *flat)
        self._stream.write(indexes)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.message_start_time,
                message_end_time=chunk.message_end_time,
                chunk_start_offset=chunk_offset,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=len(indexes),
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        self._chunk = bytearray()
        self._chunk_n = 0
        self._chunk_start_ns = self._chunk_end_ns = 0
        self._index = {}

    def finish(self) -> None:
        """The last chunk, the summary (as the library orders it) and the footer; the stream stays open."""
        self._finish_chunk()
        DataEnd(0).write(self._records)
        self._flush_records()
        summary_start = self._stream.tell()
        b = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: Opcode, records: Any) -> None:
            start = b.count
            for r in records:
                r.write(b)
            offsets.append(SummaryOffset(opcode, summary_start + start, b.count - start))

        stats = Statistics(
            message_count=self._n_messages,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=self._n_metadata,
            chunk_count=self._n_chunks,
            message_start_time=self._start_ns,
            message_end_time=self._end_ns,
            channel_message_counts=self._per_channel,
        )
        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + b.count
        for o in offsets:
            o.write(b)
        summary = b.end()
        start = 0 if len(summary) == 0 else summary_start
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, start, summary_offset_start), crc)
        self._stream.write(summary)
        Footer(summary_start=start, summary_offset_start=summary_offset_start, summary_crc=crc).write(
            self._records
        )
        self._flush_records()
        self._stream.write(MCAP0_MAGIC)
