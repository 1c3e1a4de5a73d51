"""Every command frame gets exactly one ack or nack, whatever its CBOR holds, and the board goes on
answering (SPEC: "Every command is answered by exactly one ack or nack"). Hypothesis on CPython in
process; a seeded batch of the same generator on MicroPython and CPython (`runtime`)."""

from __future__ import annotations

import json
import random

import cbor2
from capskin.paths import import_firmware_module
from capskin.protocol.framing import frame
from hypothesis import given, settings
from hypothesis import strategies as st

keys = import_firmware_module("keys")
wire = import_firmware_module("wire")
COMMAND_TYPES = [16, 17, 18, 19, 20]  # stop (21) ends the run by design: fuzzed as a ping
PING_SEQ = 4242

hostile = st.one_of(
    st.integers(-(2**64), 2**64 - 1),
    st.sampled_from([2**64, -(2**64) - 1, 1.0, -0.0, float("inf"), True, False, None, "x", b"\x00"]),
    st.lists(st.integers(-(2**64), 2**64 - 1), max_size=3),
    st.dictionaries(st.integers(-3, 30), st.integers(-(2**64), 2**64 - 1) | st.booleans(), max_size=4),
)
commands = st.fixed_dictionaries(
    {0: st.just(1) | hostile, 1: st.sampled_from(COMMAND_TYPES) | hostile, 2: st.integers(0, 9999) | hostile},
    optional={3: hostile, 4: hostile, 9: hostile, 22: hostile, 23: hostile, 99: hostile},
)


def _payload(cmd: dict) -> bytes:
    if cmd.get(1) == 21:
        cmd = {**cmd, 1: 19}
    return cbor2.dumps(cmd)


class _Serial:
    def __init__(self) -> None:
        self.inbox = bytearray()
        self.out: list[bytes] = []

    def write(self, b) -> None:
        self.out.append(bytes(b))

    def readinto(self, b):
        n = min(len(b), len(self.inbox))
        if not n:
            return None
        b[:n] = self.inbox[:n]
        del self.inbox[:n]
        return n


def _answers(out: list[bytes]) -> list[tuple[int, int]]:
    d = wire.Deframer(4096)
    res = []
    for f in out:
        for p in d.feed(f, len(f)):
            t, body = wire.decode_message(bytes(p))
            if t in (keys.MSG_ACK, keys.MSG_NACK):
                res.append((t, body[keys.K_SEQ]))
    return res


def _app():
    sim = import_firmware_module("fdc2214_sim")
    main = import_firmware_module("main")
    clk = sim.SimClock()
    ser = _Serial()
    app = main.App(bus=sim.FDC2214Sim(clk), serial=ser, clock=clk)
    app.running = True
    return app, ser, clk


def _feed(app, ser, clk, data: bytes) -> None:
    ser.inbox += data
    for _ in range(len(data) // 64 + 3):
        clk.advance_us(10000)
        app.step()


@settings(max_examples=300, deadline=None)
@given(commands)
def test_each_fuzzed_command_gets_one_answer_and_the_next_ping_is_answered(cmd):
    app, ser, clk = _app()
    ping = frame(cbor2.dumps({0: 1, 1: 19, 2: PING_SEQ}))
    _feed(app, ser, clk, frame(_payload(cmd)) + ping)
    answers = _answers(ser.out)
    assert len(answers) == 2, answers
    assert answers[-1] == (keys.MSG_ACK, PING_SEQ)


BATCH = """
import fdc2214_sim, main, wire, keys
class Ser:
    def __init__(self):
        self.inbox = bytearray()
        self.out = []
    def write(self, b):
        self.out.append(bytes(b))
    def readinto(self, b):
        if not self.inbox:
            return None
        n = min(len(b), len(self.inbox))
        b[:n] = self.inbox[:n]
        self.inbox = self.inbox[n:]
        return n
clk = fdc2214_sim.SimClock()
ser = Ser()
app = main.App(bus=fdc2214_sim.FDC2214Sim(clk), serial=ser, clock=clk)
app.running = True
frames = %r
counts = []
for f in frames:
    ser.inbox = bytearray(f)
    for _ in range(len(f) // 64 + 3):
        clk.advance_us(10000)
        app.step()
    d = wire.Deframer(4096)
    acks = []
    for o in ser.out:
        for p in d.feed(o, len(o)):
            t, body = wire.decode_message(bytes(p))
            if t == keys.MSG_ACK or t == keys.MSG_NACK:
                acks.append([t, body[keys.K_SEQ]])
    ser.out = []
    counts.append(acks)
import json
print(json.dumps(counts))
"""


def _random_command(rng: random.Random) -> dict:
    pool = [2**64 - 1, -(2**64), 2**63, 1.0, True, None, "x", b"", [1, [2]], {1: 2}, {-1: 2**64 - 1}, [19]]
    pick = lambda good: good if rng.random() < 0.6 else rng.choice(pool)  # noqa: E731
    cmd = {0: pick(1), 1: pick(rng.choice(COMMAND_TYPES)), 2: pick(rng.randrange(10000))}
    for key in rng.sample([3, 4, 9, 22, 23, 99], rng.randrange(3)):
        extra = [rng.randrange(-(2**40), 2**40), {rng.randrange(16): rng.randrange(2**33)}]
        cmd[key] = rng.choice(pool + extra)
    return cmd


def test_a_batch_of_fuzzed_commands_on_the_board_runtime(runtime):
    rng = random.Random(17)
    ping = frame(cbor2.dumps({0: 1, 1: 19, 2: PING_SEQ}))
    frames = [frame(_payload(_random_command(rng))) + ping for _ in range(150)]
    out = json.loads(runtime.run(BATCH % (frames,), timeout=300).text)
    assert len(out) == len(frames)
    for answers in out:
        assert len(answers) == 2, answers
        assert answers[-1] == [keys.MSG_ACK, PING_SEQ]
