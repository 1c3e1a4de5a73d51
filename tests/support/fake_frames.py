"""A FakeBoard's hello and frames fed straight into a Pipeline (no sockets, simulated arrival)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from capskin.link.session import DeviceMessage
from capskin.pipeline.live import Pipeline
from capskin.protocol import ChannelConfig, Hello, Sample, encode, pf_to_counts

from support.fake_board import FakeBoard

CH = ChannelConfig("e", 18000, 33000, 40_000_000, 2)


def one_joint_hello(k: int) -> tuple[Hello, tuple[int, ...]]:
    """A board's hello with k channels e0..e(k-1) like CH and one joint, and base counts of 20 pF
    plus 10 fF per channel (the recording tests' streams)."""
    hello = Hello(
        "0.1.0",
        "t",
        0x5449,
        0x3055,
        tuple(dataclasses.replace(CH, name=f"e{i}") for i in range(k)),
        10_000,
        {},
        8192,
        n_joints=1,
    )
    return hello, tuple(pf_to_counts(20.0 + 0.01 * i, CH) for i in range(k))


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
