"""`capskin replay --play`: the recorded messages to the outputs at their recorded spacing / rate,
from --start, looped; in simulated time (an injected clock whose sleep advances it)."""

from __future__ import annotations

import pytest
from capskin.app.player import Player
from capskin.outputs.base import Fanout
from capskin.record.mcap_reader import read_recording
from hypothesis import given, settings
from hypothesis import strategies as st
from support.recordings import write_recording


class SimClock:
    def __init__(self) -> None:
        self.t = 100.0
        self.slept = []

    def now(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        assert dt > 0
        self.slept.append(dt)
        self.t += dt


class Capture:
    def __init__(self, clock: SimClock) -> None:
        self.clock, self.got = clock, []

    def send(self, topic, msg, log_time_ns, publish_time_ns):
        self.got.append((self.clock.t, topic, msg))

    def close(self):
        pass


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    return write_recording(tmp_path_factory.mktemp("play") / "run.mcap", n_frames=300)


def _play(path, **kw):
    clock = SimClock()
    cap = Capture(clock)
    p = Player(str(path), Fanout([cap]), clock=clock.now, sleep=clock.sleep, **kw)
    return p, cap, clock


@settings(max_examples=10, deadline=None)
@given(rate=st.sampled_from([0.5, 1.0, 3.0, 40.0]), start_s=st.sampled_from([0.0, 0.5, 2.0]))
def test_messages_go_out_at_their_recorded_spacing_over_rate(recording, rate, start_s):
    _, msgs = read_recording(recording)
    first = msgs[0].log_time_ns
    want = [m for m in msgs if (m.log_time_ns - first) / 1e9 >= start_s]
    p, cap, clock = _play(recording, rate=rate, start_s=start_s)
    assert p.run() == len(want)
    assert [topic for _, topic, _ in cap.got] == [m.topic for m in want]  # file order, all topics
    t0, base = cap.got[0][0], want[0].log_time_ns
    due = t0
    for (sent_at, _, _), m in zip(cap.got, want, strict=True):
        # at its recorded time / rate; a message logged earlier than the one before it (decisions
        # carry the frame's mapped time, a little before its arrival) goes at once after it
        due = max(due, t0 + (m.log_time_ns - base) / 1e9 / rate)
        assert sent_at == pytest.approx(due, abs=1e-9)
    assert clock.t == pytest.approx(due, abs=1e-9)  # no sleep beyond the last message


def test_payloads_are_the_recorded_ones(recording):
    _, msgs = read_recording(recording)
    p, cap, _ = _play(recording, rate=1000.0)
    p.run()
    device = [msg for _, topic, msg in cap.got if topic.endswith("/device")]
    assert device == [m.data for m in msgs if m.topic.endswith("/device")]  # CBOR bytes, byte-exact
    decisions = [msg for _, topic, msg in cap.got if topic == "/capskin/decisions"]
    assert decisions == [m.json() for m in msgs if m.topic == "/capskin/decisions"]


def test_loop_plays_again_until_stopped(recording):
    _, msgs = read_recording(recording)
    passes = []
    clock = SimClock()
    cap = Capture(clock)
    p = Player(
        str(recording),
        Fanout([cap]),
        rate=10.0,
        loop=True,
        clock=clock.now,
        sleep=clock.sleep,
        stop=lambda: len(cap.got) >= 2 * len(msgs) + 5,
    )
    passes.append(p.run())
    assert p.passes == 3 and len(cap.got) == 2 * len(msgs) + 5
    second = cap.got[len(msgs)]
    assert second[0] >= cap.got[len(msgs) - 1][0]  # the second pass starts after the first ended
    assert second[2] == cap.got[0][2]


def test_bad_rate_start_and_nothing_to_play(recording):
    with pytest.raises(ValueError, match="--rate 0 is not positive"):
        _play(recording, rate=0.0)
    with pytest.raises(ValueError, match="--start -1 is negative"):
        _play(recording, start_s=-1.0)
    p, _, _ = _play(recording, start_s=1e6)
    with pytest.raises(ValueError, match="nothing to play after 1e\\+06 s"):
        p.run()


def test_play_to_the_foxglove_server_creates_every_recorded_channel(recording):
    from capskin.outputs.foxglove_ws import FoxgloveSink

    _, msgs = read_recording(recording)
    fox = FoxgloveSink(port=0)
    out = Fanout([fox])
    clock = SimClock()
    try:
        Player(str(recording), out, rate=1000.0, clock=clock.now, sleep=clock.sleep).run()
        assert out.errors == {}  # device bytes and JSON objects both accepted
        assert set(fox._channels) == {m.topic for m in msgs}
    finally:
        out.close()
