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
from collections.abc import Callable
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


QUEUE_MAX = 1024  # messages write_later holds at most before it writes them (~3 s at 100 Hz x 3)


class LaterText:
    """A JSON message's text made by `make(*args)` when first asked (None: `make` could not write
    it, the dict is encoded instead), then kept: the recorder asks at its flush."""

    __slots__ = ("_make", "_args", "_text")

    def __init__(self, make: Callable[..., str | None], *args: Any) -> None:
        self._make: Callable[..., str | None] | None = make
        self._args = args
        self._text: str | None = None

    def text(self) -> str | None:
        make = self._make
        if make is not None:
            self._text = make(*self._args)
            self._make, self._args = None, ()
        return self._text


def text_of(text: str | LaterText | None) -> str | None:
    """The text itself (None: none, encode the dict)."""
    return text if text is None or type(text) is str else text.text()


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
        self._in_batch = False  # write_queued: the flush and rotation checks once, after the last
        self._queue: list[tuple[str, Any, str | LaterText | None, int, int | None]] = []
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
            self._write(topic, data, t_ns, None)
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
        """One message now (after the queue's); log_time is the host arrival time, publish_time the
        mapped device time."""
        first = self._drain() if self._queue else None
        self._write(topic, data, log_time_ns, publish_time_ns, _keep)  # then the flush check
        if first is not None:
            raise first

    def _write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None, keep: bool = False
    ) -> None:
        if self._writer is None:
            raise ValueError(f"recorder for {self.path} is closed")
        if keep:
            self._kept[topic] = (data, log_time_ns)
        cid = self._channels.get(topic)
        if cid is None:
            cid = self._channel(topic)
        seq = self._seq[cid] = self._seq[cid] + 1
        pub = log_time_ns if publish_time_ns is None else publish_time_ns
        self._writer.add_message(cid, log_time_ns, data, pub, seq)
        self.n_messages += 1
        self._after_write()

    def write_later(
        self,
        topic: str,
        msg: dict[str, Any] | bytes | None,
        text: str | LaterText | None,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Queue one message (CBOR bytes, or a dict and its text, a LaterText or None: the dict is
        encoded). The queue is written in order when the flush is due, so nothing waits longer than
        `flush_s` (as a message written at once waits in the chunk), and before any other write,
        metadata, flush, rotation or the close: a second's texts and records are made in one warm
        pass, not one cold frame at a time (tools/bench_daemon.py: a frame 10 ms after the last
        costs several times its back-to-back CPU)."""
        queue = self._queue
        queue.append((topic, msg, text, log_time_ns, publish_time_ns))
        if len(queue) >= QUEUE_MAX or self.clock() - self._last_flush >= self.flush_s:
            self.write_queued()

    def write_queued(self) -> None:
        """The queue, in order, then the flush and rotation checks once. A message that fails (a
        dict json refuses, a closed recorder) does not stop the others: the first error is raised
        after them."""
        if not self._queue:
            return
        first = self._drain()
        if self._writer is not None:
            self._after_write()
        if first is not None:
            raise first

    def _drain(self) -> Exception | None:
        """Write the queue with no flush or rotation check (the caller checks once, after); the
        first error, if any."""
        queue, self._queue = self._queue, []
        first: Exception | None = None
        self._in_batch = True
        try:
            for topic, msg, text, log_time_ns, publish_time_ns in queue:
                try:
                    if type(msg) is bytes:
                        self._write(topic, msg, log_time_ns, publish_time_ns)
                    elif (t := text_of(text)) is not None:
                        self._write(topic, t.encode(), log_time_ns, None)
                    else:
                        self._write(topic, _JSON.encode(msg).encode(), log_time_ns, None)
                except Exception as exc:
                    first = first or exc
        finally:
            self._in_batch = False
        return first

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
        first = self._drain()
        if self._writer is not None:
            self._writer.add_metadata(name, clean)
            self.flush()
        if first is not None:
            raise first

    def _after_write(self) -> None:
        if self._in_batch:
            return
        now = self.clock()
        if now - self._last_flush >= self.flush_s:
            self.flush()
        if self.rotate_s > 0 and now - self._opened_at >= self.rotate_s:
            self.rotate()
        elif self.rotate_bytes > 0 and self._fh is not None and self._fh.tell() >= self.rotate_bytes:
            self.rotate()

    def flush(self) -> None:
        """The queue, then finish the chunk in progress and hand everything to the OS."""
        first = self._drain()
        if self._writer is not None:
            self._writer.flush()
            self._last_flush = self.clock()
        if first is not None:
            raise first

    def rotate(self) -> None:
        first = self._drain()
        self._close_part()
        self._open_part()
        if first is not None:
            raise first

    def _close_part(self) -> None:
        if self._writer is not None:
            self._writer.finish()
            self._writer = None
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def close(self) -> None:
        """The queue, then the summary and footer; idempotent (safe from a signal path and a finally)."""
        first = self._drain() if self._writer is not None else None
        self._close_part()
        if first is not None:
            raise first

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
