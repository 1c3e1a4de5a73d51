"""The daemon's recording is byte for byte what the reference path writes: the `mcap` library's
Writer with every JSON message encoded from its dict (json.dumps), against record.mcap_chunks and
the JSON text the pipeline makes with the records (FusedRecords, JointsJson); the JSON lines output
(which takes the same text) likewise. On random streams:
sensors, counts, flags (moving, invalid reference, faults), joint angles, arrival gaps that make
the joints stale, small chunks and flushes on a fake clock."""

from __future__ import annotations

import dataclasses
import io

import pytest
from capskin.config import JointsConfig, SensorConfig, default_config
from capskin.joints.sources import JointInput
from capskin.link.session import DeviceMessage
from capskin.outputs.base import Fanout, RecorderSink
from capskin.outputs.streams import JsonlSink
from capskin.pipeline.live import Pipeline
from capskin.protocol import Deframer, Flag, Sample, decode, encode_frame, pf_to_counts
from capskin.record import mcap_writer
from capskin.record.mcap_reader import read_recording
from capskin.record.mcap_writer import Recorder
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.writer import CompressionType, Writer
from support.fake_frames import CH, one_joint_hello

FLAGS = [
    int(Flag.BASE_VALID),
    int(Flag.BASE_VALID | Flag.MOVING),
    int(Flag.BASE_VALID | Flag.CONTACT),
    0,
    int(Flag.BASE_VALID | Flag.DEGRADED),
    int(Flag.BASE_VALID | Flag.SATURATED),
]


class DictOnly:
    """A sink without `send_text`: every JSON message encoded from its dict (the reference path)."""

    def __init__(self, sink) -> None:
        self.send, self.close = sink.send, sink.close
        for name in ("keep", "metadata"):
            if hasattr(sink, name):
                setattr(self, name, getattr(sink, name))


class Ticks:
    """A clock that advances on every reading: flushes fall where the message count says."""

    def __init__(self, step_s: float) -> None:
        self.t, self.step_s = 0.0, step_s

    def __call__(self) -> float:
        self.t += self.step_s
        return self.t


@st.composite
def streams(draw):
    k = draw(st.integers(1, 5))
    n = draw(st.integers(1, 60))
    hello, base = one_joint_hello(k)
    frames, t_ns, t_us = [(hello, 10**12)], 10**12, 0
    for s in range(n):
        gap = draw(st.sampled_from([10**7] * 8 + [3 * 10**8]))  # now and then the joints go stale
        t_ns += gap
        t_us += gap // 1000
        near = draw(st.lists(st.floats(-0.5, 3.0), min_size=k, max_size=k))
        raw = tuple(pf_to_counts(20.0 + 0.01 * i + near[i], CH) for i in range(k))
        flags = tuple(draw(st.lists(st.sampled_from(FLAGS), min_size=k, max_size=k)))
        bases = tuple(draw(st.sampled_from([b, 0, b])) for b in base)  # 0: no reference yet
        angle = draw(st.integers(-3_000_000, 3_000_000))
        sample = Sample(s, t_us, raw, bases, (0,) * k, flags, (angle,))
        frames.append((sample, t_ns))
    return k, frames


def _record(path, k: int, frames, reference: bool, chunk_kb: int) -> tuple[bytes, str]:
    """The recording's bytes and the JSON lines (--jsonl) of one run."""
    cfg = default_config()
    board = dataclasses.replace(
        cfg.boards[0], port="t", sensors=tuple(SensorConfig(f"s{i}", i) for i in range(k))
    )
    cfg = dataclasses.replace(
        cfg, boards=(board,), joints=JointsConfig(source="board", names=("j1",), max_age_s=0.1)
    )
    with pytest.MonkeyPatch.context() as m:
        if reference:
            m.setattr(
                mcap_writer,
                "ChunkedWriter",
                lambda fh, chunk_size: Writer(fh, chunk_size=chunk_size, compression=CompressionType.ZSTD),
            )
        rec = Recorder(path, flush_s=0.5, chunk_kb=chunk_kb, clock=Ticks(0.01))
    lines = io.StringIO()
    sinks = [RecorderSink(rec), JsonlSink(lines)]
    pipe = Pipeline(
        cfg, Fanout([DictOnly(s) for s in sinks] if reference else sinks), JointInput(("j1",), 0.1)
    )
    for msg, t_ns in frames:
        (payload,) = Deframer().feed(encode_frame(msg))  # as the session hands them over
        pipe.on_device(DeviceMessage("board0", payload, decode(payload), t_ns))
    rec.close()
    return path.read_bytes(), lines.getvalue()


@settings(max_examples=40, deadline=None)
@given(streams(), st.sampled_from([1, 4, 256]))
def test_the_recording_is_the_reference_paths_bytes(tmp_path_factory, stream, chunk_kb):
    k, frames = stream
    d = tmp_path_factory.mktemp("rec")
    want = _record(d / "ref.mcap", k, frames, True, chunk_kb)
    got = _record(d / "fast.mcap", k, frames, False, chunk_kb)
    assert got == want  # the recordings, and the JSON lines
    _, msgs = read_recording(d / "fast.mcap")
    assert sum(m.topic == "/capskin/decisions" for m in msgs) == len(frames) - 1  # a record per frame
