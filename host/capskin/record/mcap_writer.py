"""MCAP recorder (zstd chunks): bounded flush interval, rotation by size or time, clean close.

Data sits in memory at most `flush_s` (the chunk in progress is finished and written), so after a
`kill -9` the file is readable up to the last flush with `capskin.record.mcap_reader`. Every part
of a rotated recording is a complete file with its own schemas, channels and metadata. The file is
written by `mcap_chunks.ChunkedWriter`: the bytes of the `mcap` library's Writer, a cheaper message path.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import IO, Any

from mcap.well_known import MessageEncoding, SchemaEncoding

from capskin import __version__
from capskin.record import schemas
from capskin.record.mcap_chunks import ChunkedWriter

log = logging.getLogger(__name__)
# json.dumps with options builds an encoder per call; one encoder, the same bytes
_JSON = json.JSONEncoder(separators=(",", ":"), allow_nan=False)


def part_path(path: Path, index: int) -> Path:
    """Rotated parts: run.mcap, run.001.mcap, run.002.mcap, ..."""
    return path if index == 0 else path.with_name(f"{path.stem}.{index:03d}{path.suffix}")


class Recorder:
    """Writes device payloads (CBOR) and host JSON messages to MCAP; not thread-safe (one loop owns it)."""

    profile = ""  # MCAP header profile (capskin's own channels: none of the well-known ones)

    def __init__(
        self,
        path: str | Path,
        flush_s: float = 1.0,
        chunk_kb: int = 256,
        rotate_mb: float = 0.0,
        rotate_s: float = 0.0,
        clock=time.monotonic,
    ) -> None:
        self.path = Path(path)
        self.flush_s, self.chunk_bytes = flush_s, chunk_kb * 1024
        self.rotate_bytes = int(rotate_mb * 1024 * 1024)
        self.rotate_s = rotate_s
        self.clock = clock
        self.parts: list[Path] = []
        self.n_messages = 0
        self._metadata: dict[str, dict[str, str]] = {}
        self._kept: dict[str, tuple[bytes, int]] = {}  # topic -> message repeated in every new part
        self._fh: IO[bytes] | None = None
        self._writer: ChunkedWriter | None = None
        self._open_part()

    def _open_part(self) -> None:
        p = part_path(self.path, len(self.parts))
        self._fh = open(p, "wb")  # noqa: SIM115 - closed in close()/_close_part()
        self._writer = ChunkedWriter(self._fh, chunk_size=self.chunk_bytes)
        self._writer.start(profile=self.profile, library=f"capskin/{__version__}")
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self.parts.append(p)
        self._opened_at = self._last_flush = self.clock()
        for name, data in self._metadata.items():
            self._writer.add_metadata(name, data)
        for topic, (data, t_ns) in self._kept.items():
            self.write_bytes(topic, data, t_ns, _keep=False)
        self._writer.flush()
        log.info("recording to %s", p)

    def _channel(self, topic: str) -> int:
        cid = self._channels.get(topic)
        if cid is not None:
            return cid
        assert self._writer is not None
        kind = schemas.kind_of(topic)
        if kind == "device":
            sid = self._writer.register_schema(schemas.CBOR_SCHEMA_NAME, "", schemas.CBOR_SCHEMA_TEXT)
            cid = self._writer.register_channel(topic, MessageEncoding.CBOR, sid)
        else:
            title = schemas.JSON_SCHEMAS[kind]["title"]
            sid = self._writer.register_schema(title, SchemaEncoding.JSONSchema, schemas.schema_bytes(kind))
            cid = self._writer.register_channel(topic, MessageEncoding.JSON, sid)
        self._channels[topic] = cid
        self._seq[cid] = 0
        return cid

    def write_bytes(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        _keep: bool = False,
    ) -> None:
        """One message; log_time is the host arrival time, publish_time the mapped device time."""
        if self._writer is None:
            raise ValueError(f"recorder for {self.path} is closed")
        if _keep:
            self._kept[topic] = (data, log_time_ns)
        cid = self._channels.get(topic)
        if cid is None:
            cid = self._channel(topic)
        seq = self._seq[cid] = self._seq[cid] + 1
        pub = log_time_ns if publish_time_ns is None else publish_time_ns
        self._writer.add_message(cid, log_time_ns, data, pub, seq)
        self.n_messages += 1
        self._after_write()

    def keep(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Write and repeat at the start of every later part (a board's hello: each part replays alone)."""
        self.write_bytes(topic, data, log_time_ns, _keep=True)

    def write_json(self, topic: str, obj: dict[str, Any], log_time_ns: int) -> None:
        data = _JSON.encode(obj).encode()
        self.write_bytes(topic, data, log_time_ns)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        """Run information (board, firmware, parameters); repeated in every rotated part."""
        clean = {str(k): str(v) for k, v in data.items()}
        self._metadata[name] = clean
        if self._writer is not None:
            self._writer.add_metadata(name, clean)
            self.flush()

    def _after_write(self) -> None:
        now = self.clock()
        if now - self._last_flush >= self.flush_s:
            self.flush()
        if self.rotate_s > 0 and now - self._opened_at >= self.rotate_s:
            self.rotate()
        elif self.rotate_bytes > 0 and self._fh is not None and self._fh.tell() >= self.rotate_bytes:
            self.rotate()

    def flush(self) -> None:
        """Finish the chunk in progress and hand everything to the OS."""
        if self._writer is not None:
            self._writer.flush()
            self._last_flush = self.clock()

    def rotate(self) -> None:
        self._close_part()
        self._open_part()

    def _close_part(self) -> None:
        if self._writer is not None:
            self._writer.finish()
            self._writer = None
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def close(self) -> None:
        """Write the summary and footer; idempotent (safe from a signal path and a finally)."""
        self._close_part()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
