"""MCAP recorder and reader: schemas PlotJuggler accepts, bounded flush, rotation, torn files, kill -9."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from capskin.record import schemas
from capskin.record.mcap_reader import RecordingError, read_recording
from capskin.record.mcap_writer import Recorder, part_path
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

DEV = "/capskin/b0/device"


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_round_trip_with_schemas_and_metadata(tmp_path):
    f = tmp_path / "r.mcap"
    with Recorder(f) as r:
        r.metadata("run", {"version": "x", "n": 3})
        for i in range(50):
            r.write_bytes(DEV, bytes([0xA1, 0x00, i]), 1000 + i, publish_time_ns=900 + i)
            r.write_json(
                schemas.DECISIONS_TOPIC, {"timestamp": i * 0.01, "t": i * 0.01, "sensors": {}}, 1000 + i
            )
    rec, msgs = read_recording(f)
    assert not rec.truncated and rec.metadata == {"run": {"version": "x", "n": "3"}}
    dev = [m for m in msgs if m.topic == DEV]
    assert [m.data[-1] for m in dev] == list(range(50)) and dev[3].publish_time_ns == 903
    assert msgs[1].json()["t"] == 0.0
    # every channel has a real schema (PlotJuggler skips schema_id 0); the official reader agrees
    with open(f, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    encodings = {c.topic: (c.message_encoding, c.schema_id) for c in summary.channels.values()}
    assert encodings[DEV][0] == "cbor" and encodings[schemas.DECISIONS_TOPIC][0] == "json"
    assert all(sid != 0 for _, sid in encodings.values())
    js = [s for s in summary.schemas.values() if s.encoding == "jsonschema"][0]
    assert json.loads(js.data)["title"] == "capskin.Decisions"


def test_flush_interval_bounds_what_a_crash_loses(tmp_path):
    clock = FakeClock()
    f = tmp_path / "c.mcap"
    r = Recorder(f, flush_s=1.0, clock=clock)
    for i in range(30):
        clock.t = i * 0.1  # 10 messages per second of fake time
        r.write_bytes(DEV, bytes([i]), i)
    snapshot = f.read_bytes()  # what is on disk if the process died now (no close)
    (tmp_path / "torn.mcap").write_bytes(snapshot)
    rec, msgs = read_recording(tmp_path / "torn.mcap")
    assert rec.truncated
    # flushed at t = 1.0 and 2.0 (messages 0..10 and 11..20); the rest was still in memory
    assert len(msgs) == 21
    r.close()
    assert len(read_recording(f)[1]) == 30


def test_rotation_by_time_and_by_size(tmp_path):
    clock = FakeClock()
    r = Recorder(tmp_path / "t.mcap", rotate_s=1.0, clock=clock)
    r.metadata("run", {"k": "v"})
    for i in range(25):
        clock.t = i * 0.1
        r.write_bytes(DEV, bytes([i]), i)
    r.close()
    assert [p.name for p in r.parts] == ["t.mcap", "t.001.mcap", "t.002.mcap"]
    seen = []
    for p in r.parts:
        rec, msgs = read_recording(p)
        assert not rec.truncated and rec.metadata["run"] == {"k": "v"}
        seen += [m.data[0] for m in msgs]
    assert seen == list(range(25))
    r2 = Recorder(tmp_path / "s.mcap", rotate_mb=0.01, flush_s=0.0)
    for i in range(200):
        r2.write_bytes(DEV, os.urandom(200), i)
    r2.close()
    assert len(r2.parts) >= 3 and all(p.stat().st_size < 30_000 for p in r2.parts)
    assert sum(len(read_recording(p)[1]) for p in r2.parts) == 200
    assert part_path(tmp_path / "a.mcap", 12).name == "a.012.mcap"


def test_not_mcap_is_a_clear_error(tmp_path):
    f = tmp_path / "x.mcap"
    f.write_bytes(b"hello world")
    with pytest.raises(RecordingError, match="not an MCAP file"):
        read_recording(f)
    with pytest.raises(RecordingError, match="cannot read"):
        read_recording(tmp_path / "missing.mcap")


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 60), cut_frac=st.floats(0, 1))
def test_any_truncation_reads_a_prefix(tmp_path_factory, n, cut_frac):
    d = tmp_path_factory.mktemp("m")
    with Recorder(d / "a.mcap", flush_s=0.0) as r:  # flush after every message
        for i in range(n):
            r.write_bytes(DEV, i.to_bytes(2, "big"), i)
    data = (d / "a.mcap").read_bytes()
    cut = max(8, int(len(data) * cut_frac))
    (d / "b.mcap").write_bytes(data[:cut])
    rec, msgs = read_recording(d / "b.mcap")
    got = [int.from_bytes(m.data, "big") for m in msgs]
    assert got == list(range(len(got)))  # a prefix, in order, nothing invented
    assert rec.truncated or len(got) == n


WRITER = """
import sys, time
from capskin.record.mcap_writer import Recorder
r = Recorder(sys.argv[1], flush_s=0.05)
i = 0
while True:
    r.write_bytes("/capskin/b0/device", i.to_bytes(4, "big"), time.time_ns())
    i += 1
    if i % 50 == 0:
        print(i, flush=True)
    time.sleep(0.001)
