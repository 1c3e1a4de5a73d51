"""Rewrite a recording cut short (kill -9, power loss) into a complete MCAP file, as `ros2 bag reindex`.

A cut file has no summary or footer, so the official `mcap` reader's default
`make_reader(f).iter_messages()` reads nothing from it. Every record up to the last complete one
(what `capskin replay` reads) is written again, in file order, with its times and sequence numbers,
into a new file that any MCAP reader opens. The original is never modified.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from capskin import __version__
from capskin.record.mcap_reader import Recording, RecordingError, iter_records


@dataclass(frozen=True)
class Recovered:
    path: Path
    n_messages: int
    truncated: bool  # the source was cut (False: it was complete already; rewritten all the same)
    problem: str  # where and how the source ended early
    last_log_time_ns: int | None


def recovered_path(src: Path) -> Path:
    """run.mcap -> run.recovered.mcap, next to it."""
    return src.with_name(f"{src.stem}.recovered{src.suffix}")


def recover(src: str | Path, dst: str | Path | None = None) -> Recovered:
    """Copy every complete record of src into dst (default `recovered_path(src)`); RecordingError if
    src is not an MCAP file or dst is src."""
    src = Path(src)
    out = Path(dst) if dst is not None else recovered_path(src)
    if out.exists() and out.resolve() == src.resolve():
        raise RecordingError(f"{out}: the recovered file must not be the recording itself")
    rec = Recording(str(src))
    records = iter_records(src, rec)
    first = next(records, None)  # raises RecordingError (not MCAP, unreadable) before dst is made
    tmp = out.with_name(out.name + ".part")
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    n, last = 0, None
    with open(tmp, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="", library=f"capskin/{__version__} recover")
        for record in _chain(first, records):
            if isinstance(record, Schema):
                schema_ids[record.id] = w.register_schema(record.name, record.encoding, record.data)
            elif isinstance(record, Channel):
                channel_ids[record.id] = w.register_channel(
                    record.topic,
                    record.message_encoding,
                    schema_ids.get(record.schema_id, 0),
                    record.metadata,
                )
            elif isinstance(record, Metadata):
                w.add_metadata(record.name, dict(record.metadata))
            elif isinstance(record, Message):
                w.add_message(
                    channel_ids[record.channel_id],
                    record.log_time,
                    record.data,
                    record.publish_time,
                    sequence=record.sequence,
                )
                n += 1
                last = record.log_time
        w.finish()
    tmp.replace(out)
    return Recovered(out, n, rec.truncated, rec.problem, last)


def _chain(first, rest):
    if first is not None:
        yield first
    yield from rest
