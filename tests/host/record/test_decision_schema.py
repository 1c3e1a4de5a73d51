"""Every decision record validates against the one JSON Schema (record/schemas.DECISIONS_SCHEMA).

The records are the pipeline's own (frames with and without joints, stale joints, hostile frame
contents, unknown and bad-frame records, CSV rows), checked as built and as each output carries
them: JSON lines, MCAP (against the schema stored in the file), UDP (json and cbor), Foxglove (a
WebSocket client, against the schema the server advertises) and Zenoh (the bytes put on the key).
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import socket
import threading

import cbor2
import jsonschema
import pytest
from capskin.app.replay import replay_rows
from capskin.config import default_config
from capskin.joints.sources import JointInput
from capskin.link.session import DeviceMessage
from capskin.outputs.base import Fanout, RecorderSink
from capskin.outputs.streams import JsonlSink, UdpSink
from capskin.pipeline.live import Pipeline
from capskin.protocol import Sample, encode
from capskin.record import schemas
from capskin.record.csv_reader import CsvRow
from capskin.record.mcap_reader import Recording, iter_recording
from capskin.record.mcap_writer import Recorder
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support.session_rig import PERIOD_US, Capture, hello, sample

VALIDATOR = jsonschema.Draft202012Validator(schemas.DECISIONS_SCHEMA)
T0_S = 1_800_000_000.0
COUNTS = st.integers(0, (1 << 28) - 1)
U16 = st.integers(0, 0xFFFF)


def check(record: dict) -> None:
    """Valid against the schema and strict JSON (no NaN or inf)."""
    VALIDATOR.validate(record)
    json.dumps(record, allow_nan=False)


def _config(with_joints: bool):
    cfg = default_config()
    if with_joints:
        cfg = dataclasses.replace(cfg, joints=dataclasses.replace(cfg.joints, source="udp", names=("j1",)))
    return cfg


def run_pipeline(frames: list[Sample], *, joints: str, sinks=()) -> list[dict]:
    """The decisions of hello + `frames` (+ a bad frame and an unknown record) through the live
    Pipeline; `joints` is "none", "fresh" (a sample before each frame) or "stale" (none ever)."""
    cfg = _config(joints != "none")
    cap = Capture()
    out = Fanout([cap, *sinks])
    ji = JointInput(("j1",), max_age_s=5.0) if joints != "none" else None
    pipe = Pipeline(cfg, out, ji, record_raw=False)
    board = cfg.boards[0].name
    h = hello()

    def deliver(msg, t_s: float) -> None:
        pipe.on_device(DeviceMessage(board, encode(msg), msg, int(t_s * 1e9)))

    deliver(h, T0_S)
    for i, f in enumerate(frames):
        t_s = T0_S + (i + 1) * PERIOD_US * 1e-6
        if joints == "fresh":
            ji.push(t_s, [0.01 * i])
        deliver(f, t_s)
    t_end = T0_S + (len(frames) + 2) * PERIOD_US * 1e-6
    short = dataclasses.replace(sample(len(frames) + 1), raw=(1,), base=(1,), prox=(0,), flags=(0,))
    deliver(short, t_end)  # fewer channels than configured: a "bad frame" record
    pipe.tick(int((t_end + 1.0) * 1e9), {board: "closed"})  # link down: an unknown record
    out.close()
    return [m for topic, m in cap.msgs if topic == schemas.DECISIONS_TOPIC]


def frames_strategy():
    four = st.tuples(*[COUNTS] * 4)
    sixteen = st.tuples(*[U16] * 4)
    frame = st.builds(
        lambda seq, raw, base, prox, flags: Sample(seq, seq * PERIOD_US % (1 << 30), raw, base, prox, flags),
        st.integers(0, 0xFFFF),
        four,
        four,
        sixteen,
        sixteen,
    )
    return st.lists(frame, min_size=1, max_size=6)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames=frames_strategy(), joints=st.sampled_from(["none", "fresh", "stale"]))
def test_every_record_the_pipeline_makes_is_valid(frames, joints):
    records = run_pipeline(frames, joints=joints)
    assert len(records) == len(frames) + 2
    for r in records:
        check(r)
    assert records[-2]["link"] == "bad frame" and records[-1]["link"] == "closed"
    assert all("link" not in r for r in records[:-2])


def test_the_record_kinds_each_show_their_fields():
    ok = sample(1, 21.0)
    no_c = dataclasses.replace(ok, raw=(0,) * 4)  # raw 0: no capacitance, c is null, never clear
    fused = run_pipeline([ok, no_c], joints="fresh")
    assert fused[0]["joints_stale"] is False and "disagree" in fused[0]["sensors"]["s0"]
    assert fused[1]["sensors"]["s0"]["c"] is None and fused[1]["sensors"]["s0"]["degraded"] is True
    device = run_pipeline([ok], joints="none")
    assert "joints_stale" not in device[0] and device[0]["sensors"]["s0"]["mode"] == "device"
    stale = run_pipeline([ok], joints="stale")
    assert stale[0]["joints_stale"] is True and stale[0]["sensors"]["s0"]["mode"] == "paused"
    unknown = fused[-1]
    assert set(unknown) == {"timestamp", "t", "board", "link", "sensors", "joints_stale"}
    for r in fused + device + stale:
        check(r)


@settings(max_examples=40, deadline=None)
@given(
    rows=st.lists(
        st.tuples(
            st.one_of(st.floats(0.0, 200.0), st.just(math.nan), st.just(math.inf)),
            st.one_of(st.floats(-3.0, 3.0), st.just(math.nan)),
        ),
        min_size=1,
        max_size=40,
    )
)
def test_csv_replay_records_are_valid(rows):
    cfg = _config(True)
    cfg = dataclasses.replace(cfg, joints=dataclasses.replace(cfg.joints, source="file"))
    names = cfg.sensor_names()
    got: list[dict] = []
    csv_rows = [CsvRow(i + 2, i * 0.01, {n: c for n in names}, {"j1": q}) for i, (c, q) in enumerate(rows)]
    assert replay_rows(csv_rows, cfg, 0.01, lambda m: got.append(m) is None) == len(rows)
    assert len(got) == len(rows)
    for r, (c, _) in zip(got, rows, strict=True):
        check(r)
        if not math.isfinite(c):
            assert all(s["c"] is None and s["degraded"] for s in r["sensors"].values())


@pytest.mark.parametrize(
    "bad",
    [
        {"c": "1.0"},  # not a number
        {"proximity": 1.5},
        {"surprise": 1},  # a field the schema does not name
    ],
)
def test_the_schema_rejects_what_is_not_written(bad):
    r = run_pipeline([sample(1)], joints="none")[0]
    r["sensors"]["s0"].update(bad)
    with pytest.raises(jsonschema.ValidationError):
        VALIDATOR.validate(r)


def test_an_unknown_record_with_a_value_is_rejected():
    r = run_pipeline([sample(1)], joints="none")[-1]
    r["sensors"]["s0"]["proximity"] = 0.0  # an unknown record never says "nothing near"
    with pytest.raises(jsonschema.ValidationError):
        VALIDATOR.validate(r)


# ---- the outputs ---------------------------------------------------------------------------

FRAMES = [sample(i, 20.0 + 0.5 * (i % 5)) for i in range(1, 12)]


def test_jsonl_output_is_valid():
    buf = io.StringIO()
    made = run_pipeline(FRAMES, joints="fresh", sinks=[JsonlSink(buf)])
    lines = [json.loads(line) for line in buf.getvalue().splitlines()]
    assert lines == made
    for r in lines:
        check(r)


def test_mcap_output_is_valid_against_the_schema_in_the_file(tmp_path):
    path = tmp_path / "run.mcap"
    made = run_pipeline(FRAMES, joints="fresh", sinks=[RecorderSink(Recorder(path))])
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        channel = next(c for c in summary.channels.values() if c.topic == schemas.DECISIONS_TOPIC)
        stored = json.loads(summary.schemas[channel.schema_id].data)
    assert stored == json.loads(schemas.schema_bytes("decisions"))
    validator = jsonschema.Draft202012Validator(stored)
    rec = Recording(str(path))
    got = [m.json() for m in iter_recording(str(path), rec) if m.topic == schemas.DECISIONS_TOPIC]
    assert got == made
    for r in got:
        validator.validate(r)


@pytest.mark.parametrize("encoding", ["json", "cbor"])
def test_udp_output_is_valid(encoding):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(30)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    try:
        made = run_pipeline(
            FRAMES, joints="fresh", sinks=[UdpSink("127.0.0.1", rx.getsockname()[1], encoding)]
        )
        decode = json.loads if encoding == "json" else cbor2.loads
        got = [decode(rx.recv(65536)) for _ in made]
    finally:
        rx.close()
    assert got == made
    for r in got:
        check(r)


def test_foxglove_output_is_valid_against_the_advertised_schema():
    from capskin.outputs.foxglove_ws import FoxgloveSink
    from support.foxglove_client import FoxgloveClient

    sink = FoxgloveSink(port=0)
    records = run_pipeline(FRAMES, joints="fresh")
    # the channel exists before the client connects: one made while the client's connection is
    # being set up was advertised to it but unknown to its subscribe (6 of 25 runs on a busy machine)
    sink.send(schemas.DECISIONS_TOPIC, records[0], 1, 1)
    client = FoxgloveClient(sink.port)
    stop = threading.Event()

    def keep_sending() -> None:  # channels appear on first use; a message before the subscription is lost
        i = 0
        while not stop.is_set():
            sink.send(schemas.DECISIONS_TOPIC, records[i % len(records)], 1, 1)
            i += 1
            stop.wait(0.01)

    sender = threading.Thread(target=keep_sending, daemon=True)
    sender.start()
    try:
        got = [client.next_message(schemas.DECISIONS_TOPIC) for _ in range(len(records))]
    finally:
        stop.set()
        sender.join()
        client.close()
        sink.close()
    channel = got[0][0]
    assert channel["encoding"] == "json" and channel["schemaEncoding"] == "jsonschema"
    validator = jsonschema.Draft202012Validator(json.loads(channel["schema"]))
    for _, payload in got:
        r = json.loads(payload)
        assert r in records
        validator.validate(r)
        check(r)


def test_zenoh_decisions_are_valid(monkeypatch):
    """The bytes ZenohSink puts on `capskin/<robot>/<board>/decisions` (the session is a stand-in
    for zenoh's: tests/e2e/test_zenoh.py runs the real one)."""
    from capskin.outputs import zenoh_out

    puts: list[tuple[str, bytes]] = []

    class Publisher:
        def __init__(self, key: str) -> None:
            self.key = key

        def put(self, data: bytes, attachment=None) -> None:
            puts.append((self.key, bytes(data)))

        def undeclare(self) -> None:
            pass

    class Session:
        def zid(self) -> str:
            return "0123"

        def declare_publisher(self, key: str) -> Publisher:
            return Publisher(key)

    monkeypatch.setattr(zenoh_out.session, "acquire", lambda z: Session())
    monkeypatch.setattr(zenoh_out.session, "release", lambda z: None)
    cfg = _config(True)
    made = run_pipeline(FRAMES, joints="fresh", sinks=[zenoh_out.ZenohSink(cfg)])
    got = [json.loads(data) for key, data in puts if key.endswith("/decisions")]
    assert got == made
    for r in got:
        check(r)