"""


def test_kill_9_leaves_a_readable_file(tmp_path):
    f = tmp_path / "k.mcap"
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(f)], stdout=subprocess.PIPE, text=True)
    try:
        printed = 0
        end = time.monotonic() + 30
        while printed < 300 and time.monotonic() < end:
            printed = int(p.stdout.readline() or 0)
        time.sleep(0.1)  # > flush_s: what was printed has been flushed
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=10)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
        p.stdout.close()
    rec, msgs = read_recording(f)
    got = [int.from_bytes(m.data, "big") for m in msgs]
    assert printed >= 300 and rec.truncated
    assert len(got) >= printed and got == list(range(len(got)))


JSON_TOPIC = "/capskin/decisions"


def _later_ops():
    """Messages as the daemon hands them over: device bytes, a dict alone, a dict with its text,
    with a LaterText (made when asked), or with one that cannot write it (None: the dict)."""
    kind = st.sampled_from(["bytes", "dict", "text", "later", "later_none", "now"])
    return st.lists(st.tuples(kind, st.integers(0, 255), st.floats(0.0, 0.7)), min_size=1, max_size=60)


@settings(max_examples=60, deadline=None)
@given(ops=_later_ops(), rotate_s=st.sampled_from([0.0, 1.5]))
def test_write_later_records_what_writing_at_once_records(tmp_path_factory, ops, rotate_s):
    """Queued or not, the recording holds the same messages in the same order (rotated parts
    included), and a crash loses no more than writing each at once: everything queued before
    the flush interval passed is on disk."""
    from capskin.record.mcap_writer import LaterText

    d = tmp_path_factory.mktemp("later")
    clocks = FakeClock(), FakeClock()
    now = Recorder(d / "now.mcap", flush_s=1.0, rotate_s=rotate_s, clock=clocks[0])
    later = Recorder(d / "later.mcap", flush_s=1.0, rotate_s=rotate_s, clock=clocks[1])
    t = 0.0
    flushed_at = 0  # messages written before the last time the interval had passed
    for i, (kind, v, dt) in enumerate(ops):
        before = later._last_flush
        t += dt
        clocks[0].t = clocks[1].t = t
        msg = {"timestamp": float(v), "v": v}
        text = json.dumps(msg, separators=(",", ":"))
        if kind == "bytes":
            now.write_bytes(DEV, bytes([v]), i, i + 1)
            later.write_later(DEV, bytes([v]), None, i, i + 1)
        else:
            now.write_json(JSON_TOPIC, msg, i)
            if kind == "now":
                later.write_json(JSON_TOPIC, msg, i)
            else:
                given_text = {
                    "dict": None,
                    "text": text,
                    "later": LaterText(lambda s: s, text),
                    "later_none": LaterText(lambda: None),
                }[kind]
                later.write_later(JSON_TOPIC, msg, given_text, i)
        if later._last_flush != before:  # flushed (or a new part begun) with this message
            flushed_at = i + 1
    torn = d / "torn.mcap"
    torn.write_bytes(later.parts[-1].read_bytes())  # the process dies now
    _, on_disk = read_recording(torn)
    first_of_part = sum(len(read_recording(p)[1]) for p in later.parts[:-1]) if len(later.parts) > 1 else 0
    assert first_of_part + len(on_disk) >= flushed_at
    now.close()
    later.close()

    def messages(r):
        return [
            (m.topic, m.log_time_ns, m.publish_time_ns, m.data) for p in r.parts for m in read_recording(p)[1]
        ]

    assert messages(later) == messages(now)
    assert len(messages(later)) == len(ops)


def test_a_queued_message_that_fails_does_not_lose_the_others(tmp_path):
    clock = FakeClock()
    r = Recorder(tmp_path / "e.mcap", flush_s=1.0, clock=clock)
    r.write_later(DEV, b"\x01", None, 1)
    r.write_later(JSON_TOPIC, {"timestamp": float("nan")}, None, 2)  # json refuses NaN
    r.write_later(DEV, b"\x03", None, 3)
    clock.t = 1.0
    with pytest.raises(ValueError):
        r.write_later(DEV, b"\x04", None, 4)  # the flush is due: the queue is written
    r.close()
    assert [m.data for m in read_recording(tmp_path / "e.mcap")[1]] == [b"\x01", b"\x03", b"\x04"]
