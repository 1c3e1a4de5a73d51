"""The `capskin watch` view: one line per robot/board, SILENT once when quiet, bad records counted."""

from __future__ import annotations

import json

from capskin.outputs.watch import WatchView, decision_key
from hypothesis import given
from hypothesis import strategies as st


def rec(seq: int, **sensor) -> bytes:
    s = {"proximity": 0.0, "contact": False, "degraded": False, **sensor}
    return json.dumps({"seq": seq, "joints_stale": False, "sensors": {"s0": s}}).encode()


def test_one_line_per_board_then_silent_once():
    v = WatchView(silent_s=1.0)
    assert v.feed("capskin/arm2/b0/decisions", rec(1), 0.0)
    assert v.feed("capskin/arm1/b0/decisions", rec(7, contact=True), 0.0)
    assert not v.feed("capskin/arm1/b0/device", b"\xa1", 0.0)  # not a decision key: ignored
    assert v.lines(0.1) == ["arm1/b0 seq 7 joints ok | s0:CONTACT", "arm2/b0 seq 1 joints ok | s0:clear"]
    assert v.lines(0.5) == []
    v.feed("capskin/arm2/b0/decisions", rec(2, degraded=True), 0.6)
    assert v.lines(1.5) == ["arm1/b0 SILENT for 1.5 s (last seq 7)", "arm2/b0 seq 2 joints ok | s0:DEGRADED"]
    assert v.lines(3.0) == ["arm2/b0 SILENT for 2.4 s (last seq 2)"]
    assert v.lines(9.0) == []


@given(st.binary(max_size=64))
def test_unreadable_records_are_counted_never_shown(data):
    v = WatchView()
    ok = v.feed("capskin/r/b/decisions", data, 0.0)
    assert ok == bool(v.lines(0.0)) and v.n_bad == (0 if ok else 1)


def test_decision_keys():
    assert decision_key("capskin/r/b/decisions") == ("r", "b")
    for k in ("capskin/r/decisions", "capskin/r/b/link", "x/r/b/decisions", "capskin/r/b/c/decisions"):
        assert decision_key(k) is None
