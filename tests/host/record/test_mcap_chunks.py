"""The recorder's MCAP writer (record.mcap_chunks) writes the bytes the `mcap` library's Writer writes
for the same calls: random sequences of schemas, channels, messages (times out of order, several
channels, chunks that fill up), metadata and flushes; compared after every flush and at the end."""

from __future__ import annotations

import io

from capskin.record.mcap_chunks import ChunkedWriter
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

times = st.integers(min_value=0, max_value=2**63 - 1) | st.integers(
    min_value=10**12, max_value=10**12 + 10**6
)
texts = st.text(max_size=12)
calls = st.lists(
    st.one_of(
        st.tuples(
            st.just("schema"), texts, st.sampled_from(["", "jsonschema", "ros2msg"]), st.binary(max_size=40)
        ),
        st.tuples(
            st.just("channel"),
            texts,
            st.sampled_from(["cbor", "json"]),
            st.dictionaries(texts, texts, max_size=2),
        ),
        st.tuples(
            st.just("message"),
            st.integers(min_value=0, max_value=5),  # which channel (of those registered)
            times,
            times,
            st.integers(min_value=0, max_value=2**32 - 1),
            st.binary(max_size=300),
        ),
        st.tuples(st.just("metadata"), texts, st.dictionaries(texts, texts, max_size=3)),
        st.tuples(st.just("flush")),
    ),
    max_size=80,
)


def _run(writer, stream: io.BytesIO, ops) -> list[bytes]:
    """Apply the calls; the stream's bytes after each flush and at the end."""
    seen = []
    writer.start(profile="p", library="capskin/test")
    sids, cids = [0], []
    for op in ops:
        kind = op[0]
        if kind == "schema":
            sids.append(writer.register_schema(op[1], op[2], op[3]))
        elif kind == "channel":
            cids.append(writer.register_channel(op[1], op[2], sids[-1], op[3]))
        elif kind == "message" and cids:
            writer.add_message(cids[op[1] % len(cids)], op[2], op[5], op[3], sequence=op[4])
        elif kind == "metadata":
            writer.add_metadata(op[1], op[2])
        elif kind == "flush":
            writer.flush()
            seen.append(stream.getvalue())
    writer.finish()
    seen.append(stream.getvalue())
    return seen


@settings(max_examples=300, deadline=None)
@given(calls, st.integers(min_value=0, max_value=2000))
def test_same_bytes_as_the_mcap_library(ops, chunk_size):
    ref, fast = io.BytesIO(), io.BytesIO()
    want = _run(Writer(ref, chunk_size=chunk_size, compression=CompressionType.ZSTD), ref, ops)
    got = _run(ChunkedWriter(fast, chunk_size=chunk_size), fast, ops)
    assert got == want


def test_a_long_recording_reads_back(tmp_path):
    """Many chunks (small chunk size), the library's reader sees every message in order."""
    f = io.BytesIO()
    w = ChunkedWriter(f, chunk_size=1024)
    w.start("", "t")
    sid = w.register_schema("s", "jsonschema", b"{}")
    a, b = w.register_channel("/a", "json", sid), w.register_channel("/b", "cbor", sid)
    for i in range(2000):
        w.add_message(a if i % 3 else b, 10**12 + i, b"%d" % i, 10**12 + i, sequence=i)
    w.finish()
    f.seek(0)
    reader = make_reader(f)
    got = [int(m.data) for _, _, m in reader.iter_messages(log_time_order=False)]
    assert got == list(range(2000))
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == 2000 and summary.statistics.chunk_count > 10
