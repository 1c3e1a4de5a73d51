"""One board session and pipeline on an in-memory link and a simulated clock (no wall time), with
the frames that drive it: used by the session fuzz tests and tools/probe_reliability.py."""

from __future__ import annotations

import dataclasses

from capskin.config import default_config
from capskin.link.session import BoardSession
from capskin.outputs.base import Fanout
from capskin.pipeline.live import Pipeline
from capskin.protocol import ChannelConfig, Flag, Hello, Sample, pf_to_counts

CH = ChannelConfig("e0", 18000, 33000, 40_000_000, 2)
PERIOD_US = 10_000


class QueuedLink:
    """What the session opens: bytes queued by the caller, writes ignored."""

    def __init__(self) -> None:
        self.inbox = bytearray()

    def read_available(self, limit: int = 65536) -> bytes:
        data = bytes(self.inbox[:limit])
        del self.inbox[:limit]
        return data

    def write(self, data: bytes) -> None:
        pass

    def close(self) -> None:
        pass


class Capture:
    """An output keeping every (topic, message)."""

    def __init__(self) -> None:
        self.msgs: list[tuple[str, object]] = []

    def send(self, topic, msg, t, p):
        self.msgs.append((topic, msg))

    def close(self):
        pass


def hello(**changes) -> Hello:
    h = Hello("fuzz-0.1", "fuzz", 0x5449, 0x3055, (CH,) * 4, PERIOD_US, {}, 2060)
    return dataclasses.replace(h, **changes)


def sample(seq: int, c_pf: float = 20.0) -> Sample:
    raw, base = pf_to_counts(c_pf, CH), pf_to_counts(20.0, CH)
    flags = (int(Flag.BASE_VALID),) * 4
    return Sample(seq % 65536, (seq * PERIOD_US) % 2**30, (raw,) * 4, (base,) * 4, (0,) * 4, flags)


class SessionRig:
    def __init__(self) -> None:
        cfg = default_config()
        self.cfg = cfg
        self.link = QueuedLink()
        self.cap = Capture()
        self.now_ns = 1_800_000_000 * 10**9
        self.pipe = Pipeline(cfg, Fanout([self.cap]))
        self.session = BoardSession(
            cfg.boards[0],
            self.pipe.on_device,
            self.pipe.on_event,
            opener=lambda port, baud: self.link,
            clock_ns=lambda: self.now_ns,
        )

    def step(self) -> None:
        """One sample period: the session polled, unknown records due, the clock advanced."""
        self.session.poll()
        self.pipe.tick(self.now_ns, {self.session.cfg.name: self.session.state})

    def feed(self, data: bytes, steps: int = 1) -> None:
        self.link.inbox += data
        for _ in range(steps):
            self.step()
            self.now_ns += PERIOD_US * 1000

    def decisions(self) -> list[dict]:
        return [m for t, m in self.cap.msgs if t == "/capskin/decisions"]

    def frames(self) -> list[dict]:
        """The frame decisions (unknown records, with a `link` key, left out)."""
        return [d for d in self.decisions() if "link" not in d]
