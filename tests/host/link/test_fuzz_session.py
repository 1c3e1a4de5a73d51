"""Session-level fuzz: valid-CRC frames with hostile CBOR and hostile hello constants never raise out
of `BoardSession.poll()`, the frames after them are still decided, and no record says clear
(degraded false) without a capacitance. An in-memory link and a simulated clock: no wall time."""

from __future__ import annotations

import dataclasses
import math

import cbor2
from capskin.pipeline.live import UNKNOWN_EVERY_S
from capskin.protocol import Flag, Sample, encode, frame
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support.session_rig import CH, PERIOD_US, SessionRig, hello, sample


def assert_never_clear_without_c(decisions: list[dict]) -> None:
    for d in decisions:
        for name, s in d["sensors"].items():
            if not s["degraded"]:
                assert s["c"] is not None and math.isfinite(s["c"]), (name, s)
                assert s["proximity"] is not None and s["contact"] is not None


HUGE = 10**4400  # beyond Python's 4300-digit str() limit, still inside one frame
hostile = st.one_of(
    st.integers(-(2**70), 2**70),
    st.sampled_from([HUGE, -HUGE, 2**64, 1.0, True, None, "x", b"", [], {}, [HUGE], [1, 2], [0] * 9]),
    st.lists(st.integers(-(2**65), 2**65), max_size=6),
    st.dictionaries(st.integers(-1, 40), st.integers(-(2**65), 2**65), max_size=3),
)


def _frame(payload: bytes) -> bytes:
    """A frame of payload, or of a bignum seq when payload is beyond max_payload (two HUGE values)."""
    return frame(payload if len(payload) <= 2048 else cbor2.dumps({0: 1, 1: 2, 2: HUGE}))


@st.composite
def hostile_frames(draw) -> bytes:
    """A valid-CRC frame: a sound message with one key replaced, removed, or duplicated, or any map."""
    how = draw(st.sampled_from(["replace", "drop", "duplicate", "any"]))
    m = cbor2.loads(encode(sample(draw(st.integers(0, 0xFFFF)))))
    if how == "any":
        m = draw(st.dictionaries(st.integers(0, 30), hostile, max_size=8))
        m[0], m[1] = 1, draw(st.sampled_from([1, 2, 3, 4, 5, 6, 7, 99]))
        return _frame(cbor2.dumps(m))
    key = draw(st.sampled_from(sorted(m)))
    if how == "drop":
        del m[key]
        return _frame(cbor2.dumps(m))
    if how == "duplicate":
        body = cbor2.dumps(m)
        extra = cbor2.dumps(key) + cbor2.dumps(draw(hostile))
        return _frame(bytes([0xA0 | (len(m) + 1)]) + body[1:] + extra)
    m[key] = draw(hostile)
    return _frame(cbor2.dumps(m))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(hostile_frames(), min_size=1, max_size=5))
def test_hostile_frames_are_counted_and_the_next_frames_are_decided(bad):
    rig = SessionRig()
    rig.feed(b"", 1)  # opens the link, sends request_hello
    rig.feed(frame(encode(hello())) + b"".join(frame(encode(sample(i))) for i in range(5)))
    assert rig.session.state == "live"
    before = len(rig.frames())
    for data in bad:
        rig.feed(data)
    rig.feed(b"".join(frame(encode(sample(100 + i))) for i in range(5)))
    frames = rig.frames()
    assert [d["seq"] for d in frames[-5:]] == [100, 101, 102, 103, 104]  # still reporting
    assert len(frames) >= before + 5
    assert rig.session.state == "live"
    assert_never_clear_without_c(rig.decisions())


@settings(max_examples=200, deadline=None)
@given(
    st.sampled_from(["l_nh", "c_tank_ff", "f_ref_hz", "fin_sel", "period_us", "param"]),
    st.sampled_from([0, 1, 3, 2**64 - 1, 2**32, 999_999_999]),
    st.integers(0, 15),  # every parameter key, debounce_us (15) included
)
def test_hostile_hello_constants_refuse_the_board_or_stay_honest(field, value, param):
    if field == "period_us":
        h = hello(period_us=value)
    elif field == "param":
        h = hello(params={param: value})
    else:
        h = hello(
            channels=(dataclasses.replace(CH, **{field: min(value, 3) if field == "fin_sel" else value}),) * 4
        )
    rig = SessionRig()
    rig.feed(b"", 1)
    rig.feed(frame(encode(h)) + b"".join(frame(encode(sample(i))) for i in range(10)), 3)
    events = [m for t, m in rig.cap.msgs if t.endswith("/link")]
    if rig.session.state == "failed":  # refused by name
        assert any(e["event"] == "error" and "hello" in e["detail"] for e in events)
    else:
        assert rig.session.state == "live"
    assert_never_clear_without_c(rig.decisions())


def test_zero_raw_or_base_with_base_valid_is_degraded():
    rig = SessionRig()
    rig.feed(b"", 1)
    s = sample(1)
    zero = dataclasses.replace(
        s, raw=(0, s.raw[1], s.raw[2], s.raw[3]), base=(s.base[0], 0, s.base[2], s.base[3])
    )
    rig.feed(frame(encode(hello())) + frame(encode(zero)))
    last = rig.frames()[-1]["sensors"]
    assert last["s0"]["c"] is None and last["s0"]["degraded"]
    assert last["s1"]["base"] is None and last["s1"]["degraded"]
    assert not last["s2"]["degraded"]


def test_a_sample_with_fewer_channels_gives_an_unknown_record_not_a_crash():
    rig = SessionRig()
    rig.feed(b"", 1)
    short = Sample(1, 10_000, (1,), (1,), (0,), (int(Flag.BASE_VALID),))
    rig.feed(frame(encode(hello())) + frame(encode(sample(0))) + frame(encode(short)))
    unknown = [d for d in rig.decisions() if "link" in d]
    assert unknown and unknown[-1]["link"] == "bad frame"
    assert all(s["mode"] == "unknown" and s["degraded"] for s in unknown[-1]["sensors"].values())
    assert rig.pipe.faults.total == 1


def test_unknown_records_at_10_hz_while_the_link_is_down_and_drops_sane_after_a_restart():
    rig = SessionRig()
    rig.feed(b"", 1)
    rig.feed(frame(encode(hello())) + b"".join(frame(encode(sample(i))) for i in range(1000, 1050)), 50)
    start = len(rig.decisions())
    last_frame_ns = rig.now_ns - 50 * PERIOD_US * 1000  # all 50 arrived in the first poll
    for _ in range(300):  # 3 s silent (killed): SILENCE_S later the link is lost and reopened
        rig.feed(b"")
    during = rig.decisions()[start:]
    times = [d["timestamp"] for d in during]
    assert during and all("link" in d and d["sensors"]["s0"]["mode"] == "unknown" for d in during)
    assert max(b - a for a, b in zip(times, times[1:], strict=False)) <= UNKNOWN_EVERY_S + 0.011
    assert {"late", "closed"} <= {d["link"] for d in during}  # frames late, then the link lost
    # the board restarts: a new hello, seq from 0; the gap is estimated by time, not by seq numbers
    gap_frames = (rig.now_ns - last_frame_ns) / (PERIOD_US * 1000) - 1
    rig.feed(frame(encode(hello())) + b"".join(frame(encode(sample(i))) for i in range(5)), 5)
    assert abs(rig.session.status.dropped - gap_frames) <= 2
