"""A FakeBoard's hello and frames fed straight into a Pipeline (no sockets, simulated arrival)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from capskin.link.session import DeviceMessage
from capskin.pipeline.live import Pipeline
from capskin.protocol import Sample, encode

from support.fake_board import FakeBoard


def feed_fake_board(
    pipe: Pipeline,
    fb: FakeBoard,
    seconds: float,
    t0_ns: int,
    edit: Callable[[float, Sample], Sample] | None = None,
) -> list[dict[str, Any] | None]:
    """The board's hello, then `seconds` of frames from board time 0 (seq from 0), arriving at
    t0_ns + t; `edit(t, sample)` may change each frame first. Returns the decision per frame."""
    pipe.on_device(DeviceMessage("board0", b"", fb.hello(), t0_ns))
    out = []
    for k in range(int(seconds / fb.period_s)):
        t = k * fb.period_s
        fb.seq = k
        s = fb.sample(t)
        if edit is not None:
            s = edit(t, s)
        out.append(pipe.on_device(DeviceMessage("board0", encode(s), s, t0_ns + int(t * 1e9))))
    return out
