"""A recording is byte-identical whichever decoder fed the pipeline: the board session's batch
decoder (samples from arrays) or the per-frame Deframer + codec.decode it replaced."""

from __future__ import annotations

import dataclasses
import math

from capskin.config import JointsConfig, SensorConfig, default_config
from capskin.joints.sources import JointInput
from capskin.link.session import DeviceMessage
from capskin.outputs.base import Fanout, RecorderSink
from capskin.pipeline.live import Pipeline
from capskin.protocol import Deframer, Flag, Hello, Sample, decode, encode_frame, pf_to_counts
from capskin.protocol.batch import BatchDecoder, SampleBlock
from capskin.record.mcap_writer import Recorder
from support.fake_frames import CH, one_joint_hello


def _stream(k: int, n: int) -> tuple[Hello, bytes]:
    hello, base = one_joint_hello(k)
    out = bytearray(encode_frame(hello))
    for s in range(n):
        angle = 0.8 * math.sin(0.05 * s)
        near = 2.0 if 80 <= s < 120 else 0.0  # a hand comes and goes
        raw = tuple(pf_to_counts(20.0 + 0.01 * i + 0.3 * math.cos(angle + i) + near, CH) for i in range(k))
        flags = tuple([int(Flag.BASE_VALID)] * k)
        out += encode_frame(Sample(s, s * 10_000, raw, base, (0,) * k, flags, (int(angle * 1e6),)))
    return hello, bytes(out)


def _record(path, messages) -> bytes:
    k = 4
    cfg = default_config()
    board = dataclasses.replace(
        cfg.boards[0], port="t", sensors=tuple(SensorConfig(f"s{i}", i) for i in range(k))
    )
    cfg = dataclasses.replace(
        cfg, boards=(board,), joints=JointsConfig(source="board", names=("j1",), max_age_s=0.1)
    )
    out = Fanout()
    rec = Recorder(path, flush_s=1.0, clock=lambda: 0.0)  # chunks by size only: no wall clock in the bytes
    out.add(RecorderSink(rec))
    pipe = Pipeline(cfg, out, JointInput(("j1",), 0.1))
    for i, (payload, msg) in enumerate(messages):
        pipe.on_device(DeviceMessage("board0", payload, msg, 10**12 + i * 10**7))
    rec.close()
    return path.read_bytes()


def test_batch_and_per_frame_decoding_record_the_same_bytes(tmp_path):
    _hello, data = _stream(4, 300)
    d = Deframer()
    per_frame = [(p, decode(p)) for i in range(0, len(data), 700) for p in d.feed(data[i : i + 700])]
    b = BatchDecoder()
    batched = []
    for i in range(0, len(data), 700):
        for item in b.feed(data[i : i + 700]):
            if isinstance(item, SampleBlock):
                batched += [(item.payload(j), item.sample(j)) for j in range(len(item))]
            else:
                batched.append((item.payload, item.decode()))
    assert len(batched) == len(per_frame) == 301
    assert _record(tmp_path / "a.mcap", per_frame) == _record(tmp_path / "b.mcap", batched)
