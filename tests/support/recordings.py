"""A recording as `capskin run --record` writes it, made in-process without wall time.

The fake board's hello and sample frames go through the live Pipeline into a Recorder: device
payloads, decisions and run metadata (with the configuration), as a real run of `n_frames`
frames `period_s` apart.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from capskin.app.daemon import run_metadata
from capskin.config import default_config
from capskin.link.session import DeviceMessage
from capskin.outputs.base import Fanout, RecorderSink
from capskin.pipeline.live import Pipeline
from capskin.protocol import decode, encode
from capskin.record.mcap_writer import Recorder

from support.fake_board import FakeBoard

T0_NS = 1_797_000_000 * 10**9  # a host clock in 2026, as a real run has


def write_recording(
    path: Path,
    n_frames: int = 3000,
    period_s: float = 0.01,
    c_pf: Callable[[float], Sequence[float]] = lambda t: (20.0, 20.0, 20.0, 20.0),
) -> Path:
    cfg = default_config()
    fb = FakeBoard(c_pf, period_s=period_s)
    try:
        hello = fb.hello()
        samples = []
        for i in range(n_frames):
            fb.seq = i
            samples.append(fb.sample(i * period_s))
    finally:
        fb.close()
    rec = Recorder(path)
    out = Fanout([RecorderSink(rec)])
    out.metadata("run", run_metadata(cfg))
    pipe = Pipeline(cfg, out, None, record_raw=True)
    try:
        for k, msg in enumerate([hello, *samples]):
            payload = encode(msg)
            arrival_ns = T0_NS + int(round(k * period_s * 1e9))
            pipe.on_device(DeviceMessage("board0", payload, decode(payload), arrival_ns))
    finally:
        out.close()
    return path
