"""The `capskin watch` view: one line per robot/board, SILENT once when quiet, bad records counted."""

from __future__ import annotations

import json

from capskin.app.watch import WatchView, decision_key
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


def test_table_for_the_live_view_marks_a_silent_board_down_and_degraded():
    from capskin.app.view import view_renderable
    from rich.console import Console

    v = WatchView(silent_s=1.0)
    v.feed("capskin/arm1/b0/decisions", rec(1, proximity=0.2), 0.0)
    v.feed("capskin/arm2/b0/decisions", rec(5), 0.0)
    v.feed("capskin/arm2/b0/decisions", rec(6), 1.9)
    boards, sensors, stale = v.table(2.0)
    assert [(b.name, b.connected, b.frames) for b in boards] == [("arm1/b0", False, 1), ("arm2/b0", True, 2)]
    assert sensors["arm1/b0/s0"]["degraded"] and not sensors["arm2/b0/s0"]["degraded"]
    assert stale is True  # arm1 silent: its joints cannot be vouched for
    console = Console(record=True, width=160)
    console.print(view_renderable(boards, sensors, stale))
    text = console.export_text()
    assert "arm1/b0" in text and "DOWN (silent 2.0 s)" in text and "arm2/b0/s0" in text
    v.feed("capskin/arm1/b0/decisions", rec(2), 2.5)
    boards, _, stale = v.table(2.6)
    assert all(b.connected for b in boards) and stale is False
