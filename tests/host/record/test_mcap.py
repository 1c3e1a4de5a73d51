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
